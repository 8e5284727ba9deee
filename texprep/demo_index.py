"""D/index.html: one page linking every picture the demo's recipes wrote (relative links, all
inside D), and the report. It is texprep's own file when its first line's hash matches the rest,
so a second demo replaces it and a user's index.html is kept (unless ``overwrite``)."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

from texprep.errors import InputError

INDEX = "index.html"
_STAMP = "<!-- texprep demo index sha256:{} -->\n"


def _rel(path: str | Path, out: Path) -> str | None:
    """``path`` relative to ``out`` as a URL path, or None when it is not inside ``out``."""
    p = Path(os.path.abspath(path))
    root = Path(os.path.abspath(out))
    return p.relative_to(root).as_posix() if p.is_relative_to(root) else None


def _figure(path: str | Path, out: Path, caption: str) -> str:
    rel = _rel(path, out)
    if rel is None:
        return ""
    href = escape(rel, quote=True)
    return (f'<figure><a href="{href}"><img src="{href}" alt="{escape(caption, quote=True)}" loading="lazy"></a>'
            f"<figcaption>{escape(caption)}</figcaption></figure>")


def _link(path: str | Path, out: Path) -> str:
    rel = _rel(path, out)
    return "" if rel is None else f'<a href="{escape(rel, quote=True)}">{escape(rel)}</a>'


def index_html(out: Path, *, sheets: Mapping[str, str], steps: Sequence[Mapping[str, Any]],
               report: Mapping[str, str]) -> str:
    """The page (without its stamp line)."""
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8"><title>texprep demo</title>',
             "<style>body{font:14px sans-serif;margin:1.5em;max-width:80em}figure{display:inline-block;margin:.4em;"
             "vertical-align:top}img{max-width:36em;border:1px solid #ccc}figcaption{font-size:12px}</style>",
             "</head><body>", "<h1>texprep demo</h1>",
             "<p>Every file below was written by a recipe in texprep's pipelines/ (docs/recipes.md). "
             "Orbit a glb with <code>texprep view FILE.glb</code>.</p>"]
    if report.get("html"):
        parts.append(f"<p>Distortion report: {_link(report['html'], out)}</p>")
    parts.append("<h2>UV methods: contact sheets (pipelines/demo.toml)</h2>")
    parts.append("<p>Rows: methods; columns: views. pbr: the sample pack; checker: the UVs.</p>")
    parts += [_figure(path, out, Path(name).stem) for name, path in sorted(sheets.items())]
    for step in steps:
        parts.append(f"<h2>{escape(str(step['name']))} (pipelines/{escape(str(step['recipe']))})</h2>")
        if step.get("error"):
            parts.append(f"<p>failed: {escape(str(step['error']))}</p>")
        glbs = [x for x in (_link(g, out) for g in step.get("glbs", ())) if x]
        if glbs:
            parts.append("<p>" + ", ".join(glbs) + "</p>")
        parts += [_figure(p, out, Path(p).stem) for p in step.get("pictures", ())]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _owned(text: str) -> bool:
    first, _, rest = text.partition("\n")
    return first + "\n" == _STAMP.format(hashlib.sha256(rest.encode("utf-8")).hexdigest())


def write_index(out: str | Path, *, sheets: Mapping[str, str], steps: Sequence[Mapping[str, Any]],
                report: Mapping[str, str], overwrite: bool = False) -> Path:
    """Write ``out``/index.html atomically; refuse a file there texprep did not write (or a link)."""
    from texprep.atomic import write_text
    from texprep.ownership import preflight

    out = Path(out)
    target = out / INDEX
    preflight(target, folder=False)
    if os.path.lexists(target) and not overwrite:
        if os.path.islink(target):
            raise InputError("output is a symlink; texprep never writes through one; pass --overwrite to replace the link", target)
        try:
            text = target.read_text("utf-8")
        except (OSError, UnicodeDecodeError):
            text = ""
        if not _owned(text):
            raise InputError("exists and was not written by texprep; pass --overwrite", target)
    body = index_html(out, sheets=sheets, steps=steps, report=report)
    write_text(target, _STAMP.format(hashlib.sha256(body.encode("utf-8")).hexdigest()) + body)
    return target
