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

    from lenticad.simulate.scene import Scene, for_layout

    layout = replace(make_layout([[1, 2, 5, 2]]), lens_model="spherical", image_surface="patches")
    assert (for_layout(Scene(), layout).model, for_layout(Scene(), layout).image_surface) == ("spherical", "patches")
    asked = for_layout(Scene(model="aspheric", image_surface="facets"), layout)
    assert (asked.model, asked.image_surface) == ("aspheric", "facets")
