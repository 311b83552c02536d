"""cad/regions: the non-zero fill of contour loops, whichever manifold3d release is installed."""

from __future__ import annotations

import numpy as np

from lenticad.cad.regions import nonzero_section


def _square(x0: float, y0: float, size: float, ccw: bool = True) -> np.ndarray:
    loop = np.array([[x0, y0], [x0 + size, y0], [x0 + size, y0 + size], [x0, y0 + size]], dtype=np.float64)
    return loop if ccw else loop[::-1].copy()


def test_overlapping_outer_loops_fill_their_union():
    section = nonzero_section([_square(0, 0, 2), _square(1, 0, 2)])  # overlap 1 x 2: counted once
    assert abs(section.area() - 6.0) < 1e-9


def test_a_clockwise_loop_inside_is_a_hole():
    section = nonzero_section([_square(0, 0, 4), _square(1, 1, 1, ccw=False)])
    assert abs(section.area() - 15.0) < 1e-9
