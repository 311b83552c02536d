"""lenticad export / calibrate from the command line."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest
from helpers import make_layout, weld_counts

from lenticad.cli import main
from lenticad.layout import save_layout

#: a progress line of a piped run (lenticad.heartbeat)
PROGRESS = re.compile(r"^lenticad: .+: \d+ s(, .*)?$")


def test_export_command(tmp_path, capsys):
    layout = make_layout([[1, 2, 5, 2], [5, 5]], seed=4)
    save_layout(layout, tmp_path / "solve")
    out = tmp_path / "files"
    assert (
        main(
            [
                "export",
                str(tmp_path / "solve" / "layout.json"),
                "-o",
                str(out),
                "--name",
                "demo",
                "--gray",
                "luminance",
                "--no-assembly",
                "--jobs",
                "1",
            ]
        )
        == 0
    )
    manifest = json.loads((out / "manifest.json").read_text())
    files = manifest["strips"][0]["files"]
    assert {"3mf", "stl_clear", "stl_black", "step_clear", "step_black"} <= set(files)
    assert "step_assembly" not in files
    assert all((out / f["path"]).is_file() for f in files.values())
    assert (out / "demo_t00_clear.step").is_file() and (out / "inspect.scad").is_file()
    assert manifest["gray"]["method"] == "luminance" and manifest["tolerances"]["chordal_mm"] == 1e-3
    assert manifest["lens_rotation"] is None


def test_export_rotated_lenses(tmp_path, capsys):
    # one scanline: no baffle, whose height follows the lenses; spherical lenses (quick to design), as if solved so
    layout = replace(make_layout([[1, 2, 5, 2, 5, 5]], seed=4), lens_model="spherical")
    save_layout(layout, tmp_path / "solve")
    out = tmp_path / "files"
    upright = tmp_path / "upright"
    common = ["--gray", "luminance", "--no-assembly", "--jobs", "1"]
    assert main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(upright), *common]) == 0
    assert (
        main(
            [
                "export",
                str(tmp_path / "solve" / "layout.json"),
                "-o",
                str(out),
                *common,
                "--rotate-to-viewer-mm",
                "30",
                "--rotation-step-deg",
                "0.5",
            ]
        )
        == 0
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["lens_rotation"] == {**manifest["lens_rotation"], "viewer_distance_mm": 30.0, "step_deg": 0.5}
    rot = manifest["strips"][0]["materials"]
    up = json.loads((upright / "manifest.json").read_text())["strips"][0]["materials"]
    # the same black pixels (same columns, same gray), differently shaped lenses
    # (up to the mesh's vertex grid, cad.sweep.mesh_grid_mm: the two prints' black sits at other heights,
    # and each face moves by less than a grid step, 1.5e-5 mm here)
    assert rot["black"]["mesh_volume_mm3"] == pytest.approx(up["black"]["mesh_volume_mm3"], rel=1e-5)
    assert rot["clear"]["mesh_volume_mm3"] != pytest.approx(up["clear"]["mesh_volume_mm3"], rel=1e-4)


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--max-black-mm", "5"], "thicker than the profile allows"),
        (["--max-black-mm", "0"], "expected a thickness > 0 mm"),
        (["--tolerance-mm", "0"], "chordal tolerance"),
        (["--image-surface", "curve"], "supports planar, patches and facets"),
        (["--gray", "sepia"], "--gray"),
        (["--rotate-to-viewer-mm", "-5"], "--rotate-to-viewer-mm"),
        (["--rotate-to-viewer-mm", "300", "--rotation-step-deg", "0"], "--rotation-step-deg"),
        (["--rotate-to-viewer-mm", "0.5"], "lens rotation"),
    ],
)
def test_export_mistakes(tmp_path, capsys, extra, message):
    layout = make_layout([[1, 2, 5, 2]], seed=5)
    save_layout(layout, tmp_path / "solve")
    out = tmp_path / "files"
    assert main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), *extra]) == 2
    # progress lines aside (stderr is no terminal here), one line
    err = [ln for ln in capsys.readouterr().err.strip().splitlines() if not PROGRESS.match(ln)]
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_calibrate(tmp_path, capsys):
    from lenticad.cad.calibrate import calibration_layout
    from lenticad.fabricate import thickness_mm
    from lenticad.profiles import load_profile

    prof = load_profile()
    layout = calibration_layout(prof, steps=6)
    t, rep = thickness_mm(
        layout.pixels[..., 0],
        attenuation_per_mm=prof.black_attenuation_per_mm,
        max_thickness_mm=prof.black_max_thickness_mm,
        layer_mm=prof.layer_mm,
    )
    steps = np.unique(np.round(t[0], 6))
    np.testing.assert_allclose(
        steps, np.round(np.linspace(0, rep.max_thickness_mm, 6) / prof.layer_mm) * prof.layer_mm, atol=1e-9
    )
    assert set(np.unique(layout.widths)) == set(prof.lens_widths_px) | {1}
    out = tmp_path / "cal"
    assert main(["calibrate", "-o", str(out), "--steps", "4"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["name"] == "calibration" and (out / "layout.json").is_file()
    assert len(manifest["lenses"]) == len(prof.lens_widths_px)


def test_export_resume_skips_finished_strips(tmp_path, monkeypatch):
    import dataclasses

    from lenticad.cad import export as ex
    from lenticad.cad import tasks
    from lenticad.profiles import load_profile

    layout = make_layout([[5, 5]] * 20, seed=7)
    profile = dataclasses.replace(load_profile(), max_strip_height_mm=20.0)
    reference = ex.export_print(layout, profile, tmp_path / "ref", jobs=1, gray="luminance", assembly=False)
    calls = []
    real = tasks.export_part

    def interrupted(job):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append((job.strip.index, job.part))
        return real(job)

    monkeypatch.setattr(tasks, "export_part", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ex.export_print(layout, profile, tmp_path / "out", jobs=1, gray="luminance", assembly=False, resume=True)
    assert not (tmp_path / "out" / "manifest.json").exists()
    again = []

    def counted(job):
        again.append((job.strip.index, job.part))
        return real(job)

    monkeypatch.setattr(tasks, "export_part", counted)
    manifest = ex.export_print(layout, profile, tmp_path / "out", jobs=1, gray="luminance", assembly=False, resume=True)
    assert not set(again) & set(calls) and len(again) + 2 == 2 * len(reference["strips"])
    for a, b in zip(reference["strips"], manifest["strips"]):  # identical files, STEP included
        assert {k: v["sha256"] for k, v in a["files"].items()} == {k: v["sha256"] for k, v in b["files"].items()}


def test_export_wide_print_in_tiles_and_only_some(tmp_path, capsys):
    """A print wider than the tray comes out in tile columns; --tiles exports a chosen few."""
    from lenticad.profiles import resolve_profile_path

    text = resolve_profile_path("objet500_connex").read_text()
    small = tmp_path / "small_tray.toml"
    small.write_text(
        text.replace("tray_mm = [490.0, 390.0, 200.0]", "tray_mm = [25.0, 390.0, 200.0]").replace(
            'name = "objet500_connex"', 'name = "small_tray"'
        )
    )
    layout = replace(make_layout([[5] * 20, [2] * 50], seed=6), lens_model="spherical")  # 50 mm of pixels
    save_layout(layout, tmp_path / "solve")
    args = [
        "export",
        str(tmp_path / "solve" / "layout.json"),
        "--profile",
        str(small),
        "--gray",
        "luminance",
        "--no-assembly",
        "--jobs",
        "1",
        "--model",
        "spherical",
    ]
    out = tmp_path / "files"
    assert main([*args, "-o", str(out), "--tiles", "1-2"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    tiles = manifest["tiles"]
    assert tiles["columns"] >= 3 and tiles["partial"] and tiles["exported"] == [1, 2]
    assert [s["index"] for s in manifest["strips"]] == [1, 2]
    assert (out / "print_t01.3mf").is_file() and not (out / "print_t00.3mf").exists()
    for st in manifest["strips"]:
        lo, hi = st["materials"]["clear"]["bounding_box_mm"]
        assert hi[0] - lo[0] <= 25.0 + 1e-9
    capsys.readouterr()
    for bad, message in (("9", "not [9]"), ("a-b", "--tiles")):
        assert main([*args, "-o", str(tmp_path / f"bad{bad}"), "--tiles", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]
        assert not (tmp_path / f"bad{bad}").exists()


def test_every_file_is_identical_across_exports_and_the_manifest_is_self_contained(tmp_path, capsys):
    """Two exports of one layout, a second apart: every file byte for byte (EXR and manifest included); the
    manifest holds every lens design in full and the backlight's physical size, also in the image files."""
    import hashlib
    import time

    import OpenImageIO as oiio

    from lenticad.solver.lenses import LensDesign

    layout = make_layout([[1, 2, 5, 2], [5, 5]], seed=4)
    save_layout(layout, tmp_path / "solve")
    outs = []
    for i in range(2):
        out = tmp_path / f"files{i}"
        assert (
            main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), "--no-assembly", "--jobs", "1"])
            == 0
        )
        outs.append(out)
        time.sleep(1.1)  # a timestamp in any file would differ
    # run.json records when and how each command ran (its time and -o differ by design); every file it lists is
    # compared, and it lists the same files
    files = sorted(p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file() and p.name != "run.json")
    assert files == sorted(p.relative_to(outs[1]) for p in outs[1].rglob("*") if p.is_file() and p.name != "run.json")
    records = [json.loads((o / "run.json").read_text()) for o in outs]
    assert records[0]["files"] == records[1]["files"] and sorted(records[0]["files"]) == [str(f) for f in files]
    for rel in files:
        a, b = (hashlib.sha256((o / rel).read_bytes()).hexdigest() for o in outs)
        assert a == b, rel
    manifest = json.loads((outs[0] / "manifest.json").read_text())
    assert manifest["schema_version"] == 2 and "wall_time_s" not in manifest
    designs = manifest["lens_designs"]
    assert {round(d["width_mm"], 9) for d in designs} == {1.0, 2.5}  # the 2 px and 5 px lenses at 0.5 mm pitch
    for d in designs:
        back = LensDesign.from_dict(d)
        assert back.spec.key() == d["design_key"] and back.width_mm == d["width_mm"]
        assert set(d["lens"]) >= {"c_per_mm", "k", "coeffs_mm"} and d["image_surface"]["kind"] == "planar"
    bl = manifest["backlight"]
    assert bl["pixel_mm"] == [0.5, 0.5] and bl["dpi"] == [pytest.approx(50.8), pytest.approx(50.8)]
    for suffix in (".png", ".exr"):
        inp = oiio.ImageInput.open(str(outs[0] / f"backlight{suffix}"))
        spec = inp.spec()
        inp.close()
        assert [spec.width, spec.height] == bl["pixels"]
        assert spec.get_float_attribute("XResolution") == pytest.approx(50.8, rel=1e-3)
        assert spec.get_string_attribute("DateTime") == ""


def _threemf_meshes(path):
    """Independent of lenticad and lib3mf: every mesh object of a 3MF as (V, 3) vertices and (T, 3)
    triangles, parsed from its XML text with zipfile and ElementTree."""
    import xml.etree.ElementTree as ET
    import zipfile

    ns = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("3D/3dmodel.model"))
    out = []
    for mesh in root.iter(ns + "mesh"):
        v = np.array([[float(x.get(a)) for a in "xyz"] for x in mesh.find(ns + "vertices")])
        t = np.array([[int(x.get(a)) for a in ("v1", "v2", "v3")] for x in mesh.find(ns + "triangles")])
        out.append((v, t))
    return out


def _edge_check(path, mesh=None):
    """Independent of lenticad: read a binary STL with struct (or take a 3MF mesh's vertices and triangles),
    merge equal vertices, count edge uses."""
    import struct

    if mesh is None:
        data = path.read_bytes()
        n = struct.unpack("<I", data[80:84])[0]
        dt = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        rec = np.frombuffer(data[84 : 84 + 50 * n], dtype=dt)
        v, t0 = rec["v"].reshape(-1, 3).astype(np.float64), np.arange(3 * n).reshape(-1, 3)
    else:
        v, t0 = mesh
    return weld_counts(v, t0)


@pytest.mark.slow
@pytest.mark.parametrize(
    "sample, width_mm", [("wall_and_discs", None), ("layered_planes", None), ("wall_and_discs", 560.0)]
)  # wider than the tray: two tiles
def test_meshes_are_closed_two_manifolds_as_written(tmp_path, capsys, sample, width_mm):
    """Every edge of every written STL in exactly two triangles, consistently wound, no triangle below
    1e-10 mm² in float32, at the samples' default size and on a print tiled across the tray."""
    from helpers import SAMPLES

    from lenticad import load_lightfield, load_profile, optimize

    layout, _ = optimize(
        load_lightfield(SAMPLES / sample),
        load_profile(),
        progress=False,
        width_mm=width_mm,
        height_mm=10.0 if width_mm else None,
    )
    save_layout(layout, tmp_path / "solve")
    out = tmp_path / "files"
    assert main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), "--no-assembly"]) == 0
    stls = sorted(out.glob("*.stl"))
    assert len(stls) >= (4 if width_mm else 2)
    manifest = json.loads((out / "manifest.json").read_text())
    volumes = {}
    for path in stls:
        bad_edges, bad_winding, slivers, volume = _edge_check(path)
        assert (bad_edges, bad_winding, slivers) == (0, 0, 0), path.name  # _print.stl (for OpenSCAD) too
        assert volume > 0
        volumes[path.name] = volume
    for path in sorted(out.glob("*.3mf")):  # decimal text: its vertices must stay apart when read back
        for mesh in _threemf_meshes(path):
            assert _edge_check(path, mesh)[:3] == (0, 0, 0), path.name
    assert all(m == "sweep" for s in manifest["strips"] for m in s["mesher"].values())  # no fallback needed
    for strip in manifest["strips"]:
        for mat in ("clear", "black"):
            name = strip["files"][f"stl_{mat}"]["path"]
            # float32 coordinates (STL) against the float64 mesh: within their rounding
            assert volumes[name] == pytest.approx(strip["materials"][mat]["mesh_volume_mm3"], rel=1e-5)


def test_resume_with_another_layout_or_options_redoes_the_parts_it_cannot_use(tmp_path, monkeypatch):
    """A .parts record made from layout A is not mixed into an export of layout B (nor one with other options),
    nor is a part whose file was changed since: each is redone, with a warning, and the files equal B's."""
    import dataclasses
    import warnings

    from lenticad.cad import export as ex
    from lenticad.cad import tasks
    from lenticad.profiles import load_profile

    profile = dataclasses.replace(load_profile(), max_strip_height_mm=20.0)
    a = make_layout([[5, 5]] * 12, seed=7)
    b = make_layout([[5, 5]] * 12, seed=8)  # same shape, other pixels
    reference = ex.export_print(b, profile, tmp_path / "ref", jobs=1, gray="luminance", assembly=False)
    real = tasks.export_part
    calls = []

    def interrupted(job):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(1)
        return real(job)

    monkeypatch.setattr(tasks, "export_part", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ex.export_print(a, profile, tmp_path / "out", jobs=1, gray="luminance", assembly=False, resume=True)
    monkeypatch.setattr(tasks, "export_part", real)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        manifest = ex.export_print(b, profile, tmp_path / "out", jobs=1, gray="luminance", assembly=False, resume=True)
    assert sum("another layout" in str(w.message) for w in caught) == 3
    for x, y in zip(reference["strips"], manifest["strips"]):
        assert {k: v["sha256"] for k, v in x["files"].items()} == {k: v["sha256"] for k, v in y["files"].items()}


def test_an_export_removes_the_files_of_the_previous_export_it_replaces(tmp_path, capsys):
    import dataclasses

    from lenticad.profiles import load_profile, resolve_profile_path

    two = make_layout([[5, 5]] * 12, seed=1)
    src = resolve_profile_path("objet500_connex").read_text()
    short = tmp_path / "short.toml"
    short.write_text(src.replace("max_strip_height_mm = 120.0", "max_strip_height_mm = 20.0"))
    save_layout(dataclasses.replace(two, profile=load_profile(short).to_dict()), tmp_path / "two")
    out = tmp_path / "files"
    assert main(["export", str(tmp_path / "two" / "layout.json"), "-o", str(out), "--no-assembly"]) == 0
    assert (out / "print_t01_clear.stl").is_file()
    (out / "notes.txt").write_text("a user's own file")
    one = make_layout([[5, 5]] * 2, seed=2)
    save_layout(one, tmp_path / "one")
    capsys.readouterr()
    assert main(["export", str(tmp_path / "one" / "layout.json"), "-o", str(out), "--no-assembly"]) == 0
    assert "removed" in capsys.readouterr().err
    assert not list(out.glob("print_t01*")) and (out / "print_t00_clear.stl").is_file()
    assert (out / "notes.txt").read_text() == "a user's own file"
    listed = {
        f["path"] for st in json.loads((out / "manifest.json").read_text())["strips"] for f in st["files"].values()
    }
    assert {p.name for p in out.glob("print_t*")} == listed


def test_step_writer_option(tmp_path, capsys):
    """--step-writer occt writes the same solids through OCCT's translator (read back with OCCT: same volumes as the
    default writer's files); the manifest says which wrote them; an unknown writer is a one-line error."""
    from build123d import import_step

    layout = make_layout([[1, 2, 5, 2], [5, 5]], seed=4)
    save_layout(layout, tmp_path / "solve")
    common = [str(tmp_path / "solve" / "layout.json"), "--gray", "luminance", "--jobs", "1", "--name", "demo"]
    volumes = {}
    for writer in ("lenticad", "occt"):
        out = tmp_path / writer
        assert main(["export", *common, "-o", str(out), "--step-writer", writer]) == 0
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["tolerances"]["step_writer"] == writer
        text = (out / "demo_t00_black.step").read_text(encoding="latin-1")
        assert ("lenticad STEP writer" in text) == (writer == "lenticad")
        volumes[writer] = {m: import_step(str(out / f"demo_t00_{m}.step")).volume for m in ("clear", "black")}
        materials = manifest["strips"][0]["materials"]
        for m in ("clear", "black"):
            assert volumes[writer][m] == pytest.approx(materials[m]["step_volume_mm3"], rel=1e-9)
    for m in ("clear", "black"):
        assert volumes["lenticad"][m] == pytest.approx(volumes["occt"][m], rel=1e-9)
    capsys.readouterr()
    assert main(["export", *common, "-o", str(tmp_path / "bad"), "--step-writer", "acis"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--step-writer" in err[0]
    assert not (tmp_path / "bad").exists()
