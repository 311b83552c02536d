"""The atomic counter the one-pass solve deals scanlines with (lenticad.solver.scheduling)."""

from __future__ import annotations

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.solver.scheduling import fetch_add


@numba.njit(parallel=True, cache=False)
def _take_all(items, threads, taken):
    """Each of ``threads`` loops takes items from the shared counter ``taken`` (1,) until none are left;
    returns who took each item (-1: nobody) and how often each was taken."""
    owner = np.full(items, -1, dtype=np.int64)
    times = np.zeros(items, dtype=np.int64)
    for ch in numba.prange(threads):
        while True:
            i = fetch_add(taken, 0, 1)
            if i >= items:
                break
            owner[i] = ch
            times[i] += 1  # only the thread that took item i writes here
    return owner, times


@settings(max_examples=25, deadline=None)
@given(items=st.integers(0, 3000), threads=st.integers(1, 4))
def test_every_item_is_taken_exactly_once(items, threads):
    taken = np.zeros(1, dtype=np.int64)
    owner, times = _take_all(items, threads, taken)
    assert np.all(times == 1)
    assert np.all((owner >= 0) & (owner < threads))
    assert taken[0] == items + threads  # each loop's last, failed take counts too


@numba.njit(cache=False)
def _old_and_new(start, step):
    counter = np.array([start, 7], dtype=np.int64)
    old = fetch_add(counter, 0, step)
    return old, counter[0], counter[1]


def test_returns_the_old_value_and_adds():
    assert _old_and_new(5, 3) == (5, 8, 7)
    assert _old_and_new(-2, -4) == (-2, -6, 7)
