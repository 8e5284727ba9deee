"""Issue #7 for packs: contained inputs, checked hashes, bounded memory and zips, said guesses."""

from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from texprep.cli.app import app
from texprep.errors import InputError
from texprep.gltf import gather
from texprep.gltf.gather import image_bytes
from texprep.ingest import budget, imageio, ingest_pack, load_pack
from texprep.ingest.pack import plan_pack
from texprep.ingest.source import ZIP_MAX_RATIO, open_pack
from texprep.samples import write_sample_pack
from texprep.samples.models import cylinder
from texprep.types import Asset, TextureMap

TIMEOUT = 300


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "texprep", *args], capture_output=True, text=True, timeout=TIMEOUT)


def _one_line_exit_2(res: subprocess.CompletedProcess, *needles: str) -> str:
    err = res.stderr.strip()
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def _obj(path: Path) -> Path:
    mesh = cylinder(sections=8)
    lines = [f"v {x} {y} {z}" for x, y, z in mesh.positions]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.indices]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def ingested(tmp_path):
    """A sample pack ingested into tmp_path/out, and a secret PNG beside it (outside it)."""
    pack = write_sample_pack(tmp_path / "pack", albedo_format="png")
    out = tmp_path / "out"
    ingest_pack(pack, out)
    secret = tmp_path / "secret.png"
    imageio.write(secret, np.full((4, 4, 3), 7, np.uint8))
    return out


def _edit(out: Path, change) -> None:
    path = out / "material.json"
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def _sha(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- every file a manifest names resolves inside the pack; symlinks leaving it are refused ---


@pytest.mark.parametrize("name", ["ABS", "../secret.png", "sub/../../secret.png"])
def test_manifest_file_outside_the_pack_is_refused(ingested, name):
    secret = ingested.parent / "secret.png"
    file = str(secret) if name == "ABS" else name

    def point(d):  # even with the secret's true hash recorded, it must not be read
        d["maps"]["albedo"].update(file=file, sha256=_sha(secret))

    _edit(ingested, point)
    with pytest.raises(InputError, match="outside the pack folder"):
        load_pack(ingested)


def test_unwrap_pack_with_escaping_manifest_is_exit_2_and_embeds_nothing(ingested, tmp_path):
    secret = tmp_path / "secret.png"
    _edit(ingested, lambda d: d["maps"]["albedo"].update(file=str(secret), sha256=_sha(secret)))
    glb = tmp_path / "m.glb"
    res = _run("unwrap", str(_obj(tmp_path / "m.obj")), "-o", str(glb), "--method", "cylindrical",
               "--pack", str(ingested))
    _one_line_exit_2(res, "material.json", "outside the pack folder")
    assert not glb.exists()


def test_symlink_in_ingested_folder_leaving_it_is_refused(ingested, tmp_path):
    secret = tmp_path / "secret.png"
    albedo = ingested / "sample_tiles_albedo.png"
    albedo.unlink()
    albedo.symlink_to(secret)
    _edit(ingested, lambda d: d["maps"]["albedo"].update(sha256=_sha(secret)))
    with pytest.raises(InputError, match="through a symlink to .*secret.png, outside the pack folder"):
        load_pack(ingested)


def test_symlink_in_raw_pack_leaving_it_is_refused_inside_is_kept(tmp_path):
    pack = write_sample_pack(tmp_path / "pack")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.move(pack / "sample_tiles_ao_256px.png", outside / "ao.png")
    (pack / "sample_tiles_ao_256px.png").symlink_to(outside / "ao.png")
    with pytest.raises(InputError, match="symlink leads outside the pack") as err:
        ingest_pack(pack, tmp_path / "out")
    assert "sample_tiles_ao_256px.png" in str(err.value) and not (tmp_path / "out").exists()
    # a symlinked folder leaving the pack is refused too, though it is never walked
    (pack / "sample_tiles_ao_256px.png").unlink()
    (pack / "more").symlink_to(outside, target_is_directory=True)
    with pytest.raises(InputError, match="symlink leads outside"):
        load_pack(pack)
    # a link that stays inside the pack is an ordinary file of it
    (pack / "more").unlink()
    (pack / "store").mkdir()
    shutil.move(outside / "ao.png", pack / "store" / "data.bin")  # not a map name: only the link counts
    (pack / "sample_tiles_ao_256px.png").symlink_to("store/data.bin")
    assert "ao" in load_pack(pack).maps


def test_manifest_hash_is_checked_at_load(ingested):
    albedo = ingested / "sample_tiles_albedo.png"
    imageio.write(albedo, np.zeros((256, 256, 3), np.uint8))  # a valid image, other bytes
    with pytest.raises(InputError, match="albedo map changed since it was ingested") as err:
        load_pack(ingested)
    assert "sample_tiles_albedo.png" in str(err.value)


def test_hash_is_checked_on_the_bytes_embedded(ingested):
    # a swap after load_pack's check is caught when the bytes are read for the glb
    pack = load_pack(ingested)
    albedo = ingested / "sample_tiles_albedo.png"
    original = albedo.read_bytes()
    imageio.write(albedo, np.zeros((256, 256, 3), np.uint8))
    mesh = cylinder(sections=8)
    mesh = mesh.replace(uvs=np.zeros((mesh.n_vertices, 2)))
    with pytest.raises(InputError, match="albedo map changed since it was ingested"):
        gather(Asset(mesh=mesh, material=pack))
    albedo.write_bytes(original)  # restored: the same pack embeds fine
    model = gather(Asset(mesh=mesh, material=pack))
    pngs = [np.asarray(Image.open(io.BytesIO(b.data))) for b in model.blobs if isinstance(b.data, bytes)]
    assert any(p.shape == (256, 256, 3) and (p == imageio.read(albedo)[0]).all() for p in pngs)


def test_source_swapped_after_planning_is_not_copied(tmp_path):
    from texprep.ingest.outputs import write_albedo

    pack = write_sample_pack(tmp_path / "pack", albedo_format="png")
    with open_pack(pack, 1 << 40) as (kind, files):
        plan = plan_pack(pack, kind, files)
    albedo = plan.chosen["albedo"]
    imageio.write(albedo.file.path, np.zeros((256, 256, 3), np.uint8))  # another image, same name
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match="changed while it was being ingested"):
        write_albedo(albedo, tmp_path / "out", "x_albedo", imageio.DEFAULT_MAX_PIXELS)


# --- hostile manifests: one line, exit 2, never a KeyError/TypeError traceback ---


def _set(path: str, value):
    def change(d):
        *keys, last = path.split(".")
        for k in keys:
            d = d[k]
        if value is KeyError:
            del d[last]
        else:
            d[last] = value

    return change


HOSTILE = {
    "no name": (_set("name", KeyError), "name must be"),
    "name not str": (_set("name", 3), "name must be"),
    "maps a list": (_set("maps", []), "not a texprep.material/1 manifest"),
    "map not object": (_set("maps.albedo", "x.png"), "maps.albedo must be an object"),
    "no file": (_set("maps.albedo.file", KeyError), "relative file name"),
    "file a number": (_set("maps.albedo.file", 12), "relative file name"),
    "file a folder": (_set("maps.albedo.file", "."), "not a regular file"),
    "file missing": (_set("maps.albedo.file", "gone.png"), "does not exist"),
    "no width": (_set("maps.albedo.width", KeyError), "maps.albedo.width must be an integer"),
    "width str": (_set("maps.albedo.width", "256"), "maps.albedo.width must be an integer"),
    "width huge": (_set("maps.albedo.width", 10**40), "41-digit number"),
    "width bool": (_set("maps.albedo.width", True), "maps.albedo.width must be an integer"),
    "height float": (_set("maps.albedo.height", 2.5), "maps.albedo.height must be an integer"),
    "bad sha": (_set("maps.albedo.sha256", "abc"), "64 lowercase hex"),
    "no sha": (_set("maps.albedo.sha256", KeyError), "sha256 must be a string"),
    "bad colorspace": (_set("maps.albedo.colorspace", "cmyk"), "srgb or linear"),
    "sources str": (_set("maps.albedo.sources", "a.png"), "sources must be a list"),
    "bad convention": (_set("maps.normal.normal_convention", "up"), "gl, dx or null"),
    "resolution short": (_set("resolution", [256]), "resolution must be"),
    "tile negative": (_set("tile_size_m", -1), "tile_size_m must be"),
    "tile huge": (_set("tile_size_m", 1e300), "tile_size_m must be"),
    "too many maps": (lambda d: d["maps"].update({f"x{i}": d["maps"]["ao"] for i in range(100)}), "at most 64 roles"),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_manifest_is_one_clear_error(ingested, case):
    change, message = HOSTILE[case]
    _edit(ingested, change)
    with pytest.raises(InputError, match=message) as err:
        load_pack(ingested)
    assert "material.json" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("text", ['{"format": "texprep.material/1", "maps": {}, "tile_size_m": NaN}',
                                  "[" * 100_000 + "]" * 100_000, '{"format": 1e999999}', "\xff\xfe"])
def test_unparseable_manifest_is_one_clear_error(tmp_path, text):
    folder = tmp_path / "p"
    folder.mkdir()
    (folder / "material.json").write_bytes(text.encode("utf-8", "surrogateescape") if text != "\xff\xfe" else b"\xff\xfe")
    with pytest.raises(InputError) as err:
        load_pack(folder)
    assert "material.json" in str(err.value)


def test_hostile_manifest_through_report_pack_is_exit_2(ingested, tmp_path):
    _edit(ingested, _set("maps.albedo.width", "wide"))
    res = _run("report", str(_obj(tmp_path / "m.obj")), "-o", str(tmp_path / "rep"), "--methods", "cylindrical",
               "--no-figures", "--pack", str(ingested))
    _one_line_exit_2(res, "material.json", "maps.albedo.width")


def test_hostile_output_manifest_is_rewritten_not_followed(ingested, tmp_path):
    # a re-run into an output whose manifest points outside must not hash or trust that file
    _edit(ingested, lambda d: d["maps"]["albedo"].update(file=str(tmp_path / "secret.png")))
    again = ingest_pack(tmp_path / "pack", ingested, overwrite=True)
    assert again.manifest["status"] == "written"
    assert again.maps["albedo"].path.parent == ingested


# --- colour models a byte copy would pass: CMYK/YCCK, grey JPEG albedo ---


def _cmyk_jpeg(path: Path, size=(64, 32)) -> Path:
    rng = np.random.default_rng(3)
    Image.fromarray(rng.integers(0, 255, (size[1], size[0], 4), dtype=np.uint8), "CMYK").save(path, quality=95)
    return path


def test_cmyk_jpeg_albedo_is_converted_to_rgb_png(tmp_path):
    pack = tmp_path / "pack"
    pack.mkdir()
    src = _cmyk_jpeg(pack / "brick_albedo.jpg")
    result = ingest_pack(pack, tmp_path / "out")
    albedo = result.maps["albedo"]
    entry = result.manifest["maps"]["albedo"]
    assert albedo.path.suffix == ".png" and entry["channels"] == 3 and "4-component JPEG" in entry["operation"]
    want = np.asarray(Image.open(src).convert("RGB"))  # Pillow's Adobe-CMYK to RGB
    got = imageio.read(albedo.path)[0]
    assert np.abs(got.astype(int) - want.astype(int)).max() <= 2


def test_grey_jpeg_albedo_becomes_rgb_and_cmyk_data_map_is_not_copied(tmp_path):
    pack = tmp_path / "pack"
    pack.mkdir()
    grey = np.tile(np.arange(64, dtype=np.uint8)[None, :] * 4, (32, 1))
    Image.fromarray(grey, "L").save(pack / "brick_albedo.jpg", quality=100)
    _cmyk_jpeg(pack / "brick_roughness.jpg")
    result = ingest_pack(pack, tmp_path / "out")
    albedo = imageio.read(result.maps["albedo"].path)[0]
    decoded = imageio.read(pack / "brick_albedo.jpg")[0]
    assert albedo.shape == (32, 64, 3) and (albedo == decoded).all()  # grey copied into R, G and B
    assert result.maps["roughness"].path.suffix == ".png"  # re-encoded from what OIIO decoded


def test_gather_converts_a_cmyk_jpeg_it_is_given(tmp_path):
    src = _cmyk_jpeg(tmp_path / "c.jpg")
    tmap = TextureMap(role="albedo", path=src, width=64, height=32, channels=3, bit_depth=8, colorspace="srgb")
    data, mime = image_bytes(tmap)
    assert mime == "image/png"
    img = Image.open(io.BytesIO(data))
    assert img.mode == "RGB" and np.array_equal(np.asarray(img), np.asarray(Image.open(src).convert("RGB")))
    rgb = tmp_path / "rgb.jpg"
    Image.open(src).convert("RGB").save(rgb)
    assert image_bytes(TextureMap("albedo", rgb, 64, 32, 3, 8, "srgb"))[1] == "image/jpeg"  # web JPEG as is


# --- memory: checked from headers before any decode, with a budget the writers keep to ---


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def header_png(path: Path, width: int, height: int, depth: int = 16, colour: int = 6) -> Path:
    """A 2 MB PNG whose header says width x height RGBA16 and whose data is junk (never decodable).

    2 MB is what a flat 16384² RGBA16 PNG compresses to (the issue's 6 MB pack of three).
    """
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    junk = b"\x78\x01" + b"\xff" * (2 << 20)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", junk) + _chunk(b"IEND", b""))
    return path


def _big_arm_pack(root: Path) -> Path:
    root.mkdir()
    for role in ("ao", "rough", "metal"):
        header_png(root / f"huge_{role}_16k.png", 16384, 16384)
    return root


def test_memory_over_budget_refused_before_decoding_naming_the_file(tmp_path):
    pack = _big_arm_pack(tmp_path / "pack")
    out = tmp_path / "out"
    res = _run("ingest", str(pack), "-o", str(out), "--max-memory", "4G")
    err = _one_line_exit_2(res, "huge_", "16384x16384x4 16-bit", "over --max-memory 4.0 GiB")
    assert "decode" not in err and not out.exists()  # refused from the headers: junk data unread


def test_arm_packing_goes_sequential_when_three_decodes_do_not_fit(tmp_path):
    pack = _big_arm_pack(tmp_path / "pack")
    with open_pack(pack, 1 << 40) as (kind, files):
        plan = plan_pack(pack, kind, files)  # the default budget: accepted
    parts = [plan.chosen[r] for r in ("ao", "roughness", "metalness")]
    assert budget.arm_step(parts, parallel=True) > imageio.DEFAULT_MAX_MEMORY  # the 12.6 GB of the issue
    assert budget.arm_step(parts, parallel=False) <= plan.peak_memory <= imageio.DEFAULT_MAX_MEMORY
    assert budget.arm_workers(plan) == 1
    small = write_sample_pack(tmp_path / "small")
    with open_pack(small, 1 << 40) as (kind, files):
        assert budget.arm_workers(plan_pack(small, kind, files)) == 3


def test_one_huge_map_over_the_default_budget_is_refused(tmp_path):
    pack = tmp_path / "pack"
    pack.mkdir()
    header_png(pack / "huge_diff_16k.png", 16384, 16384)  # 16-bit RGBA albedo: converted to 8 bits
    with pytest.raises(InputError, match="albedo would hold about .* over max_memory 8.0 GiB") as err:
        load_pack(pack)
    assert "huge_diff_16k.png" in str(err.value)


def test_sequential_arm_packs_the_same_bytes(tmp_path):
    from texprep.ingest.outputs import write_arm

    pack = write_sample_pack(tmp_path / "pack")
    with open_pack(pack, 1 << 40) as (kind, files):
        plan = plan_pack(pack, kind, files)
        parts = [plan.chosen[r] for r in ("ao", "roughness", "metalness")]
        entries = {}
        for name, limit in (("parallel", None), ("sequential", budget.arm_step(parts, parallel=False))):
            plan.max_memory = limit
            assert budget.arm_workers(plan) == (3 if limit is None else 1)
            (tmp_path / name).mkdir()
            entries[name] = write_arm(plan, tmp_path / name, "x_arm", imageio.DEFAULT_MAX_PIXELS)
    assert entries["parallel"]["sha256"] == entries["sequential"]["sha256"]


MEASURE = r"""
import json, sys
from texprep.ingest import ingest_pack
def status(key):  # VmHWM, unlike ru_maxrss, is not inherited from the forking pytest process
    return next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith(key))
base = status("VmRSS")
pack = ingest_pack(sys.argv[1], sys.argv[2], workers=json.loads(sys.argv[3]))
print(json.dumps({"measured": status("VmHWM") - base}))
"""


@pytest.mark.slow
def test_budget_estimate_bounds_the_real_peak(tmp_path):
    # the formula is an upper bound on what an ingest really holds (measured in a fresh process).
    # The real peak moves with thread timing and malloc's reuse (arm: 95-177 MB with two writers,
    # 70-123 MB with one), so tightness is judged on one writer, whose floor is the largest decode
    # (the 2048^2 RGBA16 roughness alone holds 65 MiB, OIIO's buffer and ours): at most 3.4x
    rng = np.random.default_rng(0)
    n = 2048
    cases = {
        "a16": {"x_albedo.png": rng.integers(0, 65535, (n, n, 4), dtype=np.uint16)},
        "arm": {"x_roughness.png": rng.integers(0, 65535, (n, n, 4), dtype=np.uint16),
                "x_ao.png": rng.integers(0, 255, (n // 2, n // 2, 1), dtype=np.uint8),
                "x_metalness.exr": rng.random((n, n, 1), dtype=np.float32)},
        "pass": {"x_opacity.tif": rng.integers(0, 65535, (n, n, 2), dtype=np.uint16)},
    }
    for name, files in cases.items():
        pack = tmp_path / name
        pack.mkdir()
        for fn, arr in files.items():
            imageio.write(pack / fn, arr, compression=1)
        for workers in (None, 1):
            with open_pack(pack, 1 << 40) as (kind, fl):
                estimate = plan_pack(pack, kind, fl, workers=workers).peak_memory
            out = tmp_path / f"out_{name}_{workers}"
            res = subprocess.run([sys.executable, "-c", MEASURE, str(pack), str(out), json.dumps(workers)],
                                 capture_output=True, text=True, timeout=TIMEOUT)
            assert res.returncode == 0, res.stderr
            measured = json.loads(res.stdout)["measured"]
            assert measured <= estimate, (name, workers, measured, estimate)
            if workers == 1:  # a bound, not a refusal of everything
                assert estimate < 4 * measured, (name, measured, estimate)


def test_max_memory_option_is_parsed_and_checked(tmp_path):
    pack = write_sample_pack(tmp_path / "pack")
    assert budget.parse_size("512M", 0) == 512 << 20 and budget.parse_size("1.5GiB", 0) == 3 << 29
    runner = CliRunner()
    r = runner.invoke(app, ["ingest", str(pack), "-o", str(tmp_path / "o"), "--max-memory", "lots"])
    assert r.exit_code == 2 and "--max-memory must look like 8G" in r.stderr
    r = runner.invoke(app, ["ingest", str(pack), "-o", str(tmp_path / "o"), "--max-memory", "512M"])
    assert r.exit_code == 0, r.output


# --- zips: sizes counted, totals and ratios capped, links refused ---


def _zip(path: Path, members: dict[str, bytes], method=zipfile.ZIP_DEFLATED) -> Path:
    with zipfile.ZipFile(path, "w", method) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _sample_png_bytes(tmp_path: Path) -> dict[str, bytes]:
    pack = write_sample_pack(tmp_path / "src", size=64)
    return {p.name: p.read_bytes() for p in sorted(pack.iterdir())}


def test_zip_bomb_member_refused_by_ratio_before_extracting(tmp_path):
    members = _sample_png_bytes(tmp_path)
    members["sample_tiles_mask_64px.png"] = b"\0" * (64 << 20)  # 64 MiB of zeros: ~1000x
    z = _zip(tmp_path / "bomb.zip", members)
    res = _run("ingest", str(z), "-o", str(tmp_path / "out"))
    _one_line_exit_2(res, "bomb.zip:sample_tiles_mask_64px.png", f"over {ZIP_MAX_RATIO}x", "zip bomb")
    assert not (tmp_path / "out").exists()


def test_zip_total_is_capped_and_tiny_members_may_compress_well(tmp_path):
    members = _sample_png_bytes(tmp_path)
    flat = io.BytesIO()
    Image.new("L", (64, 64), 128).save(flat, "PNG")  # tiny and flat: a huge ratio is fine
    members["sample_tiles_mask_64px.png"] = flat.getvalue() + b"\0" * (512 << 10)
    z = _zip(tmp_path / "ok.zip", members)
    with open_pack(z, 1 << 30) as (kind, files):
        assert kind == "zip" and len(files) == len(members)
    total = sum(len(v) for v in members.values())
    with pytest.raises(InputError, match="add up to more than"):
        with open_pack(z, 1 << 30, max_total=total - 1):
            pass


def test_zip_image_header_over_the_pixel_limit_stops_extraction_early(tmp_path):
    members = _sample_png_bytes(tmp_path)
    members["sample_tiles_mask_64px.png"] = header_png(tmp_path / "h.png", 16384, 16384).read_bytes()
    z = _zip(tmp_path / "big.zip", members, method=zipfile.ZIP_STORED)  # ratio 1: only the header tells
    with pytest.raises(InputError, match="image header says 268435456 pixels, over the limit of 1048576") as err:
        load_pack(z, max_pixels=1 << 20)
    assert "big.zip:sample_tiles_mask_64px.png" in str(err.value)


def test_zip_with_lying_sizes_is_one_clear_error(tmp_path):
    members = _sample_png_bytes(tmp_path)
    z = _zip(tmp_path / "lie.zip", members)
    raw = bytearray(z.read_bytes())
    # declare every uncompressed size as 100 bytes, in local headers and the central directory
    for sig, off in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        pos = raw.find(sig)
        while pos >= 0:
            raw[pos + off : pos + off + 4] = struct.pack("<I", 100)
            pos = raw.find(sig, pos + 4)
    z.write_bytes(bytes(raw))
    with pytest.raises(InputError, match="cannot extract"):
        load_pack(z)


def test_zip_symlink_and_encrypted_members_are_refused(tmp_path):
    members = _sample_png_bytes(tmp_path)
    link = tmp_path / "link.zip"
    _zip(link, members)
    with zipfile.ZipFile(link, "a") as zf:
        info = zipfile.ZipInfo("sample_tiles_opacity_64px.png")
        info.external_attr = (0o120777 << 16)  # S_IFLNK: a symlink whose text is its target
        zf.writestr(info, "/etc/passwd")
    with pytest.raises(InputError, match="symbolic link; refused"):
        load_pack(link)
    enc = _zip(tmp_path / "enc.zip", members)
    raw = bytearray(enc.read_bytes())
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):  # set the "encrypted" flag bit
        pos = raw.find(sig)
        while pos >= 0:
            raw[pos + off] |= 1
            pos = raw.find(sig, pos + 4)
    enc.write_bytes(bytes(raw))
    with pytest.raises(InputError, match="cannot extract.*encrypted"):
        load_pack(enc)


# --- the summary says what was guessed or filled in ---


def test_summary_says_guessed_inversion_and_defaults(tmp_path):
    pack = write_sample_pack(tmp_path / "pack")  # a DirectX normal
    (pack / "sample_tiles_nor_dx_256px.png").rename(pack / "sample_tiles_normal_256px.png")  # name says nothing
    (pack / "sample_tiles_metal_256px.png").unlink()
    (pack / "sample_tiles_ao_256px.png").unlink()
    out = tmp_path / "out"
    runner = CliRunner()
    r = runner.invoke(app, ["ingest", str(pack), "-o", str(out)])
    assert r.exit_code == 0, r.output
    line = r.stdout.strip()
    assert len(line.splitlines()) == 1
    assert "normal: green inverted (DirectX guessed from displacement)" in line
    assert "ao, metalness: glTF defaults" in line
    r = runner.invoke(app, ["ingest", str(pack), "-o", str(out), "--json"])
    manifest = json.loads(r.stdout)
    assert manifest["assumed"] == ["normal: green inverted (DirectX guessed from displacement)",
                                   "ao, metalness: glTF defaults"]
    assert manifest["maps"]["arm"]["defaults"] == {"ao": 1.0, "metalness": 0.0}
    r = runner.invoke(app, ["ingest", str(pack), "-o", str(out)])  # up to date: still said
    assert r.stdout.startswith("up to date") and "glTF defaults" in r.stdout


def test_summary_quiet_when_nothing_was_assumed(tmp_path):
    pack = write_sample_pack(tmp_path / "pack", normal="gl")
    r = CliRunner().invoke(app, ["ingest", str(pack), "-o", str(tmp_path / "out"), "--json"])
    assert json.loads(r.stdout)["assumed"] == []


def test_guess_on_a_grey_normal_is_one_clear_error(tmp_path):
    pack = write_sample_pack(tmp_path / "pack")
    grey = imageio.read(pack / "sample_tiles_nor_dx_256px.png")[0][..., :1]
    (pack / "sample_tiles_nor_dx_256px.png").unlink()
    imageio.write(pack / "sample_tiles_normal_256px.png", np.ascontiguousarray(grey))
    with pytest.raises(InputError, match="normal map needs 3 channels"):
        load_pack(pack)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads everything")
def test_unreadable_manifest_is_exit_2(ingested):
    (ingested / "material.json").chmod(0)
    with pytest.raises(InputError, match="unreadable manifest"):
        load_pack(ingested)


def test_unwrap_with_cmyk_albedo_pack_writes_a_valid_glb_with_an_rgb_png(tmp_path):
    from gltf_validator import assert_valid

    pack = write_sample_pack(tmp_path / "pack", size=64)
    (pack / "sample_tiles_diff_64px.jpg").unlink()
    _cmyk_jpeg(pack / "sample_tiles_diff_64px.jpg", size=(64, 64))
    glb = tmp_path / "m.glb"
    res = _run("unwrap", str(_obj(tmp_path / "m.obj")), "-o", str(glb), "--method", "cylindrical", "--pack", str(pack))
    assert res.returncode == 0, res.stderr
    assert_valid(glb)
    raw = glb.read_bytes()  # the GLB's JSON chunk: which image the base colour uses, and its type
    length = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20 : 20 + length])
    base = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"]
    assert doc["images"][doc["textures"][base]["source"]]["mimeType"] == "image/png"


def test_map_too_large_for_a_glb_is_refused_unread(tmp_path):
    big = tmp_path / "big.png"
    with big.open("wb") as fh:  # sparse: 3 GiB on paper, nothing on disk, never read
        fh.truncate(3 << 30)
    with pytest.raises(InputError, match="a GLB holds at most 4 GiB"):
        image_bytes(TextureMap("albedo", big, 8, 8, 3, 8, "srgb"))
