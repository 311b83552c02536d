"""The colour backlight fitted through the print as built (lenticad.simulation.backlight_fit)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import make_layout

from lenticad import load_lightfield, load_profile
from lenticad.cli import main
from lenticad.fabricate.backlight import backlight_image
from lenticad.layout import save_layout
from lenticad.pipeline import optimize
from lenticad.simulation.backlight_fit import fit_viewpoints, traced_backlight
from lenticad.simulation.scene import Scene, validate_scene
from lenticad.simulation.simulator import metrics, reference_views, simulate_views
from lenticad.solver.lenses import lens_designs

SAMPLES = Path(__file__).resolve().parents[2] / "samples"


@pytest.fixture(scope="module")
def solved():
    profile = load_profile()
    lf = load_lightfield(SAMPLES / "wall_and_discs")
    layout, grid = optimize(lf, profile, width_mm=25.0, progress=False)
    return profile, layout, grid


def _scene_psnr(profile, layout, grid, backlight: str) -> float:
    scene = validate_scene(Scene(backlight=backlight, gray="value", views=9, simulate=("trace", "voxels", "gray")))
    sim = simulate_views(layout, profile, scene, lens_designs(layout, profile))
    ref = reference_views(grid, layout, profile, scene, gray=False)  # over a colour backlight: the colours
    return float(np.mean(metrics(sim.views, ref)["psnr_db"]))


def test_the_traced_backlight_shows_the_colours_better_than_one_colour_per_lens(solved):
    profile, layout, grid = solved
    traced = _scene_psnr(profile, layout, grid, "colour")
    per_lens = _scene_psnr(profile, layout, grid, "colour_per_lens")
    # measured 2026-12-21: about 1 dB on both samples printed 100 mm wide (benchmarks/bench_scene_gain.py)
    assert traced > per_lens + 0.3, (traced, per_lens)


def test_the_traced_backlight_is_a_bounded_deterministic_image(solved):
    profile, layout, _ = solved
    designs = lens_designs(layout, profile)
    a = traced_backlight(layout, profile, designs, gray="value")
    b = traced_backlight(layout, profile, designs, gray="value")
    assert a.shape == (layout.rows, layout.sampling.columns, 3) and np.array_equal(a, b)
    assert np.all(np.isfinite(a)) and a.min() >= 0.0 and a.max() <= 1.0
    # not the per-lens colours: the fit varies inside a lens (which one colour per lens cannot)
    assert not np.allclose(a, backlight_image(layout), atol=1e-3)


def test_one_colour_everywhere_gives_that_colour_s_hue_under_every_column():
    # every pixel the same colour printed with its largest channel as gray: the light that brings it back
    # through each column is its hue at full brightness, the paper's per-lens colour (up to the print's layers)
    layout = make_layout([[2, 5, 3], [5, 5]], seed=1)
    colour = np.array([0.8, 0.5, 0.3])
    layout = replace(layout, pixels=np.broadcast_to(colour, layout.pixels.shape).copy())
    profile = load_profile()
    got = traced_backlight(layout, profile, lens_designs(layout, profile), gray="value")
    want = backlight_image(layout)
    assert np.allclose(want, want[0, 0]) and want[0, 0].max() == pytest.approx(1.0)
    assert np.abs(got - want).max() < 0.06 and np.abs(got - want).mean() < 0.02


def test_a_gray_layout_gets_white_and_the_fit_follows_the_layout_s_viewer():
    profile = load_profile()
    layout = make_layout([[2, 5, 3]], seed=1, channels=1)
    assert np.array_equal(traced_backlight(layout, profile, {}, gray="value"), np.ones((1, 10, 3)))
    zone = fit_viewpoints(layout, profile)  # a pinhole layout: the default zone, its near, middle and far distances
    assert len(zone) == 15 and {d for d, _ in zone} == {500.0, 1300.0, 1900.0}
    assert (zone[0][1], zone[4][1]) == (-300.0, 300.0)
    far = fit_viewpoints(replace(layout, error_model="optics", viewing={"every_direction": True}), profile)
    assert len(far) == 9 and far[0][1] < 0 < far[-1][1] and far[0][0] > 5000  # every direction alike: a far sweep
    one = replace(layout, viewing={"distance_mm": 750.0, "path_mm": [-50.0, 80.0]})
    eyes = fit_viewpoints(one, profile)
    assert {d for d, _ in eyes} == {750.0} and eyes[0][1] == -50.0 and eyes[-1][1] == 80.0


def test_export_writes_the_traced_backlight_and_per_lens_on_request(tmp_path):
    import OpenImageIO as oiio

    layout = make_layout([[2, 5, 3], [5, 5]], seed=4)
    save_layout(layout, tmp_path / "solve")
    common = ["--gray", "value", "--no-assembly", "--jobs", "1", "--no-step"]
    images = {}
    for fit in ("traced", "per-lens"):
        out = tmp_path / fit
        args = ["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), "--backlight", fit, *common]
        assert main(args) == 0
        assert json.loads((out / "manifest.json").read_text())["backlight"]["fit"] == fit
        inp = oiio.ImageInput.open(str(out / "backlight.exr"))
        images[fit] = inp.read_image("float")
        inp.close()
    rep = images["per-lens"].shape[0] // layout.rows
    assert np.allclose(images["per-lens"][::rep], backlight_image(layout), atol=2e-3)  # half floats
    profile = load_profile()
    want = traced_backlight(layout, profile, lens_designs(layout, profile), gray="value")
    assert np.allclose(images["traced"][::rep], want, atol=2e-3)
    assert not np.allclose(images["traced"], images["per-lens"], atol=1e-2)


def test_a_scene_names_one_of_the_backlights(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text('[print]\nbacklight = "rainbow"\n')
    layout = make_layout([[2, 5, 3]], seed=4)
    save_layout(layout, tmp_path / "solve")
    code = main(["simulate", str(tmp_path / "solve" / "layout.json"), "-o", str(tmp_path / "o"), "--scene", str(scene)])
    err = capsys.readouterr().err
    assert code == 2 and "colour_per_lens" in err and "rainbow" in err and not (tmp_path / "o").exists()
