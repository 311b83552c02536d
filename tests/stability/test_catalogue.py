"""The stability catalogue: degenerate, extreme and adversarial inputs of every module, and what each
must give (finite values, the expected limit, or a clear error). The solver's own cases are in
test_solver_stability.py, the optics' in tests/optics and tests/solver/test_lenses.py."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from helpers import make_layout

from lenticad.exceptions import LenticadError, ParameterError
from lenticad.lightfield import LightField, resample_axis, to_display_grid
from lenticad.profiles import load_profile
from lenticad.solver import distribute

# --- light fields and resampling -------------------------------------------------------------


def test_black_light_field_solves_to_zero_error():
    layout = distribute(np.zeros((5, 3, 20, 3)), [1, 2, 5], progress=False)
    assert layout.error == 0.0 and np.all(layout.pixels == 0.0)


def test_single_column_and_single_row():
    layout = distribute(np.random.default_rng(0).random((4, 1, 1, 1)), [1, 2], progress=False)
    assert layout.scanline_widths(0).tolist() == [1]


def test_huge_values_stay_finite():
    grid = 1e100 * np.random.default_rng(1).random((5, 2, 30, 1))
    layout = distribute(grid, [1, 2, 3], progress=False)
    assert np.isfinite(layout.error) and layout.error > 0


@pytest.mark.parametrize("old,new", [(1, 7), (9, 1), (2, 1000), (1000, 3)])
def test_extreme_resampling_ratios_keep_constants(old, new):
    out = resample_axis(np.full((old, 2), 0.3), 0, new)
    np.testing.assert_allclose(out, 0.3, rtol=1e-12)


def test_zero_size_sampling_is_refused():
    with pytest.raises(ParameterError, match="columns"):
        to_display_grid(LightField(views=np.zeros((2, 4, 4, 1))), 2, 4, 0)


# --- gray ------------------------------------------------------------------------------------


def test_white_and_black_pixels_give_the_thickness_limits():
    from lenticad.fabricate import thickness_mm

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t, rep = thickness_mm(np.array([1.0, 0.0]), attenuation_per_mm=2.19, max_thickness_mm=2.1, layer_mm=0.016)
    assert t[0] == 0.0 and t[1] == rep.max_thickness_mm


def test_color2gray_of_a_flat_image_is_flat():
    from lenticad.fabricate import color2gray, luminance

    img = np.full((12, 17, 3), [0.2, 0.6, 0.4])
    g = color2gray(img)
    assert np.ptp(g) < 1e-12  # flat stays flat, at the luminance (CIELAB's Y weights differ in the 5th digit)
    np.testing.assert_allclose(g, luminance(img), atol=1e-4)


# --- lens design -----------------------------------------------------------------------------


@pytest.mark.parametrize("fov,views", [(1.0, 3), (120.0, 3), (30.0, 1)])
def test_lens_design_extremes_are_finite(tmp_path, monkeypatch, fov, views):
    from lenticad.solver.lenses import DesignSpec, design_lens

    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path))
    d = design_lens(DesignSpec(fov, 1.47, views, "spherical"), 1.0)
    assert np.all(np.isfinite([d.c, *d.image.params, *d.per_view_rms_px])) and d.mse_px2 <= d.start_mse_px2


def test_impossible_field_of_view_is_a_clear_error():
    from lenticad.solver.lenses import DesignSpec, design_lens

    with pytest.raises(LenticadError, match="field of view"):
        design_lens(DesignSpec(180.0, 1.47, 3), 1.0)


# --- CAD -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "rows,fill",
    [([[1] * 12], None), ([[12]], None), ([[2, 10]], 1.0), ([[5, 5, 2]], 0.0)],
    ids=["all bare pixels", "one lens over the scanline", "all white: no black", "all black: thickest"],
)
def test_degenerate_prints_give_valid_solids(rows, fill, tmp_path):
    from build123d import import_step

    from lenticad.cad.brep import check_valid, strip_solids
    from lenticad.cad.export import prepare
    from lenticad.cad.geometry import margin_boxes
    from lenticad.cad.mesh import strip_meshes
    from lenticad.cad.step import write_step_direct

    layout = make_layout(rows)
    if fill is not None:
        layout.pixels[:] = fill
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fab = prepare(layout, load_profile(), gray="luminance")
    strip = fab.strips[0]
    boxes = margin_boxes(fab.geometry, strip)
    solids = strip_solids(fab.geometry, strip, boxes)
    assert check_valid(solids["clear"]) == [] and check_valid(solids["black"]) == []
    mesh = strip_meshes(fab.geometry, strip, boxes, 1e-3)
    if fill == 1.0:
        assert not solids["black"] and mesh.manifolds["black"].volume() == 0.0
    assert mesh.manifolds["clear"].volume() == pytest.approx(sum(s.volume for s in solids["clear"]), rel=1e-4)
    # lenticad's STEP writer: the same solids read back by OCCT (an empty black file is a valid empty part)
    for mat in ("clear", "black"):
        volume = write_step_direct(tmp_path / f"{mat}.step", fab.geometry, strip, boxes, mat)
        read = import_step(str(tmp_path / f"{mat}.step")).solids()
        assert len(read) == len(solids[mat]) and check_valid(read) == []
        want = sum(s.volume for s in solids[mat])
        assert volume == pytest.approx(want, rel=1e-11, abs=1e-12)
        assert sum(s.volume for s in read) == pytest.approx(want, rel=1e-11, abs=1e-12)


# --- simulation ------------------------------------------------------------------------------


def test_viewer_at_a_grazing_position_stays_finite():
    from lenticad.simulation.scene import EFFECTS, Scene, validate_scene
    from lenticad.simulation.simulator import simulate_views
    from lenticad.solver.lenses import lens_designs

    layout = make_layout([[1, 5, 10, 2, 1, 1], [10, 10]])
    profile = load_profile()
    scene = validate_scene(Scene(viewer_distance_mm=1.0, path_mm=(-500.0, 500.0), views=3, vertical_offset_mm=900.0))
    dec = [{"effect": e, "on": e != "rotation", "reason": "test"} for e in EFFECTS]
    sim = simulate_views(layout, profile, scene, lens_designs(layout, profile), dec)
    assert np.all(np.isfinite(sim.views)) and sim.views.min() >= 0
