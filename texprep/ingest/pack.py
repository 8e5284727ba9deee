"""Scan a pack, recognise its maps and choose one file per role (the plan, nothing written)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from texprep.errors import InputError
from texprep.ingest import budget, imageio
from texprep.ingest.channels import ARM_LAYOUT, guess_convention
from texprep.ingest.hashing import sha256_file
from texprep.ingest.naming import ROLES, NameMatch, parse_name
from texprep.ingest.source import PackFile

CONVENTIONS = ("gl", "dx")
# what an unqualified "normal" means per naming style: old ambientCG "_Normal" maps are DirectX
STYLE_CONVENTION = {"ambientcg": "dx", "polyhaven": "gl", "generic": "gl"}
_DECIDED = {"option": "from --normal-convention", "name": "from the file name"}  # not guesses


@dataclass(frozen=True)
class Candidate:
    """A recognised image of the pack with its header facts."""

    file: PackFile
    match: NameMatch
    info: imageio.ImageInfo
    sha256: str

    @property
    def rank(self) -> tuple[int, bool, bool]:
        # the choice rule: more bits, then lossless, then an OpenGL normal (no conversion)
        return (self.info.bit_depth, self.info.lossless, self.match.convention == "gl")

    def describe(self) -> str:
        i = self.info
        return f"{self.file.name} ({i.width}x{i.height}, {i.bit_depth}-bit {i.format})"


@dataclass
class Plan:
    """Which file serves which role, and everything that was left out and why."""

    name: str
    root: Path
    kind: str
    chosen: dict[str, Candidate]
    candidates: list[Candidate] = field(default_factory=list)
    normal_convention: str | None = None
    convention_source: str | None = None
    left_out: list[dict[str, str]] = field(default_factory=list)
    ignored: list[dict[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    assumed: list[str] = field(default_factory=list)  # guesses and defaults, said in the summary
    max_memory: int | None = None  # the budget the writers keep to (budget.arm_workers, writers)
    max_workers: int | None = None  # outputs written at once at most (None: budget.WORKERS)
    peak_memory: int = 0  # the estimated peak: the writes in flight at once, or the guess (budget.check)

    @property
    def resolution(self) -> tuple[int, int]:
        sizes = [(c.info.width, c.info.height) for c in self.chosen.values()]
        return max(sizes, key=lambda s: s[0] * s[1]) if sizes else (0, 0)


def parse_res(res: str | None) -> tuple[int, int | None] | None:
    """'1k' / '2K' -> (1024, None) longest side; '2048' likewise; '1024x512' -> exact size."""
    if res is None:
        return None
    text = str(res).strip().lower()
    if m := re.fullmatch(r"(\d+)k", text):
        return int(m[1]) * 1024, None
    if m := re.fullmatch(r"(\d+)", text):
        return int(m[1]), None
    if m := re.fullmatch(r"(\d+)x(\d+)", text):
        return int(m[1]), int(m[2])
    raise InputError(f"res must look like 1k, 2048 or 1024x512, got {res!r}")


def _res_ok(info: imageio.ImageInfo, want: tuple[int, int | None]) -> bool:
    if want[1] is None:
        return max(info.width, info.height) == want[0]
    return (info.width, info.height) == want


def _why(best: Candidate, other: Candidate) -> str:
    if best.info.bit_depth != other.info.bit_depth:
        return f"{best.info.bit_depth}-bit beats {other.info.bit_depth}-bit"
    if best.info.lossless != other.info.lossless:
        return "lossless beats lossy"
    return "OpenGL normal needs no conversion"


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("._") or "material"


def _recognise(files: list[PackFile], max_pixels: int, plan: Plan) -> list[Candidate]:
    cands = []
    for f in files:
        match = parse_name(Path(f.name).name)
        if match is None:
            plan.ignored.append({"file": f.name, "reason": "name not recognised as a texture map"})
            continue
        info = imageio.probe(f.path, max_pixels)  # header only: refuses bombs before decoding
        cands.append(Candidate(f, match, info, sha256_file(f.path)))
    return cands


def _material_name(cands: list[Candidate], root: Path, kind: str) -> str:
    slugs = {c.match.slug.casefold(): c.match.slug for c in cands if c.match.slug}
    if len(slugs) > 1:
        raise InputError(
            f"files of several materials in one pack ({', '.join(sorted(slugs.values()))}); "
            "ingest one material per folder",
            root,
        )
    fallback = root.stem if kind == "zip" else root.name
    return _safe_name(next(iter(slugs.values()), fallback))


def _choose(role: str, cands: list[Candidate], want, res: str | None, plan: Plan) -> Candidate | None:
    if want is not None:
        keep = [c for c in cands if _res_ok(c.info, want)]
        for c in cands:
            if c not in keep:
                plan.left_out.append({"file": c.file.name, "role": role, "reason": f"{c.info.width}x{c.info.height} is not --res {res}"})
        cands = keep
    if not cands:
        return None
    sizes = sorted({(c.info.width, c.info.height) for c in cands})
    if len(sizes) > 1:
        listing = ", ".join(c.describe() for c in cands)
        raise InputError(f"{role}: files at several resolutions: {listing}; pick one with res", cands[0].file.label)
    cands = sorted(cands, key=lambda c: c.rank, reverse=True)
    if len(cands) > 1 and cands[0].rank == cands[1].rank:
        raise InputError(
            f"two files for {role} and no rule to choose (same size, bit depth and format): "
            f"{cands[0].file.name} and {cands[1].file.name}; remove one",
            cands[1].file.label,
        )
    for c in cands[1:]:
        plan.left_out.append({"file": c.file.name, "role": role, "reason": f"{cands[0].file.name} chosen: {_why(cands[0], c)}"})
    return cands[0]


def _decide_convention(plan: Plan, override: str | None, max_pixels: int) -> None:
    normal = plan.chosen.get("normal")
    if normal is None:
        return
    if override is not None:
        plan.normal_convention, plan.convention_source = override, "option"
    elif normal.match.convention is not None:
        plan.normal_convention, plan.convention_source = normal.match.convention, "name"
    else:
        guess = None
        disp = plan.chosen.get("displacement")
        if disp is not None:  # the name says nothing: ask the height map which way is up
            if normal.info.channels < 3:
                raise InputError(f"a normal map needs 3 channels, this one has {normal.info.channels}", normal.file.label)
            rgb = imageio.read(normal.file.path, max_pixels, channels=3)[0]
            guess = guess_convention(rgb, imageio.read(disp.file.path, max_pixels, channels=1)[0])
        if guess is not None:
            plan.normal_convention, plan.convention_source = guess, "guessed from displacement"
        else:
            plan.normal_convention = STYLE_CONVENTION[normal.match.style]
            plan.convention_source = f"default for {normal.match.style} names"


def plan_pack(
    root: Path,
    kind: str,
    files: list[PackFile],
    *,
    res: str | None = None,
    normal_convention: str | None = None,
    max_pixels: int = imageio.DEFAULT_MAX_PIXELS,
    max_memory: int = imageio.DEFAULT_MAX_MEMORY,
    workers: int | None = None,
) -> Plan:
    """Recognise every file, then choose one per role by the documented rule (docs/ingest.md).

    Only headers are read until the memory budget is checked (budget.py); the first decode
    (the normal convention guess) comes after.
    """
    if normal_convention is not None and normal_convention not in CONVENTIONS:
        raise InputError(f"normal_convention must be gl or dx, got {normal_convention!r}")
    if isinstance(max_memory, bool) or not isinstance(max_memory, int) or max_memory <= 0:
        raise InputError(f"max_memory must be a positive number of bytes, got {max_memory!r}")
    want = parse_res(res)
    if not files:
        raise InputError("the pack is empty", root)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers must be a positive number of threads, got {workers!r}")
    plan = Plan(name="", root=root, kind=kind, chosen={}, max_memory=max_memory, max_workers=workers)
    cands = _recognise(files, max_pixels, plan)
    plan.candidates = cands
    if not cands:
        some = ", ".join(f.name for f in files[:3])
        raise InputError(
            f"no texture map recognised among {len(files)} files ({some}); expected names like "
            "<slug>_diff_1k.jpg, <ID>_1K_Color.jpg or albedo.png",
            root,
        )
    plan.name = _material_name(cands, root, kind)
    by_role: dict[str, list[Candidate]] = {}
    for c in cands:
        by_role.setdefault(c.match.role, []).append(c)
    for role in ROLES:
        if role in by_role and (best := _choose(role, by_role[role], want, res, plan)):
            plan.chosen[role] = best
    if not plan.chosen:
        raise InputError(f"no map at res {res}", root)
    normal = plan.chosen.get("normal")
    guess = (normal is not None and normal_convention is None and normal.match.convention is None
             and "displacement" in plan.chosen)
    plan.peak_memory = budget.check(plan, max_memory, guess)  # before the first decode
    _decide_convention(plan, normal_convention, max_pixels)
    plan.assumed = _assumptions(plan)
    if "arm" in plan.chosen:
        separate = [r for r in ARM_LAYOUT if r in plan.chosen]
        if separate:
            plan.notes.append(
                f"ARM passed through from {plan.chosen['arm'].file.name}; separate "
                f"{', '.join(separate)} not repacked into it (kept as their own outputs)"
            )
    return plan


def _assumptions(plan: Plan) -> list[str]:
    """What the output rests on that no file said: a guessed convention, glTF default values."""
    out, how = [], _DECIDED.get(plan.convention_source or "", plan.convention_source)
    if plan.normal_convention == "dx":
        out.append(f"normal: green inverted (DirectX {how})")
    elif plan.normal_convention == "gl" and plan.convention_source not in _DECIDED:
        out.append(f"normal: kept as OpenGL ({how})")
    defaults = [r for r in ("albedo", "normal") if r not in plan.chosen]
    if "arm" not in plan.chosen:  # an ARM file has all three; a packed one fills what is missing
        defaults += [r for r in ARM_LAYOUT if r not in plan.chosen]
    if defaults:
        out.append(f"{', '.join(defaults)}: glTF default{'s' if len(defaults) > 1 else ''}")
    return out


def plan_summary(plan: Plan) -> dict[str, Any]:
    """The plan as plain data (what load_pack puts in a raw pack's manifest)."""
    return {
        "name": plan.name,
        "source": {"path": str(plan.root), "kind": plan.kind},
        "chosen": {r: c.file.name for r, c in plan.chosen.items()},
        "normal_convention": {"source": plan.normal_convention, "decided_by": plan.convention_source},
        "left_out": plan.left_out,
        "ignored": plan.ignored,
        "notes": plan.notes,
        "assumed": plan.assumed,
    }


def colorspace(role: str) -> str:
    return ROLES[role][0]
