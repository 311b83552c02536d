"""What is solved is what is printed: ``optimize``/``run`` take ``--model``/``--image-surface``, the optics solve
traces those lenses, the layout records them, and ``export`` builds them (refusing other lenses)."""

from __future__ import annotations

import json

import pytest
from helpers import SAMPLES, make_layout
from helpers import run_cli as run

from lenticad.layout import load_layout, save_layout

SMALL = ["--width-mm", "20", "--widths-px", "1,2,5"]


def test_the_lenses_asked_for_are_solved_recorded_and_exported(tmp_path, capsys):
    lf = SAMPLES / "wall_and_discs"
    assert run(["optimize", lf, "-o", tmp_path / "default", *SMALL], capsys)[0] == 0
    argv = ["optimize", lf, "-o", tmp_path / "sph", *SMALL, "--model", "spherical", "--image-surface", "patches"]
    assert run(argv, capsys)[0] == 0
    default, sph = load_layout(tmp_path / "default"), load_layout(tmp_path / "sph")
    assert (default.lens_model, default.image_surface) == ("aspheric", "planar")
    assert (sph.lens_model, sph.image_surface) == ("spherical", "patches")
    # the optics model traced other lenses: other errors (the pinhole model would give the same)
    assert sph.error != pytest.approx(default.error, rel=1e-6)
    assert sph.regular_error[5] != pytest.approx(default.regular_error[5], rel=1e-6)
    meta = json.loads((tmp_path / "sph" / "layout.json").read_text())
    assert meta["solver"]["lens_model"] == "spherical" and meta["solver"]["image_surface"] == "patches"
    # export builds the layout's lenses without being told
    code, _, _ = run(["export", tmp_path / "sph" / "layout.json", "-o", tmp_path / "files", "--no-step"], capsys)
    assert code == 0
    lenses = json.loads((tmp_path / "files" / "manifest.json").read_text())["lenses"]
    assert lenses and all(d["model"] == "spherical" and d["image_surface"] == "patches" for d in lenses.values())


@pytest.mark.parametrize(
    "extra, flag", [(["--model", "spherical"], "--model"), (["--image-surface", "facets"], "--image-surface")]
)
def test_export_refuses_lenses_the_layout_was_not_solved_for(tmp_path, capsys, extra, flag):
    save_layout(make_layout([[1, 2, 5, 2]], seed=5), tmp_path / "solve")
    out = tmp_path / "files"
    code, _, err = run(["export", tmp_path / "solve" / "layout.json", "-o", out, *extra], capsys)
    said = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(said) == 1 and flag in said[0] and "aspheric lenses on a planar" in said[0]
    assert not out.exists()


def test_a_layout_from_before_the_lenses_were_recorded_reads_as_aspheric_planar(tmp_path):
    save_layout(make_layout([[1, 2, 5, 2]], seed=5), tmp_path / "a")
    meta = json.loads((tmp_path / "a" / "layout.json").read_text())
    del meta["solver"]["lens_model"], meta["solver"]["image_surface"]
    (tmp_path / "a" / "layout.json").write_text(json.dumps(meta))
    layout = load_layout(tmp_path / "a")
    assert (layout.lens_model, layout.image_surface) == ("aspheric", "planar")


def test_a_scene_simulates_the_layouts_lenses_unless_it_names_others():
    from dataclasses import replace

    from lenticad.simulation.scene import Scene, for_layout

    layout = replace(make_layout([[1, 2, 5, 2]]), lens_model="spherical", image_surface="patches")
    assert (for_layout(Scene(), layout).model, for_layout(Scene(), layout).image_surface) == ("spherical", "patches")
    asked = for_layout(Scene(model="aspheric", image_surface="facets"), layout)
    assert (asked.model, asked.image_surface) == ("aspheric", "facets")


def test_export_resolve_prints_the_layout_solved_for_the_lenses_it_builds(tmp_path, capsys):
    # --resolve: the layout solved again for the asked lenses, exactly what `optimize --model ...` gives for the same
    # input and options, printed with those lenses, and on record in the print folder
    import numpy as np

    lf = SAMPLES / "wall_and_discs"
    small = [*SMALL, "--height-mm", "5", "--reverse", "--filter", "box"]  # recorded by the solve, read again so
    assert run(["optimize", lf, "-o", tmp_path / "asph", *small], capsys)[0] == 0
    argv = ["optimize", lf, "-o", tmp_path / "sph", *small, "--model", "spherical", "--image-surface", "patches"]
    assert run(argv, capsys)[0] == 0
    out = tmp_path / "files"
    lenses = ["--model", "spherical", "--image-surface", "patches"]
    code, _, err = run(["export", tmp_path / "asph" / "layout.json", "-o", out, *lenses, "--no-step"], capsys)
    assert code == 2 and "--resolve" in err and not out.exists()
    code, _, err = run(
        ["export", tmp_path / "asph" / "layout.json", "-o", out, *lenses, "--resolve", "--no-step"], capsys
    )
    assert code == 0, err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["layout"]["file"] == "layout.json"
    assert {"layout.json", "layout.npz"} <= set(manifest["other_files"])
    assert all(d["model"] == "spherical" and d["image_surface"] == "patches" for d in manifest["lenses"].values())
    printed, direct = load_layout(out), load_layout(tmp_path / "sph")
    assert (printed.lens_model, printed.image_surface) == ("spherical", "patches")
    assert printed.source_reading == direct.source_reading == {"reverse": True, "filter": "box"}
    np.testing.assert_array_equal(printed.widths, direct.widths)
    np.testing.assert_array_equal(printed.pixels, direct.pixels)
    assert printed.error == direct.error and printed.regular_error == direct.regular_error
    # an export of the original layout into the same folder leaves no re-solved layout behind
    assert run(["export", tmp_path / "asph" / "layout.json", "-o", out, "--no-step"], capsys)[0] == 0
    assert not (out / "layout.json").exists() and not (out / "layout.npz").exists()


def test_export_resolve_refusals_are_one_line(tmp_path, capsys):
    save_layout(make_layout([[1, 2, 5, 2]], seed=5), tmp_path / "solve")  # its input is recorded nowhere
    layout, out = tmp_path / "solve" / "layout.json", tmp_path / "files"
    code, _, err = run(["export", layout, "-o", out, "--model", "spherical", "--resolve"], capsys)
    said = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(said) == 1 and "--resolve" in said[0] and "--lightfield" in said[0], err
    code, _, err = run(["export", layout, "-o", out, "--lightfield", SAMPLES / "wall_and_discs"], capsys)
    assert code == 2 and "--resolve" in err and not out.exists()
    # the layout's own lenses: nothing to solve again, the plain export
    code, _, err = run(["export", layout, "-o", out, "--resolve", "--no-step", "--jobs", "1"], capsys)
    assert code == 0 and "nothing to solve again" in err and not (out / "layout.json").exists()
