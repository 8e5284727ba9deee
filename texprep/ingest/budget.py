"""Memory budget of an ingest, from image headers only, checked before anything is decoded.

The outputs are written by up to WORKERS threads at once, so the peak is the sum of the WORKERS
largest steps (one thread when that sum is over the budget: then the largest step). A step
holds what it decodes at once plus its working copies (docs/ingest.md, "Memory budget"), per map:

    decode(map, n)  = w·h·(C + n)·b   reading n of the file's C channels (OIIO's buffer + ours)
    work(px, k, b)  = px·k·b          k channels of b bytes per sample

b = 1 for 8-bit, 2 for 16-bit and 4 for float (half is decoded to float). Every step adds
OVERHEAD (image plugins and OIIO's thread pool loaded on first use, allocator slack). The ARM
packing decodes its sources three at once only when that fits; otherwise one after the other.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from texprep.errors import InputError
from texprep.ingest.channels import ARM_LAYOUT
from texprep.ingest.imageio import ImageInfo

OVERHEAD = 32 << 20  # plugins and thread pools loaded on first use, plus allocator slack
GUESS = "normal convention guess"  # decodes in plan_pack, before and apart from the writes
_CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
WORKERS = min(2, _CORES)  # maps written at once (OIIO codes without the GIL): 2 cores' worth


@dataclass(frozen=True)
class Step:
    """One step of an ingest: what it decodes at once and the bytes it holds at its peak."""

    name: str
    nbytes: int
    files: tuple[Any, ...]  # the Candidates it decodes, largest first


def sample_bytes(info: ImageInfo) -> int:
    return 4 if info.is_float else (2 if info.bit_depth == 16 else 1)


def decode(info: ImageInfo, n: int | None = None) -> int:
    """Peak bytes while decoding ``n`` channels (all if None): the decoder's copy plus ours."""
    n = info.channels if n is None else min(n, info.channels)
    return info.pixels * (info.channels + n) * sample_bytes(info)


def _copy_step(c: Any) -> int:
    return decode(c.info)  # decoded once to refuse corrupt data, then copied as bytes


def _to8(info: ImageInfo) -> int:
    """Bytes per sample to_uint8 holds: float clip/scale copies, two uint32 temps for 16-bit."""
    return 8 if info.is_float or info.bit_depth == 16 else 1


def albedo_step(c: Any, copy: bool) -> int:
    i = c.info
    if copy:
        return _copy_step(c)
    # float: the sRGB encode holds ~4 float RGBA copies; ints: grey->RGB repeat, to_uint8 temps
    work = 16 if i.is_float else sample_bytes(i)
    return decode(i, 4) + i.pixels * 4 * (work + _to8(i)) + 2 * i.pixels * 4


def normal_step(c: Any) -> int:
    i = c.info
    return decode(i, 3) + i.pixels * 3 * _to8(i) + 3 * i.pixels * 3  # rgb, its DX flip, the write


def arm_task(c: Any, w: int, h: int) -> int:
    """One ARM source: decode channel 0, resample to (w, h), round to 8 bits."""
    i, b = c.info, sample_bytes(c.info)
    resized = 0 if (i.width, i.height) == (w, h) else 2 * i.pixels * b + 2 * w * h * b
    return decode(i, 1) + resized + w * h * _to8(i) + w * h


def arm_size(parts: list[Any]) -> tuple[int, int]:
    """The ARM's (w, h): the largest source by pixel count, the first on a tie (pack_arm)."""
    best = max(parts, key=lambda c: c.info.pixels)
    return best.info.width, best.info.height


def arm_step(parts: list[Any], parallel: bool) -> int:
    w, h = arm_size(parts)
    tasks = [arm_task(c, w, h) for c in parts]
    return (sum(tasks) if parallel else max(tasks)) + 2 * w * h * 3  # the packed image + its write


def arm_from_file_step(c: Any, copy: bool) -> int:
    i = c.info
    return _copy_step(c) if copy else decode(i, 3) + i.pixels * 3 * _to8(i) + 2 * i.pixels * 3


def displacement_step(c: Any, copy: bool) -> int:
    i = c.info
    return _copy_step(c) if copy else decode(i, 1) + i.pixels * 4 * 3  # clip/round temps, the result


def passthrough_step(c: Any, copy: bool) -> int:
    i = c.info
    # re-encoding: OpenImageIO's reader and writer each keep a full copy besides ours
    return _copy_step(c) if copy else 2 * decode(i) + 4 * i.pixels * i.channels * sample_bytes(i)


def guess_step(normal: Any, disp: Any) -> int:
    n, d = normal.info, disp.info
    resized = 0 if (n.width, n.height) == (d.width, d.height) else 3 * n.pixels * sample_bytes(d)
    return decode(n, 3) + decode(d, 1) + resized


def steps(plan: Any, guess: bool) -> list[Step]:
    """Every step the plan's ingest will take, with its peak bytes (ARM as arm_workers runs it)."""
    from texprep.ingest.outputs import copyable  # outputs imports this module

    chosen, out = plan.chosen, []
    if guess:
        out.append(Step(GUESS, OVERHEAD + guess_step(chosen["normal"], chosen["displacement"]),
                        (chosen["normal"], chosen["displacement"])))
    for role, c in chosen.items():  # ao/roughness/metalness are also written on their own
        if role == "albedo":
            n = albedo_step(c, copyable(c.info, role))
        elif role == "normal":  # the convention may be guessed later: the re-encode bounds a copy too
            n = normal_step(c)
        elif role == "arm":
            n = arm_from_file_step(c, copyable(c.info, role))
        elif role == "displacement":
            n = displacement_step(c, copyable(c.info, role))
        else:
            n = passthrough_step(c, copyable(c.info, role))
        out.append(Step(role, OVERHEAD + n, (c,)))
    parts = [chosen[r] for r in ARM_LAYOUT if r in chosen]
    if parts and "arm" not in chosen:
        big = tuple(sorted(parts, key=lambda c: -c.info.pixels * c.info.channels * sample_bytes(c.info)))
        out.append(Step("arm packing", OVERHEAD + arm_step(parts, parallel=arm_workers(plan) > 1), big))
    return out


def arm_workers(plan: Any) -> int:
    """3 threads for the ARM packing when three decodes at once fit the budget, else 1."""
    parts = [plan.chosen[r] for r in ARM_LAYOUT if r in plan.chosen]
    limit = getattr(plan, "max_memory", None)
    if not parts or limit is None or OVERHEAD + arm_step(parts, parallel=True) <= limit:
        return 3
    return 1


def writers(plan: Any) -> int:
    """Threads writing outputs at once: the most (up to ``plan.max_workers``, else WORKERS) whose
    largest steps fit the budget together; 1 when even two do not."""
    sizes = sorted((s.nbytes for s in steps(plan, guess=False)), reverse=True)
    limit = getattr(plan, "max_memory", None)
    most = getattr(plan, "max_workers", None) or WORKERS
    for n in range(min(most, len(sizes)), 1, -1):
        if limit is None or sum(sizes[:n]) <= limit:
            return n
    return 1


def _gib(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**28 else f"{n / 2**20:.0f} MiB"


def check(plan: Any, max_memory: int, guess: bool) -> int:
    """Refuse the plan when one step would hold more than ``max_memory``; return the peak: the
    guess (alone, before any write) or the ``writers(plan)`` largest writes held at once."""
    all_steps = steps(plan, guess)
    if not all_steps:
        return 0
    worst = max(all_steps, key=lambda s: s.nbytes)
    if worst.nbytes > max_memory:
        c = worst.files[0]
        i = c.info
        raise InputError(
            f"{worst.name} would hold about {_gib(worst.nbytes)} at once, over max_memory "
            f"{_gib(max_memory)}; largest file {i.width}x{i.height}x{i.channels} {i.bit_depth}-bit "
            f"(downsize it, or raise max_memory on a machine with more RAM)",
            c.file.label,
        )
    together = sorted((s.nbytes for s in all_steps if s.name != GUESS), reverse=True)[: writers(plan)]
    return max(worst.nbytes, sum(together))


def parse_size(text: str | int | None, default: int) -> int:
    """'8G', '512M', '1.5GiB' or a plain number of bytes -> bytes (powers of 1024)."""
    import re

    if text is None:
        return default
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]?)(?:i?b)?\s*", str(text), re.IGNORECASE)
    if m is None:
        raise InputError(f"max_memory must look like 8G, 512M or a number of bytes, got {text!r}")
    value = float(m[1]) * 1024 ** " kmgt".index(m[2].lower() or " ")
    if not 0 < value < 2**60:
        raise InputError(f"max_memory must be positive, got {text!r}")
    return int(value)
