"""``optimize --scene SCENE.toml`` solves for the scene's viewer; ``simulate --scene`` says in report.md which
viewer the layout was solved for and how far the scene's viewer is from it; with depth steps it traces the print."""

from __future__ import annotations

import json

import pytest
from helpers import SAMPLES
from helpers import run_cli as run

GALLERY = SAMPLES / "scenes" / "gallery.toml"


@pytest.mark.slow
def test_the_solve_takes_the_scenes_viewer_and_the_report_says_so(tmp_path, capsys):
    code, _, err = run(
        ["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "g", "--width-mm", "30", "--scene", GALLERY], capsys
    )
    assert code == 0, err
    viewing = json.loads((tmp_path / "g" / "layout.json").read_text())["solver"]["viewing"]
    assert viewing == {"distance_mm": 1500.0, "path_mm": [-300.0, 300.0]}  # the scene's [viewer]
    code, _, err = run(["simulate", tmp_path / "g" / "layout.json", "--scene", GALLERY, "-o", tmp_path / "s"], capsys)
    assert code == 0, err
    report = (tmp_path / "s" / "report.md").read_text()
    assert "Solved for this scene's viewer: 1500 mm away, path -300 .. 300 mm." in report
    assert "Every scanline was checked under gallery.toml" in report  # --scene checks every scanline under it
    # the default solve (a viewing zone), seen by the gallery visitor: the report says the visitor is inside it
    code, _, _ = run(["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "d", "--width-mm", "30"], capsys)
    assert code == 0
    code, _, _ = run(["simulate", tmp_path / "d" / "layout.json", "--scene", GALLERY, "-o", tmp_path / "t"], capsys)
    assert code == 0
    report = (tmp_path / "t" / "report.md").read_text()
    assert (
        "Solved for a viewing zone 400 .. 2000 mm away, path -300 .. 300 mm; this scene's viewer is 1500 mm away "
        "(inside the zone), path -300 .. 300 mm (0 mm of it outside the solve's path)." in report
    )
    # solved for one viewer elsewhere: the report names both viewers and the distance between them
    code, _, _ = run(
        [
            "optimize",
            SAMPLES / "wall_and_discs",
            "-o",
            tmp_path / "v",
            "--width-mm",
            "30",
            "--viewer-distance-mm",
            "600",
            "--viewer-path-mm",
            "-120,120",
        ],
        capsys,
    )
    assert code == 0
    code, _, _ = run(["simulate", tmp_path / "v" / "layout.json", "--scene", GALLERY, "-o", tmp_path / "u"], capsys)
    assert code == 0
    report = (tmp_path / "u" / "report.md").read_text()
    assert "Solved for a viewer 600 mm away, path -120 .. 120 mm; this scene's viewer is 1500 mm away (2.50x" in report
    assert "360 mm of it outside the solve's path" in report
    # the adaptive print has depth steps: auto traced the print as exported, and says so
    result = json.loads((tmp_path / "t" / "scene.json").read_text())
    on = {d["effect"] for d in result["effects"] if d["on"]}
    assert "trace" in on and result["trace"]["rays"] > 0
    assert "physical trace" in report


def test_scene_and_viewer_options_together_are_refused(tmp_path, capsys):
    out = tmp_path / "x"
    argv = ["optimize", SAMPLES / "wall_and_discs", "-o", out, "--scene", GALLERY, "--viewer-distance-mm", "900"]
    code, _, err = run(argv, capsys)
    assert code == 2 and "--scene" in err and "Traceback" not in err and not out.exists()
    code, _, err = run(
        ["optimize", SAMPLES / "wall_and_discs", "-o", out, "--scene", GALLERY, "--error-model", "pinhole"], capsys
    )
    assert code == 2 and "--scene" in err and "pinhole" in err and not out.exists()
    code, _, err = run(["optimize", SAMPLES / "wall_and_discs", "-o", out, "--scene", tmp_path / "none.toml"], capsys)
    assert code == 2 and "none.toml" in err and not out.exists()


def test_a_colour_backlit_print_is_scored_against_the_colour_light_field(tmp_path, monkeypatch):
    """The colour backlight approximates the light field's colours: its views are held against the colour
    reference, a gray print over white against the gray one."""
    import lenticad.pipeline as pipeline
    from lenticad import load_lightfield, load_profile
    from lenticad.simulation import simulator
    from lenticad.simulation.report import run_scene
    from lenticad.simulation.scene import load_scene

    asked = []
    original = simulator.reference_views
    monkeypatch.setattr(simulator, "reference_views", lambda *a: asked.append(a[-1]) or original(*a))
    profile = load_profile()
    layout, grid = pipeline.optimize(
        load_lightfield(SAMPLES / "wall_and_discs"), profile, width_mm=20.0, progress=False
    )
    for name in ("colour_backlit", "gallery"):
        run_scene(layout, profile, load_scene(SAMPLES / "scenes" / f"{name}.toml"), tmp_path / name, grid)
    assert asked == [False, True]


@pytest.mark.slow
def test_a_scene_with_an_opaque_image_plane_is_solved_without_the_crossing_charge(tmp_path, capsys):
    """No ray reaches a neighbour's black under an opaque image plane: solving for such a scene charges no
    crossing unless told to; a gray scene (and no scene) charges it."""

    def crossing(out, *extra):
        argv = ["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / out, "--width-mm", "20", *extra]
        code, _, err = run(argv, capsys)
        assert code == 0, err
        return json.loads((tmp_path / out / "layout.json").read_text())["solver"]["crossing_black_mm"]

    opaque = SAMPLES / "scenes" / "dispersion.toml"  # appearance = "ideal"
    assert crossing("ideal", "--scene", opaque) is None
    assert crossing("ideal_told", "--scene", opaque, "--crossing") > 0
    assert crossing("gray", "--scene", GALLERY) > 0  # appearance = "printed"
    assert crossing("none") > 0 and crossing("none_off", "--no-crossing") is None
