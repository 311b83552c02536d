"""Ties and perfect matches (issue 24): layouts of equal error are settled by the README's rule (the narrowest last
element), not by the last bits of the sums, and a light field a print can show exactly is a perfect match."""

from __future__ import annotations

import numpy as np
import pytest

from lenticad.solver import distribute
from lenticad.solver.distribution import NOISE_PER_SAMPLE


def _exact_ties(rows: int = 6) -> np.ndarray:
    """(9, rows, 40, 3): ((s + u) % 2), where every layout of bare pixels and lenses ties in exact arithmetic."""
    u = np.arange(9)[:, None, None, None]
    s = np.arange(40)[None, None, :, None]
    return ((s + u) % 2 + np.zeros((9, rows, 40, 3))).astype(np.float64)


@pytest.mark.parametrize("error_model", ["pinhole", "optics"])
def test_exact_ties_follow_the_narrowest_rule_on_every_scanline(error_model):
    grid = _exact_ties()
    lay = distribute(grid, (1, 2, 3, 5, 9), progress=False, error_model=error_model)
    rows = {tuple(int(w) for w in lay.scanline_widths(r)) for r in range(lay.rows)}
    assert len(rows) == 1  # the same choice on every identical scanline, whatever the rounding of each
    if error_model == "pinhole":
        assert rows == {(1,) * 40}  # every layout ties: the narrowest last element, all the way


def test_near_ties_are_not_ties():
    """A real difference, however small against the scanline (1e-9 of it), still decides."""
    grid = _exact_ties(rows=1)
    grid[:, 0, 0:3, :] += 1e-4 * np.linspace(-1, 1, 9)[:, None, None]  # a 3-px lens now does better there
    lay = distribute(grid, (1, 3), progress=False)
    assert tuple(int(w) for w in lay.scanline_widths(0))[:1] == (3,)


@pytest.mark.parametrize("error_model", ["pinhole", "optics"])
def test_a_constant_light_field_is_a_perfect_match_without_lenses(error_model):
    grid = np.full((9, 3, 40, 3), 0.37)
    lay = distribute(grid, (1, 2, 3, 5, 9), progress=False, error_model=error_model)
    assert np.all(lay.widths == 1)  # no lens placed on a blank area by rounding noise
    assert lay.error == 0.0 and np.all(lay.row_error == 0.0)
    np.testing.assert_allclose(lay.pixels, 0.37, atol=1e-12)
    assert NOISE_PER_SAMPLE * 9 * 40 * 3 < 1e-15  # the floor is far below any visible error (200 dB)
