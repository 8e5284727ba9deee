"""Benchmark: texprep's OBJ reader, its chunked path against its general path and trimesh.

Grids of ~1.1M triangles as OBJ text in memory (disk speed does not count): ``f a b c``
(positions only) and ``f a/a/a b/b/b c/c/c`` (with vt and vn), numbers written ``%.6f`` (what
exporters write: the chunked path reads them as ints, exactly) or ``%.9g`` (np.fromstring). For
each: ``read_obj`` (the chunked path, obj/stream.py), the general path on the same bytes
(obj/general.py's whole-file parser, the peer) and trimesh's OBJ loader, best of ``--repeat``, run
alternately so both see the same load. Whole-file figures with memory: benchmarks/bench_io.py.

    .venv/bin/python benchmarks/bench_obj.py [--side 742] [--repeat 3]
"""

from __future__ import annotations

import argparse
import io
import os
from pathlib import Path

import numpy as np
from timing import best_of

from texprep.geometry.obj import general as objmod
from texprep.geometry.obj import read_obj


def grid_obj(side: int, attributes: bool, fmt: str) -> bytes:
    """side x side vertices, 2 (side-1)^2 triangles, as OBJ text with numbers in ``fmt``."""
    u, v = np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side), indexing="ij")
    pos = np.column_stack([u.ravel(), v.ravel(), 0.05 * np.sin(12 * u.ravel())])
    q = (np.arange(side - 1)[:, None] * side + np.arange(side - 1)[None, :]).ravel() + 1
    tri = np.concatenate([np.stack([q, q + side, q + side + 1], 1), np.stack([q, q + side + 1, q + 1], 1)])
    normals = pos - [0.5, 0.5, -1.0]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    out = io.StringIO()
    np.savetxt(out, pos, fmt=f"v {fmt} {fmt} {fmt}")
    if attributes:
        np.savetxt(out, pos[:, :2], fmt=f"vt {fmt} {fmt}")
        np.savetxt(out, normals, fmt=f"vn {fmt} {fmt} {fmt}")
        np.savetxt(out, np.repeat(tri, 3, axis=1), fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    else:
        np.savetxt(out, tri, fmt="f %d %d %d")
    return out.getvalue().encode()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=742)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from trimesh.exchange.obj import load_obj

    print(f"load average {os.getloadavg()[0]:.2f} (2 cores, shared)")
    path = Path("grid.obj")
    for attributes, fmt in ((False, "%.6f"), (True, "%.6f"), (True, "%.9g")):
        data = grid_obj(args.side, attributes, fmt)
        chunked = read_obj(path, data)
        general = objmod._Parser(path, data).run()
        for name in ("positions", "faces", "uvs", "normals"):  # the same arrays, bit for bit
            a, b = getattr(chunked, name), getattr(general, name)
            assert (a is None and b is None) or a.tobytes() == b.tobytes(), name
        ours = peer = float("inf")
        for _ in range(args.repeat):  # alternating: both see the same load
            ours = min(ours, best_of(lambda: read_obj(path, data), 1))  # noqa: B023
            peer = min(peer, best_of(lambda: objmod._Parser(path, data).run(), 1))  # noqa: B023
        trim = best_of(lambda: load_obj(io.BytesIO(data)), args.repeat)  # noqa: B023
        kind = "v/vt/vn" if attributes else "v only "
        print(
            f"{kind} {fmt:<5}: {len(chunked.faces):,} triangles, {len(data) / 1e6:.0f} MB: "
            f"chunked {ours:.2f} s, general {peer:.2f} s (ratio {peer / ours:.2f}x), "
            f"trimesh {trim:.2f} s (ratio {trim / ours:.1f}x)"
        )
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
