"""More of the stability catalogue (issue 11 item 6): both error models, the scene simulation, extremes."""

from __future__ import annotations

import numpy as np
import pytest

from lenticad.exceptions import ParameterError
from lenticad.profiles import load_profile
from lenticad.simulation.scene import EFFECTS, Scene, validate_scene
from lenticad.simulation.simulator import simulate_views
from lenticad.solver import distribute
from lenticad.solver.lenses import lens_designs

MODELS = ("pinhole", "optics")


def _decisions(on):
    return [{"effect": e, "on": e in on, "reason": "test"} for e in EFFECTS]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_light_fields_are_refused_by_the_api(model, bad):
    grid = np.random.default_rng(0).random((4, 3, 10, 3))
    grid[2, 1, 4, 0] = bad
    with pytest.raises(ParameterError, match="scanline 1"):
        distribute(grid, (1, 2), progress=False, error_model=model)


@pytest.mark.parametrize("model", MODELS)
def test_one_view_all_bare_is_exactly_zero(model):
    grid = np.random.default_rng(1).random((1, 3, 12, 3))
    lay = distribute(grid, (1,), progress=False, error_model=model)
    assert lay.error == 0.0 and np.allclose(lay.pixels, grid[0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("scale", [1e-30, 1e30])
def test_tiny_and_huge_values_stay_finite(model, scale):
    grid = scale * np.random.default_rng(2).random((5, 2, 20, 1))
    lay = distribute(grid, (1, 2, 5), progress=False, error_model=model)
    assert np.isfinite(lay.error) and lay.error >= 0 and np.all(np.isfinite(lay.pixels))


@pytest.mark.parametrize("model", MODELS)
def test_a_thousand_views(model):
    grid = np.random.default_rng(3).random((1000, 2, 12, 1))
    lay = distribute(grid, (1, 2, 3), progress=False, error_model=model)
    assert np.isfinite(lay.error) and lay.widths.sum() == 24


@pytest.mark.parametrize("model", MODELS)
def test_a_lens_wider_than_the_scanline_is_never_chosen(model):
    grid = np.random.default_rng(4).random((6, 2, 5, 3))
    lay = distribute(grid, (1, 2, 8), progress=False, error_model=model)
    assert 8 not in lay.widths.tolist() and lay.widths.sum() == 10


@pytest.fixture(scope="module")
def print_case():
    profile = load_profile()
    rng = np.random.default_rng(5)
    grid = rng.random((10, 3, 40, 3))
    lay = distribute(grid, (1, 2, 5, 10), progress=False, values="srgb")
    from dataclasses import replace

    from lenticad.layout import Sampling

    lay = replace(
        lay, sampling=Sampling(40, 3, 10, 3, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.fov_deg)
    )
    return profile, lay, lens_designs(lay, profile)


EVERY = {"lenses", "fov_overflow", "baffles", "voxels", "gray"}


@pytest.mark.parametrize("value", [0.0, 0.5, 1.0])
def test_constant_and_black_fields_through_the_scene_simulation(print_case, value):
    from dataclasses import replace

    profile, lay, designs = print_case
    flat = replace(lay, pixels=np.full_like(lay.pixels, value))
    scene = validate_scene(Scene(views=5, appearance="printed"))
    views = simulate_views(flat, profile, scene, designs, _decisions(EVERY)).views
    assert np.all(np.isfinite(views)) and np.all(views >= 0)


def test_a_viewer_exactly_at_the_field_of_view_edge(print_case):
    profile, lay, designs = print_case
    d = 600.0
    edge_x = d * np.tan(np.radians(profile.fov_deg / 2))  # the print centre seen exactly at F/2
    scene = validate_scene(Scene(viewer_distance_mm=d, path_mm=(edge_x, edge_x), views=1, appearance="ideal"))
    views = simulate_views(lay, profile, scene, designs, _decisions({"lenses", "fov_overflow"})).views
    assert np.all(np.isfinite(views)) and np.all((views >= -1e-6) & (views <= 1 + 1e-6))


@pytest.mark.parametrize("indices", [(1.0001,), (2.5,)])
def test_extreme_refractive_indices_in_the_simulation(print_case, indices):
    profile, lay, designs = print_case
    scene = validate_scene(Scene(views=3, appearance="ideal", indices_rgb=indices * 3))
    views = simulate_views(lay, profile, scene, designs, _decisions({"lenses", "dispersion"})).views
    assert np.all(np.isfinite(views))


def test_hdr_values_above_one_stay_finite_in_the_simulation(print_case):
    from dataclasses import replace

    profile, lay, designs = print_case
    hdr = replace(lay, pixels=lay.pixels * 8.0, values="linear")
    scene = validate_scene(Scene(views=3, appearance="ideal"))
    views = simulate_views(hdr, profile, scene, designs, _decisions({"lenses", "fov_overflow", "baffles"})).views
    assert np.all(np.isfinite(views)) and views.max() > 1.0


def test_a_one_column_print_simulates(print_case):
    profile, _, _ = print_case
    grid = np.random.default_rng(6).random((4, 2, 1, 3))
    lay = distribute(grid, (1, 2), progress=False)
    from dataclasses import replace

    from lenticad.layout import Sampling

    lay = replace(
        lay, sampling=Sampling(1, 2, 4, 3, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.fov_deg)
    )
    views = simulate_views(
        lay, profile, validate_scene(Scene(views=2, appearance="ideal")), {}, _decisions(set())
    ).views
    assert views.shape == (2, 2, 1, 3) and np.all(np.isfinite(views))
