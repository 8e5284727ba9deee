"""report.md: per-model tables (best per column in bold, defects flagged), recommendations, images."""

from __future__ import annotations

from typing import Any

from texprep.report.best import COLUMNS, FLIP_PENALTY, OVERLAP_LIMIT, defects
from texprep.select import lookup

RULE = (
    f"Recommended = lowest L2 stretch x (1 + {FLIP_PENALTY:g} x (flipped-face fraction + UV overlap)); "
    f"UV overlap counts above {OVERLAP_LIMIT:.0%}; ties go to fewer charts, then a shorter seam, then the method order."
)
WARN = "\u26a0"  # warning sign: the cell is a defect, not a value to compare
LEGEND = (
    f"Best in its column: bold (green in HTML). {WARN}: a defect (flipped faces, UV overlap above {OVERLAP_LIMIT:.0%}: "
    "charts share texels, packing above 1). Charts, seam length and packing are ranked only among methods without defects."
)
PERCENT = {"uv_overlap"}  # columns shown as a percentage


def format_value(value: float | None) -> str:
    """Numbers in tables: integers as such, others to 4 significant digits; missing as a dash."""
    if value is None:
        return "-"
    if float(value).is_integer() and abs(value) < 1e9:
        return f"{int(value)}"
    return f"{value:.4g}"


def format_percent(value: float | None) -> str:
    """A fraction as a percentage: 0 exactly as 0%, small ones with a decimal (0.4%)."""
    if value is None:
        return "-"
    return "0%" if value == 0 else f"{value:.1%}" if value < 0.1 else f"{value:.0%}"


def table_rows(row: dict[str, Any]) -> list[tuple[str, list[tuple[str, str]] | str]]:
    """Per method: its cells as (text, state) pairs, state "best", "warn" (a defect) or "";
    or the cell's error text."""
    out = []
    for cell in row["cells"]:
        if cell["status"] != "ok":
            out.append((cell["method"], cell["error"] or "failed"))
            continue
        vals = []
        flagged = defects(cell["metrics"], row.get("overlap_rule", "unique"))
        for path, _label, better in COLUMNS:
            value = lookup(cell["metrics"], path)
            text = format_percent(value) if path in PERCENT else format_value(value)
            if path in flagged:
                vals.append((f"{WARN} {text} ({flagged[path]})" if path == "packing_efficiency" else f"{WARN} {text}", "warn"))
            else:
                vals.append((text, "best" if better is not None and cell["method"] in row["best"].get(path, []) else ""))
        out.append((cell["method"], vals))
    return out


SCREEN_COLUMNS = (("l2_stretch", "L2 stretch"), ("linf_stretch", "Linf stretch"), ("angle.mean", "angle K mean"),
                  ("angle.p95", "angle K p95"), ("area.mean_abs_log", "area |log| mean"), ("pixels", "pixels"))


def screen_rows(row: dict[str, Any]) -> list[tuple[str, str, list[str]]]:
    """(method, view, values) of the screen-space metrics: the distortion as the camera sees it."""
    out = []
    for cell in row["cells"]:
        for view, figures in (cell.get("screen_metrics") or {}).items():
            out.append((cell["method"], view, [format_value(lookup(figures, tuple(p.split(".")))) for p, _ in SCREEN_COLUMNS]))
    return out


def renders_note(report: dict[str, Any]) -> str | None:
    """One line on the renders: view, size and environment, or why they were skipped."""
    info = report.get("renders")
    if not info:
        return None
    if info.get("note"):
        return info["note"]
    return (f"Renders: {info['view']} view, {info['size']} px, environment {info['environment']}, "
            f"GL {info['renderer']}. Screen-space metrics: the report's metrics over the pixels the camera sees "
            "(each face weighted by its pixels; docs/render.md).")


def _esc(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(report: dict[str, Any]) -> str:
    lines = [
        "# texprep distortion report",
        "",
        f"schema {report['schema_version']}, texprep {report['generator']['version']}; "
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
    note = renders_note(report)
    if note:
        lines += [note, ""]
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
                lines.append(f"| {method} | " + " | ".join(f"**{_esc(t)}**" if state == "best" else _esc(t) for t, state in vals) + " |")
        rec = row["recommendation"]
        lines += ["", f"**Recommended: {rec['method'] or 'none'}** ({rec['reason']}). {LEGEND}", ""]
        screen = screen_rows(row)
        if screen:
            lines += ["Screen space (as the camera sees it):", "",
                      "| method | view | " + " | ".join(_esc(label) for _p, label in SCREEN_COLUMNS) + " |",
                      "|" + "---|" * (len(SCREEN_COLUMNS) + 2)]
            lines += [f"| {m} | {v} | " + " | ".join(vals) + " |" for m, v, vals in screen]
            lines.append("")
        for cell in row["cells"]:
            shots = cell.get("renders") or {}
            if shots.get("pbr"):
                lines += [f"![{cell['method']} pbr render]({shots['pbr']}) ![{cell['method']} checker render]({shots['checker']})", "",
                          f"*{row['name']} / {cell['method']}: pbr and checker, {shots['view']} view*", ""]
            elif shots.get("error"):
                lines += [f"*{cell['method']}: renders failed: {shots['error']}*", ""]
            imgs = cell.get("images") or {}
            if imgs.get("uv"):
                lines += [f"![{cell['method']} UV heat maps]({imgs['uv']})", f"![{cell['method']} 3D heat maps]({imgs['view3d']})", "", f"*{imgs['caption']}*", ""]
            elif imgs.get("error"):
                lines += [f"*{cell['method']}: figures failed: {imgs['error']}*", ""]
    return "\n".join(lines) + "\n"
