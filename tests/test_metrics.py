"""lenticad.metrics.psnr_db, against its definition."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from lenticad.metrics import psnr_db


def test_psnr_of_known_errors():
    assert psnr_db(0.0) == math.inf  # a perfect reproduction
    assert psnr_db(1e-2) == 20.0 and psnr_db(1e-3) == 30.0
    assert abs(psnr_db(255.0**2 * 1e-2, peak=255.0) - 20.0) < 1e-12  # the peak scales the error


@given(st.floats(1e-12, 1.0), st.floats(1.0001, 100.0))
def test_psnr_falls_by_10_db_per_tenfold_error(mse, factor):
    assert psnr_db(mse) > psnr_db(mse * factor)
    assert abs(psnr_db(mse) - psnr_db(mse * 10) - 10.0) < 1e-9
