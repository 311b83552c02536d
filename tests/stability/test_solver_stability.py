"""Hard cases of the solver stay numerically stable (issue 2 acceptance)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lenticad.solver import distribute, distribute_scanline
from lenticad.solver.distribution import width_tables
from lenticad.solver.errors import centre_scanline, energy_prefix, exact_error_table, weighted_error_table

WIDTHS = [1, 2, 3, 5, 8, 13]


def textured(seed, U=11, rows=3, n=120, C=3, amplitude=1.0):
    return amplitude * np.random.default_rng(seed).random((U, rows, n, C))


def test_angularly_constant_light_field_picks_narrowest_with_tiny_error():
    base = textured(0, U=1)
    grid = np.repeat(base, 11, axis=0)  # every view identical: a wall on the display plane
    layout = distribute(grid, WIDTHS, progress=False)
    energy = float(np.sum((grid - grid.mean()) ** 2))
    assert layout.error <= 1e-9 * energy
    assert set(layout.widths.tolist()) == {1}


def test_constant_light_field_has_exactly_zero_error():
    grid = np.full((7, 4, 50, 3), 0.1)  # 0.1 is not exactly representable: the centring must still be exact
    layout = distribute(grid, WIDTHS, progress=False)
    assert layout.error == 0.0
    assert all(v == 0.0 for v in layout.regular_error.values())
    assert np.all(layout.pixels == 0.1)


@pytest.mark.parametrize("transform", ["scale_1e4", "offset_1e3"])
def test_hdr_scale_and_large_offset_give_same_layout(transform):
    grid = textured(1)
    if transform == "scale_1e4":
        other = grid * 1e4  # HDR values up to 1e4
    else:
        grid = 1e-2 * grid  # small texture ...
        other = grid + 1e3  # ... under a large offset
    a = distribute(grid, WIDTHS, progress=False)
    b = distribute(other, WIDTHS, progress=False)
    np.testing.assert_array_equal(a.widths, b.widths)
    scale = 1e8 if transform == "scale_1e4" else 1.0
    np.testing.assert_allclose(b.row_error, a.row_error * scale, rtol=1e-6)


def test_float32_and_float64_give_same_layout():
    g32 = textured(2).astype(np.float32)
    a = distribute(g32, WIDTHS, progress=False)
    b = distribute(g32.astype(np.float64), WIDTHS, progress=False)
    np.testing.assert_array_equal(a.widths, b.widths)
    assert a.pixels.tobytes() == b.pixels.tobytes()
    # data rounded to float32 keeps the layout of the float64 original
    g64 = textured(3)
    c = distribute(g64, WIDTHS, progress=False)
    d = distribute(g64.astype(np.float32), WIDTHS, progress=False)
    np.testing.assert_array_equal(c.widths, d.widths)


def _tables_of(epi, widths, weight=None):
    (w, wp, bp, bu, bw), _, _, _ = width_tables(tuple(widths), (), epi.shape[0])
    U, n, C = epi.shape
    grid = epi[:, None]
    xc = np.empty((C, U, n))
    ref = np.empty(C)
    pe = np.empty(n + 1)
    centre_scanline(grid, 0, xc, ref)
    energy_prefix(xc, pe)
    out = np.empty((w.size, n))
    if weight is None:
        exact_error_table(xc, w, wp, bp, bu, bw, pe, out)
    else:
        weighted_error_table(
            xc, w, wp, bp, bu, bw, pe, weight, out, np.empty((C, U, n + 1)), np.empty(n), np.empty(n + 1)
        )
    return w, out


@settings(max_examples=80, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(2, 9), st.integers(1, 30), st.integers(1, 3)),
        elements=st.one_of(st.just(0.0), st.just(1e4), st.floats(0, 1e4, width=64)),
    ),
    st.sampled_from([None, 0.0, 0.5, 1.0]),
)
def test_errors_never_negative_or_nan(epi, weight):
    widths, table = _tables_of(epi, [1, 2, 3, 7], weight)
    n = epi.shape[1]
    for k, w in enumerate(widths):
        valid = table[k, : max(0, n - w + 1)]
        assert np.all(np.isfinite(valid)) and np.all(valid >= 0.0)
        assert np.all(np.isinf(table[k, n - w + 1 :]))


def test_20000_column_scanline():
    rng = np.random.default_rng(8)
    epi = rng.random((25, 20000, 3))
    result = distribute_scanline(epi, [1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 18, 20, 25])
    assert int(result.widths.sum()) == 20000
    assert np.isfinite(result.error) and result.error > 0
    # the long prefix sums must not drift: recompute a few lenses from scratch
    from lenticad.solver.reference import lens_error

    starts = np.concatenate(([0], np.cumsum(result.widths)[:-1]))
    for i in np.linspace(0, len(starts) - 1, 7).astype(int):
        err, means = lens_error(epi, int(starts[i]), int(result.widths[i]))
        np.testing.assert_allclose(result.pixels[i], means, rtol=1e-10, atol=1e-12)
