"""Benchmark: read a ~1.1M-triangle OBJ with texprep's reader vs trimesh's OBJ loader.

Two files of the same grid: ``f a b c`` (positions only) and ``f a/a/a b/b/b c/c/c`` (with
vt and vn). Time is the best of ``--repeat`` runs of parsing bytes already in memory, so disk
speed does not count. Target (docs/loading.md): <= 1 s at 1.1M triangles.

    .venv/bin/python benchmarks/bench_obj.py [--side 742] [--repeat 3]
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np
from timing import best_of

from texprep.geometry.obj import read_obj


def grid_obj(side: int, attributes: bool) -> bytes:
    """side x side vertices, 2 (side-1)^2 triangles, as OBJ text."""
    u, v = np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side), indexing="ij")
    pos = np.column_stack([u.ravel(), v.ravel(), 0.05 * np.sin(12 * u.ravel())])
    q = (np.arange(side - 1)[:, None] * side + np.arange(side - 1)[None, :]).ravel() + 1
    tri = np.concatenate([np.stack([q, q + side, q + side + 1], 1), np.stack([q, q + side + 1, q + 1], 1)])
    out = io.StringIO()
    np.savetxt(out, pos, fmt="v %.6f %.6f %.6f")
    if attributes:
        np.savetxt(out, pos[:, :2], fmt="vt %.6f %.6f")
        np.savetxt(out, np.tile([0.0, 0.0, 1.0], (len(pos), 1)), fmt="vn %.1f %.1f %.1f")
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

    for attributes in (False, True):
        data = grid_obj(args.side, attributes)
        ours = best_of(lambda: read_obj(Path("grid.obj"), data), args.repeat)  # noqa: B023
        n_tri = len(read_obj(Path("grid.obj"), data).faces)
        peer = best_of(lambda: load_obj(io.BytesIO(data)), args.repeat)  # noqa: B023
        kind = "v/vt/vn" if attributes else "v only "
        print(
            f"{kind}: {n_tri:,} triangles, {len(data) / 1e6:.0f} MB: texprep {ours:.2f} s, "
            f"trimesh {peer:.2f} s, ratio {peer / ours:.1f}x"
        )


if __name__ == "__main__":
    main()
