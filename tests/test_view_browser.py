"""texprep view in a real browser: headless Chromium + SwiftShader WebGL2 through Playwright.

Every control is driven, the camera orbits by mouse drags, a broken model shows its error, and a
URL state's frame agrees with `texprep render` of the same glb with the same arguments
(SSIM >= 0.95, mean absolute difference <= 4/255 per channel; docs/view.md), a baked AO on
TEXCOORD_1 and screen-space reflections included.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from image_compare import mean_abs_diff, ssim
from view_browser import canvas_shot, launch, start_server, stop_server, wait_ready

pytestmark = pytest.mark.slow
SIZE = 256  # the control tests' frames (the agreement test draws 512)


def _torus_glbs(tmp) -> list:
    """A torus unwrapped with and without a baked geometry AO on TEXCOORD_1 (its hole darkens)."""
    from texprep.samples.models import torus

    m = torus()
    obj = tmp / "torus.obj"
    with open(obj, "w") as f:
        f.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in m.positions)
        f.writelines(f"f {a} {b} {c}\n" for a, b, c in m.indices + 1)
    out = [tmp / "torus_ao.glb", tmp / "torus_plain.glb"]
    for glb, extra in zip(out, (["--bake-ao", "--ao-rays", "16"], []), strict=True):
        subprocess.run([sys.executable, "-m", "texprep", "unwrap", str(obj), "--method", "box", *extra, "-o", str(glb)],
                       check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def viewer(data_dir, tmp_path_factory):
    from playwright.sync_api import sync_playwright

    tmp = tmp_path_factory.mktemp("view")
    broken = tmp / "broken.obj"
    broken.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")  # a face names a vertex that is not there
    args = [data_dir / "models" / "suzanne.obj", data_dir / "gltf-reference" / "BoxTextured.glb", broken,
            "--pack", data_dir / "textures" / "metal_plate", "--env", data_dir / "envmaps" / "royal_esplanade_1k.hdr",
            "--method", "as-is", "--method", "spherical", "--method", "box", "--method", "cylindrical"]
    args += _torus_glbs(tmp)
    cache = tmp / "cache"
    proc, url = start_server(args, cache)
    pw = sync_playwright().start()
    browser = launch(pw)
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        yield {"page": page, "url": url, "cache": cache, "data": data_dir, "errors": errors}
    finally:
        browser.close()
        pw.stop()
        assert stop_server(proc) == 130


def goto(v, query: str):
    page = v["page"]
    page.goto(f"{v['url']}/?{query}")
    err = wait_ready(page)
    assert err is None, err
    return page


def test_page_draws_the_url_state(viewer):
    page = goto(viewer, f"model=suzanne&pack=metal_plate&method=spherical&mode=checker&size={SIZE}")
    img = canvas_shot(page)
    assert img.shape == (SIZE, SIZE, 3)
    assert img.std() > 20  # a checker over grey, not an empty canvas
    assert page.evaluate("new URL(location).searchParams.get('mode')") == "checker"
    assert "L2 stretch" in page.inner_text("#figures")
    page.wait_for_function("document.querySelector('#screen').innerText.includes('l2_stretch')", timeout=60_000)
    assert viewer["errors"] == []


def _pick(page, control: str, value: str) -> np.ndarray:
    page.select_option(f"#{control}", value)
    if control != "method2":  # the URL is written as the change is taken
        page.wait_for_function(f"new URL(location).searchParams.get('{control}') === '{value}'", timeout=10_000)
    assert wait_ready(page) is None, (control, value)
    return canvas_shot(page)


def test_every_control(viewer):
    page = goto(viewer, f"model=suzanne&pack=metal_plate&method=spherical&mode=pbr&size={SIZE}")
    seen = {}
    for mode in ("checker", "stretch", "angle", "area", "density", "seams", "normals", "pbr"):
        seen[mode] = _pick(page, "mode", mode)
        if mode in ("stretch", "angle", "area", "density"):
            assert page.is_visible("#colorbar"), mode
    red = lambda img: int(((img[..., 0] > 180) & (img[..., 1] < 90) & (img[..., 2] < 90)).sum())  # noqa: E731
    assert red(seen["seams"]) > 20 + red(seen["checker"])  # the seam lines drawn over the checker
    for a, b in (("checker", "density"), ("stretch", "angle"), ("pbr", "normals")):
        assert mean_abs_diff(seen[a], seen[b]).max() > 0.5, (a, b)
    _pick(page, "env", "sky")
    _pick(page, "env", "royal_esplanade_1k")
    base = canvas_shot(page)
    assert mean_abs_diff(_pick(page, "method", "box"), base).max() > 1
    _pick(page, "method", "cylindrical")
    _pick(page, "pack", "")  # no pack: the plain material
    _pick(page, "pack", "metal_plate")
    _pick(page, "model", "BoxTextured")
    assert page.evaluate("new URL(location).searchParams.get('method')") == "as-is"  # a glTF opens on its own UVs
    page.check("#split")
    page.wait_for_function("document.documentElement.dataset.ready === 'true'", timeout=120_000)
    assert page.is_visible("#view2")
    _pick(page, "method2", "spherical")
    left, right = canvas_shot(page, "#view"), canvas_shot(page, "#view2")
    assert mean_abs_diff(left, right).max() > 0.5  # two methods, side by side
    assert viewer["errors"] == []


def test_orbit_zoom_pan_and_reset(viewer):
    page = goto(viewer, f"model=suzanne&pack=metal_plate&method=spherical&mode=checker&size={SIZE}")
    first = canvas_shot(page)
    box = page.locator("#view").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2

    def settled():
        page.wait_for_function("document.documentElement.dataset.ready === 'true'", timeout=60_000)
        return canvas_shot(page)

    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 60, cy + 20, steps=6)
    page.mouse.up()
    orbited = settled()
    az = float(page.evaluate("new URL(location).searchParams.get('azimuth')"))
    assert az != 45 and mean_abs_diff(first, orbited).max() > 2
    page.mouse.wheel(0, 300)
    zoomed = settled()
    assert float(page.evaluate("new URL(location).searchParams.get('distance')")) > 3.6
    assert mean_abs_diff(zoomed, orbited).max() > 2
    page.keyboard.down("Shift")
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 40, cy, steps=4)
    page.mouse.up()
    page.keyboard.up("Shift")
    panned = settled()
    assert mean_abs_diff(panned, zoomed).max() > 2
    page.click("#reset")
    back = settled()
    assert mean_abs_diff(back, first).max() < 0.01  # the same frame as before the drags


def test_broken_model_shows_its_error_and_the_rest_works(viewer):
    page = viewer["page"]
    page.goto(f"{viewer['url']}/?model=broken&pack=metal_plate&method=spherical&size={SIZE}")
    err = wait_ready(page)
    assert err is not None and "broken.obj" in err and "\n" not in err
    assert page.is_visible("#error") and "broken.obj" in page.inner_text("#error")
    _pick(page, "model", "suzanne")
    assert page.is_hidden("#error")


CASES = [("suzanne", "metal_plate", "spherical"), ("BoxTextured", "", "as-is")]


@pytest.mark.parametrize("mode", ["pbr", "checker"])
@pytest.mark.parametrize("model,pack,method", CASES)
def test_frame_matches_texprep_render(viewer, tmp_path, model, pack, method, mode):
    az, el, size = 30.0, 20.0, 512
    q = f"model={model}&pack={pack}&env=royal_esplanade_1k&method={method}&mode={mode}&azimuth={az}&elevation={el}&size={size}"
    page = goto(viewer, q)
    shot = canvas_shot(page)
    base = page.evaluate(f"fetch('/api/asset?model={model}&pack={pack}&method={method}').then(r => r.json())")["url"]
    glb = viewer["cache"] / base.strip("/").split("/", 1)[1] / "asset.glb"
    ref = _render(viewer, glb, mode, az, el, size, tmp_path / "render.png")
    s, mad = ssim(shot, ref), mean_abs_diff(shot, ref)
    print(f"\n{model} {method} {mode}: SSIM {s:.4f}, MAD per channel {np.round(mad, 3)} (of 255)")
    assert s >= 0.95 and mad.max() <= 4.0, (s, mad)


def test_baked_ao_on_texcoord_1_is_drawn_as_texprep_render_draws_it(viewer, tmp_path):
    # the viewer's frame of the AO glb is texprep render's of the same file, and nearer to it than
    # to the render of the same torus without the AO (so the occlusion1_map path is exercised)
    az, el, size = 30.0, 50.0, 512
    page = goto(viewer, f"model=torus_ao&pack=&env=royal_esplanade_1k&method=as-is&mode=pbr&azimuth={az}"
                        f"&elevation={el}&size={size}")
    shot = canvas_shot(page)
    tmp = viewer["cache"].parent
    ao = _render(viewer, tmp / "torus_ao.glb", "pbr", az, el, size, tmp_path / "ao.png")
    plain = _render(viewer, tmp / "torus_plain.glb", "pbr", az, el, size, tmp_path / "plain.png")
    s, mad, mad_plain = ssim(shot, ao), mean_abs_diff(shot, ao), mean_abs_diff(shot, plain)
    print(f"\ntorus_ao: SSIM {s:.4f}, MAD {np.round(mad, 3)}; against the torus without AO {np.round(mad_plain, 3)}")
    assert s >= 0.95 and mad.max() <= 4.0, (s, mad)
    assert mad_plain.mean() > 2 * mad.mean() and mad_plain.mean() > 1.0, (mad, mad_plain)


def test_reflections_are_drawn_as_texprep_render_draws_them(viewer, tmp_path):
    # ?reflections=1 is texprep render --reflections: the same frame, and not the frame without
    az, el, size = 30.0, 20.0, 512
    q = f"model=suzanne&pack=metal_plate&env=royal_esplanade_1k&method=spherical&mode=pbr&azimuth={az}&elevation={el}&size={size}"
    plain_shot = canvas_shot(goto(viewer, q))
    page = goto(viewer, q + "&reflections=1")
    assert page.is_checked("#reflections")
    shot = canvas_shot(page)
    base = page.evaluate("fetch('/api/asset?model=suzanne&pack=metal_plate&method=spherical').then(r => r.json())")["url"]
    glb = viewer["cache"] / base.strip("/").split("/", 1)[1] / "asset.glb"
    ref = _render(viewer, glb, "pbr", az, el, size, tmp_path / "refl.png", "--reflections")
    s, mad = ssim(shot, ref), mean_abs_diff(shot, ref)
    moved = np.abs(shot.astype(float) - plain_shot).max(axis=2) > 8
    print(f"\nsuzanne reflections: SSIM {s:.4f}, MAD {np.round(mad, 3)}; {moved.sum()} pixels moved by reflections")
    assert s >= 0.95 and mad.max() <= 4.0, (s, mad)
    assert moved.sum() > 200


def _render(viewer, glb, mode: str, az: float, el: float, size: int, out, *extra: str) -> np.ndarray:
    cmd = [sys.executable, "-m", "texprep", "render", str(glb), "--mode", mode, "--azimuth", str(az),
           "--elevation", str(el), "--size", str(size), "-o", str(out), *extra]
    if mode == "pbr":
        cmd += ["--env", str(viewer["data"] / "envmaps" / "royal_esplanade_1k.hdr")]
    subprocess.run(cmd, check=True, capture_output=True)
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB"))
