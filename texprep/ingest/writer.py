"""ingest_pack: plan, then write every output into a temp folder swapped in atomically."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from functools import partial
from pathlib import Path
from typing import Any

from texprep import __version__
from texprep.atomic import atomic_dir
from texprep.errors import InputError
from texprep.ingest import budget, imageio, outputs
from texprep.ingest.hashing import FORMAT, fingerprint
from texprep.ingest.manifest import (
    CORE_ROLES,
    GLTF_DEFAULTS,
    MANIFEST_NAME,
    outputs_intact,
    pack_from_manifest,
    read_manifest,
)
from texprep.ingest.pack import Plan, plan_pack
from texprep.ingest.source import open_pack
from texprep.ownership import check_output_dir, write_record
from texprep.types import MaterialPack

SEPARATE = ("roughness", "metalness", "ao")  # kept beside the ARM at native depth


def _jobs(plan: Plan, out: Path, max_pixels: int) -> dict[str, Callable[[], dict[str, Any] | None]]:
    """One writer per output, in the manifest's order (write_arm gives None when nothing to pack)."""
    n, chosen = plan.name, plan.chosen
    jobs: dict[str, Callable[[], dict[str, Any] | None]] = {}
    if "albedo" in chosen:
        jobs["albedo"] = partial(outputs.write_albedo, chosen["albedo"], out, f"{n}_albedo", max_pixels)
    if "normal" in chosen:
        jobs["normal"] = partial(outputs.write_normal, chosen["normal"], out, f"{n}_normal", plan, max_pixels)
    jobs["arm"] = partial(outputs.write_arm, plan, out, f"{n}_arm", max_pixels)
    if "displacement" in chosen:
        jobs["displacement"] = partial(outputs.write_displacement, chosen["displacement"], out,
                                       f"{n}_displacement", max_pixels)
    for role, c in chosen.items():
        if role not in jobs:
            jobs[role] = partial(outputs.write_passthrough, role, c, out, f"{n}_{role}", max_pixels)
    return jobs


def _write_maps(plan: Plan, out: Path, max_pixels: int) -> dict[str, Any]:
    jobs = _jobs(plan, out, max_pixels)
    workers = budget.writers(plan)
    if workers == 1:  # one after the other, stopping at the first bad map
        done = {role: job() for role, job in jobs.items()}
    else:
        # the biggest first (the ARM encode is the long pole); the budget holds any `workers` at once
        size = {s.name: s.nbytes for s in budget.steps(plan, guess=False)}
        size["arm"] = size.get("arm", size.get("arm packing", 0))
        pool = ThreadPoolExecutor(max_workers=workers)
        try:
            futures = {r: pool.submit(jobs[r]) for r in sorted(jobs, key=lambda r: -size.get(r, 0))}
            wait(futures.values())
        finally:  # Ctrl-C: the writers running finish, the queued ones never start
            pool.shutdown(wait=True, cancel_futures=True)
        errors = [f.exception() for f in (futures[r] for r in jobs) if f.exception() is not None]
        if errors:  # every job ran: the error is the first in the manifest's order, as one at a time
            raise errors[0]
        done = {role: futures[role].result() for role in jobs}
    return {role: entry for role, entry in done.items() if entry is not None}


def _manifest(plan: Plan, maps: dict[str, Any], options: dict[str, Any], fp: str) -> dict[str, Any]:
    missing = [r for r in (*CORE_ROLES, *SEPARATE) if r not in maps and not (r in SEPARATE and "arm" in maps)]
    arm_defaults = maps.get("arm", {}).get("defaults", {})
    defaults = {r: GLTF_DEFAULTS[r] for r in missing if r in GLTF_DEFAULTS} | arm_defaults
    return {
        "format": FORMAT, "texprep_version": __version__, "name": plan.name, "fingerprint": fp,
        "resolution": list(plan.resolution), "tile_size_m": options["tile_size_m"],
        "options": options, "source": {"path": str(plan.root), "kind": plan.kind},
        "maps": maps, "missing": missing, "defaults": defaults,
        "left_out": plan.left_out, "ignored": plan.ignored, "notes": plan.notes,
        "assumed": plan.assumed,  # guesses and glTF defaults, also said in the summary line
    }


def check_out_dir(out_dir: Path, src: Path, *, overwrite: bool = False) -> None:
    """Refuse an output that is a file, sits under a file, cannot be written, would swallow the
    pack, or holds anything a previous ingest did not write (it is replaced whole).

    An output inside the pack is fine (its own files are excluded from the scan).
    """
    out_abs, src_abs = out_dir.resolve(), src.resolve()
    if out_abs == src_abs or out_abs in src_abs.parents:
        raise InputError(f"output folder would replace the pack {src} (its sources); pick another -o", out_dir)
    check_output_dir(out_dir, "ingest", overwrite=overwrite, utf8=True)


def _old_manifest(out_dir: Path) -> dict | None:
    """The manifest of a previous run, or None when absent, unreadable or of another format."""
    if not out_dir.is_dir():
        return None
    try:
        return read_manifest(out_dir)
    except InputError:  # an old format or a broken file: not up to date, just rewrite
        return None


def _intact(out_dir: Path, manifest: dict) -> bool:
    try:
        return outputs_intact(out_dir, manifest)
    except (KeyError, TypeError, OSError):  # a hand-edited manifest: rewrite
        return False


def ingest_pack(
    pack: str | Path | MaterialPack,
    out_dir: str | Path,
    *,
    res: str | None = None,
    normal_convention: str | None = None,
    tile_size_m: float | None = None,
    max_pixels: int = imageio.DEFAULT_MAX_PIXELS,
    force: bool = False,
    overwrite: bool = False,
    max_memory: int = imageio.DEFAULT_MAX_MEMORY,
    workers: int | None = None,
) -> MaterialPack:
    """Ingest a raw pack (folder, .zip, or a MaterialPack from load_pack) into ``out_dir``.

    Returns the written pack (maps point at the outputs). Its ``manifest`` is material.json
    plus one key not on disk: ``status`` = "written" or "unchanged" (re-run on the same
    inputs and options with intact outputs does nothing). An existing ``out_dir`` is replaced
    only when it is texprep's ingest output with unedited files (``overwrite``: edited or another
    command's files too); files texprep did not write are never deleted (docs/safety.md).
    ``workers`` caps the outputs written at once (None: budget.WORKERS); the files are the same.
    """
    if isinstance(pack, MaterialPack):
        if pack.root is None:
            raise InputError(f"material pack {pack.name!r} has no root folder or zip to read")
        opts = pack.manifest.get("options", {})  # a plan from load_pack keeps its choices
        res = res if res is not None else opts.get("res")
        normal_convention = normal_convention or opts.get("normal_convention")
        pack = pack.root
    if tile_size_m is not None and not (math.isfinite(tile_size_m) and tile_size_m > 0):
        raise InputError(f"tile_size_m must be positive, got {tile_size_m}")
    src, out_dir = Path(pack), Path(out_dir)
    if not max_pixels > 0:
        raise InputError(f"max_pixels must be a positive number of pixels, got {max_pixels}")
    check_out_dir(out_dir, src, overwrite=overwrite)
    options = {"res": res, "normal_convention": normal_convention, "tile_size_m": tile_size_m}
    with open_pack(src, max_bytes=max_pixels * 16, exclude=out_dir) as (kind, files):
        plan = plan_pack(src, kind, files, res=res, normal_convention=normal_convention, max_pixels=max_pixels,
                         max_memory=max_memory, workers=workers)  # refuses a plan over the memory budget before decoding
        fp = fingerprint({c.file.name: c.sha256 for c in plan.candidates}, options)
        old = _old_manifest(out_dir)
        if not force and old is not None and old.get("fingerprint") == fp and _intact(out_dir, old):
            return pack_from_manifest(out_dir, {**old, "status": "unchanged"})
        # re-checked just before the swap: a user may have added a file meanwhile
        with atomic_dir(out_dir, verify=lambda: check_output_dir(out_dir, "ingest", overwrite=overwrite)) as tmp:
            maps = _write_maps(plan, tmp, max_pixels)
            manifest = _manifest(plan, maps, options, fp)
            text = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
            (tmp / MANIFEST_NAME).write_text(text, "utf-8")
            write_record(tmp, "ingest")  # proves the folder ours to the next run (docs/safety.md)
    return pack_from_manifest(out_dir, {**manifest, "status": "written"})
