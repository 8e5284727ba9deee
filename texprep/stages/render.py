"""Stage ``render``: PNG previews of the asset, one per view x mode, and its screen metrics.

``file`` is a template with ``{view}`` and ``{mode}`` beside the run's own fields; the
screen-space distortion of each view goes into ``Asset.metrics.screen[view]``. A failed
frame (a checker view of a model without UVs) is an InputError naming the model; with
``sheet`` (a .png template) the frames go onto one labelled contact sheet instead (modes as
rows, views as columns) and a failed frame is a marked cell, the rest completes. A glTF model
still on its own UVs is drawn with its own materials, per primitive
(texprep.render.job.with_file_materials). ``texprep render`` is ``load -> render`` with one view,
one mode and its file (texprep.render.job.render_stages): this is the one place a render is
composed. Every frame is stamped as texprep's and written whole or not at all.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from texprep.checks import finite, one_of
from texprep.context import RunContext, template_fields
from texprep.errors import InputError
from texprep.registry import BatchStep, asks_for, register, register_batch
from texprep.stages.checks import need_mesh
from texprep.types import Asset, RenderInfo


@dataclass(frozen=True)
class RenderStageOptions:
    """``views`` (named views), ``modes`` (pbr, checker, stretch, angle, area, density, seams,
    normals, tangents), ``size`` in pixels,
    ``env`` (an .hdr/.exr, None = the generated sky), ``file`` (a .png template).

    ``azimuth``, ``elevation``, ``distance`` (None: each view's own; distance None fits the
    model), ``fov``, the sun (``light_dir``, ``light_color``, ``light_intensity``), ``exposure``
    ``samples``, ``supersample`` and ``reflections`` are texprep.render's camera and RenderOptions
    (docs/render.md, "Supersampling" and "Reflections"); ``turntable`` N > 0 draws N
    frames around each view, FILE_000.png ... and an animated FILE.webp instead of FILE.png."""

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
    azimuth: float | None = None
    elevation: float | None = None
    distance: float | None = None
    fov: float = 35.0
    light_dir: tuple[float, float, float] = (-0.5, -1.0, -0.4)
    light_color: tuple[float, float, float] = (1.0, 0.97, 0.92)
    light_intensity: float = 2.0
    exposure: float = 1.0
    samples: int = 4
    supersample: int = 1
    reflections: bool = False
    turntable: int = 0

    def __post_init__(self) -> None:
        from texprep.render.camera import VIEWS
        from texprep.render.job import check_turntable
        from texprep.render.scene import MODES

        check_turntable(self.turntable)  # before anything is built (issue 22, B10)
        for name in ("azimuth", "elevation", "distance", "fov", "light_intensity", "exposure"):
            finite(name, getattr(self, name))  # a bool is not a number (True == 1)
        for name in ("light_dir", "light_color"):
            if any(isinstance(v, bool) for v in getattr(self, name)):
                raise InputError(f"{name} must be three numbers, got {getattr(self, name)!r}")
        one_of("samples", self.samples, (0, 1, 2, 4, 8, 16))
        for v in self.views:
            if v not in VIEWS:
                raise InputError(f"views: unknown view {v!r}; choose from {', '.join(VIEWS)}")
        for m in self.modes:
            if m not in MODES or m == "faces":  # faces needs colours the stage has none of
                names = ", ".join(k for k in MODES if k != "faces")
                raise InputError(f"modes: unknown mode {m!r}; choose from {names}")
        for v in self.views:
            self.camera(v)  # checks azimuth, elevation, distance and fov
        self.render_options(self.modes[0] if self.modes else "pbr", self.camera(self.views[0]) if self.views else None)
        fields = template_fields(self.file)
        if not self.file.endswith(".png"):
            raise InputError(f"file must end in .png, got {self.file!r}")
        for key, many in (("view", self.views), ("mode", self.modes)):
            if self.sheet is None and len(many) > 1 and key not in fields:  # else two frames, one file
                raise InputError(f"file {self.file!r} needs {{{key}}}: there are {len(many)} {key}s")
        if self.sheet is not None:
            template_fields(self.sheet)
            if not self.sheet.endswith(".png"):
                raise InputError(f"sheet must end in .png, got {self.sheet!r}")
            if self.turntable:
                raise InputError("turntable and sheet do not go together: a contact sheet holds one frame per cell")
        if self.sheets is not None and (self.sheet is not None or not self.sheets or Path(self.sheets).is_absolute()
                                        or ".." in Path(self.sheets).parts or "{" in self.sheets):
            raise InputError(f"sheets must be a folder name inside the output folder (and not with sheet), got {self.sheets!r}")
        if self.env is not None and not isinstance(self.env, Path):
            object.__setattr__(self, "env", Path(self.env))

    def camera(self, view: str):
        """The camera of named view ``view`` with this stage's overrides."""
        from texprep.render.camera import Camera

        named = Camera.view(view, self.fov)
        return Camera(named.azimuth if self.azimuth is None else self.azimuth,
                      named.elevation if self.elevation is None else self.elevation, self.distance, self.fov)

    def render_options(self, mode: str, camera=None):
        """texprep.render.scene.RenderOptions of one frame (checks size, samples, exposure, the sun)."""
        from texprep.render.camera import Camera
        from texprep.render.scene import Light, RenderOptions

        light = Light(tuple(self.light_dir), tuple(self.light_color), self.light_intensity)
        return RenderOptions(mode=mode, size=self.size, camera=camera or Camera(), light=light, exposure=self.exposure,
                             samples=self.samples, supersample=self.supersample, reflections=self.reflections)


def frame_files(path: Path, turntable: int) -> list[Path]:
    """The files one (view, mode) writes: ``path``, or a turntable's PATH_000.png ... and PATH.webp."""
    if not turntable:
        return [path]
    return [*(path.with_name(f"{path.stem}_{i:03d}.png") for i in range(turntable)), path.with_suffix(".webp")]


def _outputs(options: RenderStageOptions, ctx: RunContext) -> tuple[Path, ...]:
    if options.sheet is not None:
        return (ctx.output_path(options.sheet),)
    return tuple(f for v in options.views for m in options.modes
                 for f in frame_files(ctx.output_path(options.file, view=v, mode=m), options.turntable))


@register("render", RenderStageOptions, outputs=_outputs)
def render_stage(asset: Asset | None, options: RenderStageOptions, ctx: RunContext) -> Asset:
    """Render PNG previews (views x modes, or turntables) and measure distortion on screen."""
    import tempfile

    from texprep.render import gl
    from texprep.render.job import environment, frames, screen_figures, with_file_materials

    need_mesh(asset, "render")
    env = environment(options.env) if "pbr" in options.modes else None
    cache = ctx.cache_root() / "ibl"
    figures = {}
    cells: dict[tuple[str, str], object] = {}
    shots: dict[Path, object] = {}  # file -> picture (a turntable's .webp: its list of pictures)
    with tempfile.TemporaryDirectory(prefix="texprep-render-") as work:
        # what `texprep render` draws: a glTF model keeps its own (per-primitive) materials
        shown = with_file_materials(asset, work)
        for v in options.views:
            cam = options.camera(v)
            for m in options.modes:
                try:
                    drawn = frames(shown, env, options.render_options(m, cam), options.turntable, cache_dir=cache)
                except InputError as exc:
                    if options.sheet is None:
                        raise
                    cells[(m, v)] = exc.message  # marked on the sheet; the other frames go on
                    continue
                if options.sheet is None:
                    files = frame_files(ctx.output_path(options.file, view=v, mode=m), options.turntable)
                    shots.update(zip(files, [f.image for f in drawn], strict=False))
                    if options.turntable:
                        shots[files[-1]] = [f.image for f in drawn]
                else:
                    cells[(m, v)] = drawn[0].image
            if options.metrics and asset.mesh.uvs is not None:  # the pipeline's UVs, not filled-in ones
                figures[v] = screen_figures(shown, cam, options.size)
    if options.sheet is not None:
        from texprep.render.sheet import contact_sheet

        known = {"model": asset.source.model, "method": asset.uv.method if asset.uv else None}
        title = " ".join(str(known[k] or ctx.values.get(k) or "") for k in ("model", "method")).strip()
        shots[ctx.output_path(options.sheet)] = contact_sheet(cells, list(options.modes), list(options.views),
                                                              options.size, title)
    _write(shots)
    info = RenderInfo(env.name if env is not None else None, gl.renderer())
    outputs = replace(asset.outputs, files=(*asset.outputs.files, *map(str, shots)))
    return asset.replace(outputs=outputs, metrics=replace(asset.metrics, screen=figures), render=info)


def _write(shots: dict[Path, object]) -> None:
    """Every frame of the stage written whole or not at all (per folder: texprep.atomic.atomic_files),
    each stamped as texprep's (texprep.render.output), so a rerun may replace them and an edit stops it."""
    from contextlib import ExitStack

    from texprep.atomic import atomic_files
    from texprep.render.output import png_bytes, webp_bytes

    folders: dict[Path, list[Path]] = {}
    for path in shots:
        folders.setdefault(path.parent, []).append(path)
    with ExitStack() as stack:
        for paths in folders.values():
            for tmp, path in zip(stack.enter_context(atomic_files(paths)), paths, strict=True):
                tmp.write_bytes(webp_bytes(shots[path]) if path.suffix == ".webp" else png_bytes(shots[path]))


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
