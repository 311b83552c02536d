"""solver/landing: a profile's lenses designed and their transfer matrices counted through the printed surface."""

from __future__ import annotations

import numpy as np

from lenticad.profiles import load_profile
from lenticad.solver.landing import profile_transfer


def test_every_lens_width_gets_its_transfer_and_bare_pixels_none():
    profile = load_profile()
    told = []
    out = profile_transfer(profile, [1, 2, 5], 15, progress=lambda done, total: told.append((done, total)))
    assert sorted(out) == [2, 5] and told == [(1, 2), (2, 2)]
    for w, t in out.items():
        assert t.periodic.shape == (15, w) and np.all(np.isfinite(t.periodic))
        assert np.all(t.periodic.sum(axis=1) <= 1 + 1e-12) and t.periodic.sum() > 0.5 * 15


def test_the_printed_surface_changes_what_lands():
    profile = load_profile()
    printed = profile_transfer(profile, [5], 15)[5].periodic
    designed = profile_transfer(profile, [5], 15, printed=False)[5].periodic
    assert not np.allclose(printed, designed)
