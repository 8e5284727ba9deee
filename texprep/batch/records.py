"""run.json: one record per cell (inputs, stages, outputs, status) and the run's summary.

Everything but the ``timings`` keys (per cell) and the top-level ``run`` key (executor, clock
times, output folder) is a pure function of the plan and the inputs' content, so two runs of
one recipe give the same run.json apart from those keys.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from texprep import __version__
from texprep.atomic import os_error, write_text
from texprep.batch.cell import Cell
from texprep.batch.hashing import file_sha256
from texprep.errors import InputError

FORMAT = "texprep-run/1"
RUN_JSON = "run.json"
FINISHED = ("ok", "skipped")  # statuses whose outputs a later run may reuse
VOLATILE = ("timings",)  # per-cell keys that differ between two runs of the same plan


def rel_path(path: Path, out_dir: Path | None) -> str:
    """``path`` relative to the output folder when it lies inside it (portable run.json)."""
    if out_dir is not None:
        try:
            return Path(os.path.abspath(path)).relative_to(os.path.abspath(out_dir)).as_posix()
        except ValueError:
            pass
    return str(path)


def stage_list(cell: Cell) -> list[dict[str, Any]]:
    return [{"name": s.name, "options": s.as_dict()} for s in cell.stages]


def resume_key(cell: Cell, inputs: Mapping[str, Mapping[str, Any]], out_dir: Path | None) -> str:
    """sha256 over what decides a cell's outputs: values, input contents, stages, outputs, version."""
    what = {
        "values": dict(sorted(cell.values.items())),
        "inputs": {name: info["sha256"] for name, info in sorted(inputs.items())},
        "stages": stage_list(cell),
        "outputs": [rel_path(p, out_dir) for p in cell.outputs],
        "texprep": __version__,
    }
    text = json.dumps(what, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def describe_outputs(cell: Cell, out_dir: Path | None) -> list[dict[str, Any]]:
    """Each declared output's relative path, sha256 and size (InputError if one is missing)."""
    out = []
    for path in cell.outputs:
        if not Path(path).is_file():
            raise InputError("the stages finished but did not write this declared output", path)
        out.append({"path": rel_path(path, out_dir), "sha256": file_sha256(path), "bytes": Path(path).stat().st_size})
    return out


def outputs_intact(record: Mapping[str, Any], out_dir: Path | None) -> bool:
    """Every output the record lists is still there with the recorded size and hash."""
    for item in record.get("outputs", []):
        path = Path(item["path"])
        if not path.is_absolute() and out_dir is not None:
            path = out_dir / path
        try:
            if path.stat().st_size != item["bytes"] or file_sha256(path) != item["sha256"]:
                return False
        except (OSError, InputError):
            return False
    return True


def read_previous(path: Path, *, overwrite: bool = False) -> dict[str, dict[str, Any]]:
    """The finished cell records of an earlier run.json, by cell id ({} if there is none)."""
    return previous_run(path, overwrite=overwrite)[0]


def previous_run(path: Path, *, overwrite: bool = False) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """An earlier run.json's finished cells by id, and every output it proves texprep wrote
    (absolute path -> sha256: the outputs of ok and skipped cells, what failed cells wrote).

    A file there that texprep did not write (not JSON, another format) is refused, unless
    ``overwrite``: it may be the user's, and the run would replace it. A symlink is refused
    always: the record is written by rename, which would replace the link, not follow it.
    """
    if os.path.islink(path):
        raise InputError("the run record is a symlink; texprep never writes through one (remove it)", path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}, {}
    except IsADirectoryError:
        raise InputError("the run record must be a file, but a folder is there", path) from None
    except (NotADirectoryError, PermissionError) as exc:  # a parent is a file; not "not a run record"
        raise os_error(exc, path, "cannot read the run record") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise os_error(exc, path, "cannot read the run record") from None
        doc = None
    except ValueError:
        doc = None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("cells"), list):
        if overwrite:
            return {}, {}
        raise InputError(
            f"is not a texprep run record ({FORMAT}); move it away or pick another output folder", path
        )
    cells = [c for c in doc["cells"] if isinstance(c, dict) and isinstance(c.get("id"), str)]
    owned: dict[str, str] = {}
    for c in cells:
        listed = c.get("outputs", []) if c.get("status") in FINISHED else c.get("written", [])
        for item in listed if isinstance(listed, list) else []:
            if isinstance(item, dict) and isinstance(item.get("path"), str) and isinstance(item.get("sha256"), str):
                p = Path(item["path"])
                owned[os.path.abspath(p if p.is_absolute() else path.parent / p)] = item["sha256"]
    return {c["id"]: c for c in cells if c.get("status") in FINISHED}, owned


def counts(records: Iterable[Mapping[str, Any] | None], total: int) -> dict[str, int]:
    done = [r for r in records if r is not None]
    tally = {"cells": total, "ok": 0, "failed": 0, "skipped": 0}
    for rec in done:
        tally[rec["status"]] = tally.get(rec["status"], 0) + 1
    tally["pending"] = total - len(done)
    return tally


def document(plan_info: Mapping[str, Any], cells: list[dict[str, Any]], run: Mapping[str, Any]) -> dict[str, Any]:
    """The whole run.json: format, version, recipe, summary counts, cells in plan order, run."""
    return {
        "format": FORMAT,
        "texprep_version": __version__,
        "recipe": dict(plan_info),
        "summary": counts([c if c["status"] != "pending" else None for c in cells], len(cells)),
        "cells": cells,
        "run": dict(run),
    }


class RunJson:
    """run.json kept current as cells finish: rewritten atomically, throttled on big runs."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._last = 0.0
        self._cost = 0.0

    def write(self, doc: Mapping[str, Any], *, force: bool = False) -> None:
        now = time.monotonic()
        # each write rewrites the whole file: wait ten times its cost so big runs stay linear
        if not force and now - self._last < 10 * self._cost:
            return
        text = json.dumps(doc, indent=2, sort_keys=False, default=str) + "\n"
        try:
            write_text(self.path, text)
        except OSError as exc:
            raise InputError(f"cannot write the run record: {exc.strerror or exc}", self.path) from None
        self._last = time.monotonic()
        self._cost = self._last - now
