"""report.html: one self-contained file (inline CSS, PNGs as base64 data URIs, no scripts)."""

from __future__ import annotations

import base64
from html import escape
from typing import Any

from texprep.report.best import COLUMNS
from texprep.report.markdown import (
    LEGEND,
    RULE,
    SCREEN_COLUMNS,
    format_value,
    renders_note,
    screen_rows,
    table_rows,
)

CSS = """
body{font-family:system-ui,sans-serif;margin:2em;max-width:1500px;color:#222}
table{border-collapse:collapse;margin:.5em 0 1em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right;font-size:.9em}
th:first-child,td:first-child{text-align:left}
td.best{background:#cdeccd;font-weight:bold}
td.warn{background:#f8dcb4;color:#7a3d00}
td.error{color:#a00;text-align:left}
tr.recommended td:first-child{font-weight:bold}
figure{margin:.5em 0 1.5em}img{max-width:100%}
figcaption{font-size:.85em;color:#555}
"""


def _img(images: dict[str, bytes], rel: str | None, alt: str) -> str:
    if not rel or rel not in images:
        return ""
    data = base64.b64encode(images[rel]).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{escape(alt)}">'


def _model_table(row: dict[str, Any]) -> str:
    head = "".join(f"<th>{escape(label)}</th>" for _p, label, _b in COLUMNS)
    out = [f"<table><tr><th>method</th>{head}</tr>"]
    for method, vals in table_rows(row):
        cls = ' class="recommended"' if method == row["recommendation"]["method"] else ""
        if isinstance(vals, str):
            out.append(f'<tr><td>{escape(method)}</td><td class="error" colspan="{len(COLUMNS)}">error: {escape(vals)}</td></tr>')
            continue
        tds = "".join(f'<td class="{state}">{escape(t)}</td>' if state else f"<td>{escape(t)}</td>" for t, state in vals)
        out.append(f"<tr{cls}><td>{escape(method)}</td>{tds}</tr>")
    out.append("</table>")
    return "".join(out)


def render_html(report: dict[str, Any], images: dict[str, bytes]) -> str:
    """The whole report; ``images`` maps the report's relative PNG names to their bytes."""
    opts = report["options"]
    pack = f", pack {escape(opts['pack']['name'])}" if opts.get("pack") else ""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8"><title>texprep distortion report</title>',
        f"<style>{CSS}</style></head><body>",
        "<h1>texprep distortion report</h1>",
        f"<p>schema {report['schema_version']}, texprep {escape(report['generator']['version'])}, "
        f"tile size {opts['tile_size']:g}{pack}. "
        f"{report['summary']['ok']} of {report['summary']['cells']} model &times; method cells measured, "
        f"{report['summary']['failed']} failed.</p>",
        "<h2>Recommendations</h2><table><tr><th>model</th><th>faces</th><th>recommended</th><th>why</th></tr>",
    ]
    for row in report["models"]:
        rec = row["recommendation"]
        parts.append(
            f"<tr><td>{escape(row['name'])}</td><td>{format_value(row['faces'])}</td>"
            f"<td>{escape(rec['method'] or '-')}</td><td>{escape(rec['reason'])}</td></tr>"
        )
    parts.append(f"</table><p>{escape(RULE)}</p>")
    note = renders_note(report)
    if note:
        parts.append(f"<p>{escape(note)}</p>")
    bars = _img(images, report["images"].get("methods"), "methods compared across models")
    if bars:
        parts.append(f"<figure>{bars}<figcaption>Methods compared across models; x marks a failed cell.</figcaption></figure>")
    for row in report["models"]:
        rec = row["recommendation"]
        parts.append(f"<h2>{escape(row['name'])}</h2>")
        uvs = "has" if row["has_uvs"] else "no"
        err = f" Load error: {escape(row['error'])}" if row["error"] else ""
        parts.append(f"<p><code>{escape(row['path'] or row['name'])}</code>: {format_value(row['faces'])} faces, {uvs} UVs of its own.{err}</p>")
        parts.append(_model_table(row))
        parts.append(f"<p><b>Recommended: {escape(rec['method'] or 'none')}</b> ({escape(rec['reason'])}). {escape(LEGEND)}</p>")
        screen = screen_rows(row)
        if screen:
            head = "".join(f"<th>{escape(label)}</th>" for _p, label in SCREEN_COLUMNS)
            body = "".join(f"<tr><td>{escape(m)}</td><td>{escape(v)}</td>" + "".join(f"<td>{x}</td>" for x in vals) + "</tr>"
                           for m, v, vals in screen)
            parts.append(f"<p>Screen space (as the camera sees it):</p><table><tr><th>method</th><th>view</th>{head}</tr>{body}</table>")
        for cell in row["cells"]:
            shots = cell.get("renders") or {}
            if shots.get("pbr"):
                pbr = _img(images, shots["pbr"], f"{cell['method']} pbr render")
                chk = _img(images, shots["checker"], f"{cell['method']} checker render")
                parts.append(f"<figure>{pbr}{chk}<figcaption>{escape(row['name'])} / {escape(cell['method'])}: pbr and checker, "
                             f"{escape(shots['view'])} view</figcaption></figure>")
            elif shots.get("error"):
                parts.append(f"<p>{escape(cell['method'])}: renders failed: {escape(shots['error'])}</p>")
            imgs = cell.get("images") or {}
            if imgs.get("uv"):
                uv = _img(images, imgs["uv"], f"{cell['method']} UV heat maps")
                v3 = _img(images, imgs["view3d"], f"{cell['method']} 3D heat maps")
                parts.append(f"<figure>{uv}{v3}<figcaption>{escape(imgs['caption'])}</figcaption></figure>")
            elif imgs.get("error"):
                parts.append(f"<p>{escape(cell['method'])}: figures failed: {escape(imgs['error'])}</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
