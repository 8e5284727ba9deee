"""Stage ``render``: PNG previews of the asset, one per view x mode, and its screen metrics.

``file`` is a template with ``{view}`` and ``{mode}`` beside the run's own fields; the
screen-space distortion of each view goes into ``Asset.metrics.screen[view]``. A failed
frame (a checker view of a model without UVs) is an InputError naming the model; with
``sheet`` (a .png template) the frames go onto one labelled contact sheet instead (modes as
rows, views as columns) and a failed frame is a marked cell, the rest completes. A glTF model
still on its own UVs is drawn with its own materials, per primitive, as ``texprep render``
draws it (texprep.render.job.with_file_materials).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from texprep.context import RunContext, template_fields
from texprep.errors import InputError
from texprep.registry import BatchStep, asks_for, register, register_batch
from texprep.stages.checks import need_mesh
from texprep.types import Asset


@dataclass(frozen=True)
class RenderStageOptions:
    """``views`` (named views), ``modes`` (pbr, checker, stretch, angle, area, density, seams,
    normals, tangents), ``size`` in pixels,
    ``env`` (an .hdr/.exr, None = the generated sky), ``file`` (a .png template)."""

    views: tuple[str, ...] = ("three-quarter",)
    modes: tuple[str, ...] = ("pbr", "checker")
    size: int = 512
    env: Path | None = None
    file: str = "renders/{model}_{method}_{view}_{mode}.png"
    metrics: bool = True
    sheet: str | None = None  # e.g. "sheets/{model}_{method}.png": one grid instead of files
    # a batch's folder of contact sheets, {model}_{mode}.png: methods x views, made from the
    # frames after every cell ran (texprep.render.sheet.batch_sheets)
    sheets: str | None = None

    def __post_init__(self) -> None:
        from texprep.render.camera import VIEWS
        from texprep.render.scene import MODES, RenderOptions

        for v in self.views:
            if v not in VIEWS:
                raise InputError(f"views: unknown view {v!r}; choose from {', '.join(VIEWS)}")
        for m in self.modes:
            if m not in MODES or m == "faces":  # faces needs colours the stage has none of
                names = ", ".join(k for k in MODES if k != "faces")
                raise InputError(f"modes: unknown mode {m!r}; choose from {names}")
        RenderOptions(size=self.size)  # checks size
        template_fields(self.file)
        if not self.file.endswith(".png"):
            raise InputError(f"file must end in .png, got {self.file!r}")
        if self.sheet is not None:
            template_fields(self.sheet)
            if not self.sheet.endswith(".png"):
                raise InputError(f"sheet must end in .png, got {self.sheet!r}")
        if self.sheets is not None and (self.sheet is not None or not self.sheets or Path(self.sheets).is_absolute()
                                        or ".." in Path(self.sheets).parts or "{" in self.sheets):
            raise InputError(f"sheets must be a folder name inside the output folder (and not with sheet), got {self.sheets!r}")
        if self.env is not None and not isinstance(self.env, Path):
            object.__setattr__(self, "env", Path(self.env))


def _outputs(options: RenderStageOptions, ctx: RunContext) -> tuple[Path, ...]:
    if options.sheet is not None:
        return (ctx.output_path(options.sheet),)
    return tuple(ctx.output_path(options.file, view=v, mode=m) for v in options.views for m in options.modes)


@register("render", RenderStageOptions, outputs=_outputs)
def render_stage(asset: Asset | None, options: RenderStageOptions, ctx: RunContext) -> Asset:
    """Render PNG previews (views x modes) and measure distortion on screen."""
    import tempfile

    from texprep.render.camera import Camera
    from texprep.render.job import environment, screen_figures, with_file_materials, write_png
    from texprep.render.scene import RenderOptions, render

    need_mesh(asset, "render")
    env = environment(options.env) if "pbr" in options.modes else None
    cache = ctx.cache_root() / "ibl"
    outputs = asset.outputs
    figures = {}
    cells: dict[tuple[str, str], object] = {}
    with tempfile.TemporaryDirectory(prefix="texprep-render-") as work:
        # what `texprep render` draws: a glTF model keeps its own (per-primitive) materials
        shown = with_file_materials(asset, work)
        for v in options.views:
            cam = Camera.view(v)
            for m in options.modes:
                try:
                    frame = render(shown, env, RenderOptions(mode=m, size=options.size, camera=cam), cache_dir=cache)
                except InputError as exc:
                    if options.sheet is None:
                        raise
                    cells[(m, v)] = exc.message  # marked on the sheet; the other frames go on
                    continue
                if options.sheet is None:
                    path = ctx.output_path(options.file, view=v, mode=m)
                    write_png(path, frame.image)
                    outputs = outputs.wrote(path)
                else:
                    cells[(m, v)] = frame.image
            if options.metrics and asset.mesh.uvs is not None:  # the pipeline's UVs, not filled-in ones
                figures[v] = screen_figures(asset, cam, options.size)
    if options.sheet is not None:
        from texprep.render.sheet import contact_sheet

        known = {"model": asset.source.model, "method": asset.uv.method if asset.uv else None}
        title = " ".join(str(known[k] or ctx.values.get(k) or "") for k in ("model", "method")).strip()
        path = ctx.output_path(options.sheet)
        write_png(path, contact_sheet(cells, list(options.modes), list(options.views), options.size, title))
        outputs = outputs.wrote(path)
    return asset.replace(outputs=outputs, metrics=replace(asset.metrics, screen=figures))


# --- the batch-level step a render stage's ``sheets`` option asks for ---------------------------


@dataclass(frozen=True)
class SheetsOptions:
    """``folder``: the contact sheets' folder inside the output folder, e.g. "sheets"."""

    folder: str = "sheets"


def _sheet_folders(plan, options: SheetsOptions) -> tuple[Path, ...]:
    return (Path(plan.out_dir) / options.folder,)


@register_batch("render.sheets", SheetsOptions, outputs=_sheet_folders, command="sheets")
def render_sheets_step(plan, records, ctx: RunContext, options: SheetsOptions) -> dict[str, str]:
    """Per model and mode one contact sheet of every cell's frames (texprep.render.sheet)."""
    from texprep.render.sheet import batch_sheets

    return batch_sheets(plan, records, ctx, overwrite=ctx.overwrite)


asks_for("render", lambda o: () if o.sheets is None else (BatchStep("render.sheets", SheetsOptions(o.sheets)),))
