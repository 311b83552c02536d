"""Every light field in ../shared/lightfields loads and solves; the adaptive layout beats every regular one.

These tests skip with a message when ../shared is absent (as on a user's machine).
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import sample_folders, shared_lightfields

from lenticad import load_lightfield, load_profile, optimize

SHARED = shared_lightfields()


def check(folder):
    lf = load_lightfield(folder)
    assert lf.num_views >= 2 and np.all(np.isfinite(lf.views))
    profile = load_profile()
    layout, grid = optimize(lf, profile, progress=False)
    s = layout.sampling
    assert grid.shape == (s.angular_samples, s.rows, s.columns, s.channels)
    assert s.angular_samples == min(max(profile.candidate_widths_px), lf.num_views)
    assert np.all(np.isfinite(layout.row_error)) and np.all(layout.row_error >= 0)
    # regular widths are all candidates (the profile's, with no-lens pixels), so the optimum wins
    assert set(layout.regular_error) <= set(layout.candidate_widths) | {2, 5, 10, 20}
    assert layout.error <= min(layout.regular_error.values())
    return layout


@pytest.mark.parametrize("folder", sample_folders(), ids=lambda p: p.name)
def test_samples_beat_regular(folder):
    check(folder)


@pytest.mark.parametrize("name", [p.name for p in SHARED] or ["none"])
def test_shared_lightfields(shared_dir, name):
    if name == "none":
        pytest.skip("no light fields in ../shared/lightfields")
    check(shared_dir / name)
