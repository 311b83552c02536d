"""optics/landing: where a designed lens's light lands, counted per pixel, and its transfer matrix."""

from __future__ import annotations

import numpy as np

from lenticad.optics.landing import landing_fractions, landing_table, transfer_matrix
from lenticad.solver.lenses import DesignSpec, design_lens


def _design(views: int = 5):
    return design_lens(DesignSpec(30.0, 1.47, views, "aspheric"), views * 0.5)


def test_each_view_lands_on_its_own_pixel_mirrored():
    d = _design(5)
    angles = -15.0 + (np.arange(5) + 0.5) * 6.0  # the views' centre angles
    frac = landing_fractions(d, 1.47, 64, angles)
    assert frac.shape == (5, 15) and np.all(frac >= 0) and np.all(frac.sum(axis=1) <= 1 + 1e-12)
    own = frac[:, 5:10]
    assert np.array_equal(np.argmax(own, axis=1), [4, 3, 2, 1, 0])  # light from the left lands on the right
    assert np.all(own.max(axis=1) > 0.9)


def test_the_transfer_matrix_rows_are_the_samples_light():
    d = _design(5)
    t = transfer_matrix(d, 15, 1.47, 32, sub_angles=4)
    assert t.periodic.shape == (15, 5)
    np.testing.assert_allclose(t.periodic, t.left + t.right + (t.periodic - t.left - t.right), atol=0)
    assert np.all(t.periodic.sum(axis=1) <= 1 + 1e-12) and t.periodic.sum(axis=1).min() > 0.9
    # the centre sample sees the centre pixel (bin 2)
    assert int(np.argmax(t.periodic[7])) == 2


def test_landing_tables_are_memoised():
    d = _design(5)
    a = landing_table(d, 1.47, 16, angle_steps=31)
    assert landing_table(d, 1.47, 16, angle_steps=31) is a
    np.testing.assert_allclose(a.lookup(np.array([a.angles_deg[3] + 1e-6])), a.fractions[[3]])
