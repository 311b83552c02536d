"""solver/warmup: the kernels compiled up front on a made-up problem, and the check of whether they are cached."""

from __future__ import annotations

import numpy as np

from lenticad.profiles import load_profile
from lenticad.solver.warmup import kernels_cached, synthetic_transfer, tiny_layout, warm_up, warm_up_scoring


def test_the_tiny_layout_uses_the_profiles_narrowest_lenses():
    profile = load_profile()
    layout, grid = tiny_layout(profile)
    lens = sorted(w for w in profile.candidate_widths_px if w > 1)[:2]
    assert set(np.unique(layout.widths)) == {1, *lens}
    assert grid.shape == (max(lens), 2, layout.sampling.columns, 3)


def test_after_warming_up_the_kernels_are_cached():
    profile = load_profile()
    grid = np.random.default_rng(0).random((5, 2, 12, 3))
    warm_up(grid, [1, 2, 3], error_model="optics", transfer=synthetic_transfer([2, 3], 5))
    warm_up(grid, [1, 2, 3])
    warm_up_scoring(profile)
    assert kernels_cached() is True


def test_synthetic_transfer_has_the_right_shapes():
    t = synthetic_transfer([2, 4], 6)
    assert sorted(t) == [2, 4] and t[4].periodic.shape == (6, 4) and t[4].left.shape == (6, 4)
