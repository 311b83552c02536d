"""cad/tiles: tile columns cut at element boundaries, each within the tray."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import make_layout

from lenticad.cad.tiles import plan_columns
from lenticad.exceptions import ManufacturingError


def _bounds(layout, r: int) -> set[int]:
    return set(np.concatenate(([0], np.cumsum(layout.scanline_widths(r)))).tolist())


def test_a_print_that_fits_the_tray_is_one_column():
    layout = make_layout([[5, 5, 10], [10, 5, 5]])
    cuts = plan_columns(layout, 0.5, 1.0, 100.0)
    assert cuts.tolist() == [[0, 20], [0, 20]]


def test_columns_cut_at_element_boundaries_and_fit_the_tray():
    rows = [[5, 2, 10, 1, 2, 5, 5, 10], [10, 10, 5, 5, 5, 5]]
    layout = make_layout(rows)
    pitch, margin, tray = 0.5, 0.5, 12.0  # 40 columns = 20 mm: two or more tiles
    cuts = plan_columns(layout, pitch, margin, tray)
    assert cuts.shape[1] >= 3 and np.all(cuts[:, 0] == 0) and np.all(cuts[:, -1] == 40)
    for r in range(len(rows)):
        assert set(cuts[r].tolist()) <= _bounds(layout, r)  # never through a lens
    widths = (cuts[:, 1:] - cuts[:, :-1]).max(axis=0) * pitch
    widths[0] += margin
    widths[-1] += margin
    assert np.all(widths <= tray + 1e-9)


def test_a_lens_wider_than_the_tray_is_refused():
    layout = make_layout([[20, 20]])
    with pytest.raises(ManufacturingError, match="tray"):
        plan_columns(layout, 0.5, 1.0, 8.0)
