"""solver/kernels: the dynamic program's pieces against brute force, and the regular baselines' sums."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.solver.kernels import _plain_dp, _regular_error, _window_sum


def _tilings(n: int, widths: tuple[int, ...]):
    """Every sequence of ``widths`` summing to ``n``."""
    if n == 0:
        yield ()
        return
    for w in widths:
        if w <= n:
            for rest in _tilings(n - w, widths):
                yield (w, *rest)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 9), st.integers(0, 2**31 - 1))
def test_the_plain_program_finds_the_cheapest_tiling(n, seed):
    widths = np.array([1, 2, 3], dtype=np.int64)
    obj = np.random.default_rng(seed).random((3, n))
    back = np.empty(n, dtype=np.int64)
    total = _plain_dp(obj, widths, np.ones(3, dtype=np.bool_), n, np.empty(n + 1), np.empty(n + 1, np.int64), back, 0.0)
    brute = min(
        sum(obj[w - 1, s] for w, s in zip(t, np.concatenate(([0], np.cumsum(t)[:-1])))) for t in _tilings(n, (1, 2, 3))
    )
    assert total == pytest.approx(brute, rel=1e-12)
    chosen = [int(widths[k]) for k in back[back >= 0][::-1]]  # right to left in back
    assert sum(chosen) == n and np.all(back[len(chosen) :] == -1)
    starts = np.concatenate(([0], np.cumsum(chosen)[:-1]))
    assert sum(obj[w - 1, s] for w, s in zip(chosen, starts)) == pytest.approx(total, rel=1e-12)


def test_the_plain_program_says_when_nothing_tiles():
    obj = np.zeros((1, 5))
    back = np.empty(5, dtype=np.int64)
    total = _plain_dp(obj, np.array([2]), np.ones(1, np.bool_), 5, np.empty(6), np.empty(6, np.int64), back, 0.0)
    assert total == np.inf and np.all(back == -1)


def test_a_regular_lenticular_is_its_lenses_then_bare_pixels():
    n = 11
    table = np.random.default_rng(1).random((2, n))  # rows: width 1, width 3
    widths = np.array([1, 3], dtype=np.int64)
    expect = table[1, 0] + table[1, 3] + table[1, 6] + table[0, 9] + table[0, 10]
    got = _regular_error(table, table, table, False, widths, 1, 0, 0.0)
    assert got == pytest.approx(expect, rel=1e-15)
    assert _regular_error(np.full((2, n), 1e-30), table, table, False, widths, 1, 0, 1e-20) == 0.0  # noise: 0


def test_the_window_sums_the_neighbouring_rows_clipped_at_the_edges():
    tables = np.arange(5 * 2 * 3, dtype=np.float64).reshape(5, 2, 3)
    out = np.empty((2, 3))
    for r, window in itertools.product(range(5), range(3)):
        _window_sum(tables, r, window, out)
        np.testing.assert_array_equal(out, tables[max(0, r - window) : r + window + 1].sum(axis=0))
