"""report.md: per-model tables (best value per column in bold), recommendations, image links."""

from __future__ import annotations

from typing import Any

from texprep.report.best import COLUMNS, FLIP_PENALTY, lookup

RULE = (
    f"Recommended = lowest L2 stretch x (1 + {FLIP_PENALTY:g} x flipped-face fraction); "
    "ties go to fewer charts, then a shorter seam, then the method order."
)


def format_value(value: float | None) -> str:
    """Numbers in tables: integers as such, others to 4 significant digits; missing as a dash."""
    if value is None:
        return "-"
    if float(value).is_integer() and abs(value) < 1e9:
        return f"{int(value)}"
    return f"{value:.4g}"


def table_rows(row: dict[str, Any]) -> list[tuple[str, list[tuple[str, bool]] | str]]:
    """Per method: its cells as (text, is_best) pairs, or the cell's error text."""
    out = []
    for cell in row["cells"]:
        if cell["status"] != "ok":
            out.append((cell["method"], cell["error"] or "failed"))
            continue
        vals = []
        for path, _label, better in COLUMNS:
            text = format_value(lookup(cell["metrics"], path))
            vals.append((text, better is not None and cell["method"] in row["best"].get(path, [])))
        out.append((cell["method"], vals))
    return out


def _esc(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(report: dict[str, Any]) -> str:
    lines = [
        "# texprep distortion report",
        "",
        f"schema {report['schema_version']}, texprep {report['generator']['version']}, {report['created']}; "
        f"tile size {report['options']['tile_size']:g}"
        + (f", pack {report['options']['pack']['name']}" if report["options"].get("pack") else ""),
        "",
        f"{report['summary']['ok']} of {report['summary']['cells']} model x method cells measured, "
        f"{report['summary']['failed']} failed.",
        "",
        "| model | faces | recommended | why |",
        "|---|---|---|---|",
    ]
    for row in report["models"]:
        rec = row["recommendation"]
        lines.append(f"| {_esc(row['name'])} | {format_value(row['faces'])} | {rec['method'] or '-'} | {_esc(rec['reason'])} |")
    lines += ["", RULE, ""]
    if report["images"].get("methods"):
        lines += [f"![methods compared across models]({report['images']['methods']})", ""]
    header = "| method | " + " | ".join(_esc(label) for _p, label, _b in COLUMNS) + " |"
    for row in report["models"]:
        lines += [f"## {_esc(row['name'])}", ""]
        lines.append(
            f"`{row['path'] or row['name']}`: {format_value(row['faces'])} faces, "
            f"{'has' if row['has_uvs'] else 'no'} UVs of its own." + (f" Load error: {row['error']}" if row["error"] else "")
        )
        lines += ["", header, "|" + "---|" * (len(COLUMNS) + 1)]
        for method, vals in table_rows(row):
            if isinstance(vals, str):
                lines.append(f"| {method} | error: {_esc(vals)} |" + " |" * (len(COLUMNS) - 1))
            else:
                lines.append(f"| {method} | " + " | ".join(f"**{t}**" if best else t for t, best in vals) + " |")
        rec = row["recommendation"]
        lines += ["", f"**Recommended: {rec['method'] or 'none'}** ({rec['reason']}). Bold: best in its column.", ""]
        for cell in row["cells"]:
            imgs = cell.get("images") or {}
            if imgs.get("uv"):
                lines += [f"![{cell['method']} UV heat maps]({imgs['uv']})", f"![{cell['method']} 3D heat maps]({imgs['view3d']})", "", f"*{imgs['caption']}*", ""]
            elif imgs.get("error"):
                lines += [f"*{cell['method']}: figures failed: {imgs['error']}*", ""]
    return "\n".join(lines) + "\n"
