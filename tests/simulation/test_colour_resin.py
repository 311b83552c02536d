"""`appearance = "colour_resin"`: the physical trace sees a colour printer's halftoned image plane voxel column by
voxel column; a flat colour comes back as printed, and the voxel lookup agrees with the per-pixel plane."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from helpers import make_layout

from lenticad import load_profile
from lenticad.color import to_linear
from lenticad.exceptions import ParameterError
from lenticad.fabricate.colour_plane import palette_of
from lenticad.layout import psnr_db
from lenticad.lightfield import linear_to_srgb
from lenticad.simulation.effects import physical_pixels
from lenticad.simulation.scene import Scene, SceneError, validate_scene
from lenticad.simulation.simulator import simulate_views
from lenticad.simulation.trace import trace_views
from lenticad.solver.lenses import lens_designs

ROW = [1, 4, 4, 2, 6, 1, 1, 3, 5, 2, 8, 1]
PROFILE = load_profile("polyjet_colour")


def _decisions(on):
    from lenticad.simulation.scene import EFFECTS

    return [{"effect": e, "on": e in on, "reason": "test"} for e in EFFECTS]


def test_a_flat_in_gamut_colour_is_seen_as_its_halftone_prints_it():
    palette, _ = palette_of(PROFILE.colour, PROFILE.layer_mm)
    colour = palette.linear_rgb[[5, 20, 40, 69]].mean(axis=0)  # a mix of the printer's stacks: in its gamut
    layout = make_layout([ROW], seed=1)
    layout.pixels[:] = linear_to_srgb(colour) if layout.values == "srgb" else colour
    scene = validate_scene(Scene(views=3, rays_per_pixel=8, appearance="colour_resin"))
    sim = simulate_views(layout, PROFILE, scene, decisions=_decisions({"trace"}))
    seen = to_linear(sim.views, layout.values).reshape(-1, 3)
    lit = np.all(seen > 1e-6, axis=1)  # rays lost at steep rims leave into the dark room
    assert lit.mean() > 0.9
    # what a lens images is a part of one pixel's voxel columns: the mix within a few voxels of the 59-row column
    np.testing.assert_allclose(np.median(seen[lit], axis=0), colour, atol=0.02)
    # a lens sees part of a pixel's voxel columns, each one stack: rays scatter about the mix by the columns'
    # contrast, nearly all within 0.1 (the rest partly lost at a rim, darker)
    assert np.mean(np.all(np.abs(seen[lit] - colour) < 0.1, axis=1)) > 0.9
    # the white stack everywhere (the gamut's one brightest colour: no other mix gives it): every voxel alike, seen
    # exactly (but for the rays partly lost at a rim)
    white = layout.pixels.copy()
    layout.pixels[:] = 1.0
    one = to_linear(simulate_views(layout, PROFILE, scene, decisions=_decisions({"trace"})).views, layout.values)
    assert np.mean(np.all(np.abs(one.reshape(-1, 3) - 1.0) < 1e-5, axis=1)) > 0.9
    layout.pixels[:] = white
    # the voxels, not the pixel's colour: an ideal plane of the same colour is seen otherwise
    ideal = simulate_views(layout, PROFILE, replace(scene, appearance="ideal"), decisions=_decisions({"trace"}))
    assert np.max(np.abs(ideal.views - sim.views)) > 1e-3


def test_the_voxel_lookup_agrees_with_the_pixel_plane_it_repeats():
    layout = make_layout([ROW, ROW], seed=2)
    designs = lens_designs(layout, PROFILE)
    scene = validate_scene(Scene(views=3, rays_per_pixel=8, appearance="ideal"))
    per_pixel = trace_views(layout, PROFILE, scene, designs, printed=False).views_linear
    lin = to_linear(physical_pixels(layout, layout.pixels), layout.values)
    plane = np.repeat(lin, 4, axis=1)  # each pixel's colour over four columns of a quarter pixel
    fine = trace_views(
        layout, PROFILE, scene, designs, printed=False, image_colour=plane, image_pitch_mm=PROFILE.pixel_pitch_mm / 4
    ).views_linear
    a, b = linear_to_srgb(np.clip(per_pixel, 0, 1)), linear_to_srgb(np.clip(fine, 0, 1))
    # the same colour under every landing point: only a ray landing within rounding of a pixel's edge can differ
    assert psnr_db(float(np.mean((a - b) ** 2))) >= 60.0


def test_colour_resin_needs_a_colour_profile_and_the_scene_names_the_appearances():
    layout = make_layout([ROW], seed=1)
    scene = validate_scene(Scene(views=2, rays_per_pixel=4, appearance="colour_resin"))
    with pytest.raises(ParameterError, match=r"\[colour\] section"):
        simulate_views(layout, load_profile("objet500_connex"), scene, decisions=_decisions({"trace"}))
    with pytest.raises(SceneError, match="colour_resin"):
        validate_scene(Scene(appearance="resin"))


def test_a_colour_print_is_scored_in_ciede2000_and_the_report_says_it(tmp_path):
    from skimage.color import deltaE_ciede2000, rgb2lab

    from lenticad.simulation.report import run_scene
    from lenticad.simulation.simulator import metrics

    rng = np.random.default_rng(3)
    ref = rng.uniform(0.05, 0.95, (2, 3, 8, 3))
    views = np.clip(ref + rng.normal(0.0, 0.03, ref.shape), 0, 1)
    m = metrics(views, ref, "srgb")
    # skimage's own sRGB to Lab (D65) as the independent path
    want = [float(np.mean(deltaE_ciede2000(rgb2lab(views[i]), rgb2lab(ref[i])))) for i in range(2)]
    np.testing.assert_allclose(m["delta_e2000"], want, rtol=1e-3)
    assert "delta_e2000" not in metrics(views, ref)
    layout = make_layout([ROW, ROW], seed=4)
    grid = rng.uniform(0.05, 0.95, (layout.sampling.angular_samples, 2, layout.sampling.columns, 3))
    scene = validate_scene(Scene(views=3, rays_per_pixel=4, appearance="colour_resin", simulate=("trace",)))
    result = run_scene(layout, PROFILE, scene, tmp_path / "sim", grid)
    assert len(result["metrics"]["adaptive"]["delta_e2000"]) == 3
    report = (tmp_path / "sim" / "report.md").read_text()
    assert "mean CIEDE2000" in report and "pixels are outside its gamut" in report
