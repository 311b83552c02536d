"""The dynamic program is optimal, its error is the issue's error, and it is deterministic."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lenticad.exceptions import ParameterError
from lenticad.solver import distribute, distribute_scanline, layout_error, naive_distribute_scanline
from lenticad.solver.reference import lens_error


def compositions(n: int, widths: list[int]):
    """Every way to tile n columns with the widths (brute force)."""
    if n == 0:
        yield []
        return
    for w in widths:
        if w <= n:
            for rest in compositions(n - w, widths):
                yield [w] + rest


@st.composite
def epis(draw):
    U = draw(st.sampled_from([5, 7, 11]))  # prime: never a multiple of the widths, bins are fractional
    n = draw(st.integers(1, 10))
    C = draw(st.integers(1, 3))
    epi = draw(arrays(np.float64, (U, n, C), elements=st.floats(0, 1, allow_nan=False, width=64)))
    widths = draw(st.sets(st.integers(2, 6), min_size=1, max_size=4))
    return epi, sorted(widths | {1})


@pytest.mark.smoke
@settings(max_examples=120, deadline=None)
@given(epis())
def test_dp_equals_brute_force(case):
    epi, widths = case
    result = distribute_scanline(epi, widths)
    best = min(layout_error(epi, c) for c in compositions(epi.shape[1], widths))
    assert result.error == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert int(result.widths.sum()) == epi.shape[1]
    assert set(result.widths.tolist()) <= set(widths)
    # recomputing the returned layout's error from scratch gives .error
    assert layout_error(epi, result.widths) == pytest.approx(result.error, rel=1e-9, abs=1e-12)
    # pixels are the overlap-weighted bin means
    start = 0
    for w, px in zip(result.widths, result.pixels):
        np.testing.assert_allclose(px, lens_error(epi, start, int(w))[1], rtol=1e-12, atol=1e-12)
        start += int(w)


@settings(max_examples=40, deadline=None)
@given(epis())
def test_matches_plain_implementation_layout(case):
    epi, widths = case
    fast = distribute_scanline(epi, widths)
    plain_widths, plain_error = naive_distribute_scanline(epi, widths)
    assert fast.error == pytest.approx(plain_error, rel=1e-9, abs=1e-12)


def test_without_width_one_and_fractional_bins():
    rng = np.random.default_rng(1)
    epi = rng.random((7, 12, 3))
    widths = [2, 3, 5]
    result = distribute_scanline(epi, widths)
    best = min(layout_error(epi, c) for c in compositions(12, widths))
    assert result.error == pytest.approx(best, rel=1e-9)


def test_untileable_scanline_is_a_clear_error():
    with pytest.raises(ParameterError, match="cannot be tiled"):
        distribute_scanline(np.zeros((4, 7, 1)), [2, 4])


def test_bad_parameters():
    grid = np.zeros((3, 2, 6, 1))
    with pytest.raises(ParameterError, match="weight"):
        distribute(grid, [1, 2], weight=1.5, progress=False)
    with pytest.raises(ParameterError, match="window"):
        distribute(grid, [1, 2], window=-1, progress=False)
    with pytest.raises(ParameterError, match="widths"):
        distribute(grid, [0, 2], progress=False)
    with pytest.raises(ParameterError, match="shape"):
        distribute(np.zeros((3, 6, 1)), [1, 2], progress=False)
    bad = grid.copy()
    bad[1, 1, 2, 0] = np.nan
    with pytest.raises(ParameterError, match="scanline 1"):
        distribute(bad, [1, 2], progress=False)


def _grid(seed=0, U=9, rows=6, n=40, C=3):
    return np.random.default_rng(seed).random((U, rows, n, C))


def test_distribute_rows_match_scanline_solves():
    grid = _grid()
    layout = distribute(grid, [1, 2, 3, 5], progress=False, block_rows=4)
    for r in range(grid.shape[1]):
        line = distribute_scanline(grid[:, r], [1, 2, 3, 5])
        np.testing.assert_array_equal(layout.scanline_widths(r), line.widths)
        assert layout.row_error[r] == line.error
        assert layout.row_objective[r] == line.error


def test_regular_baselines_and_adaptive_never_worse():
    grid = _grid(seed=2, U=7, rows=4, n=23)
    layout = distribute(grid, [1, 2, 5, 10, 20], progress=False)
    assert set(layout.regular_error) == {2, 5, 10, 20}
    for w, err in layout.regular_error.items():
        manual = sum(layout_error(grid[:, r], [w] * (23 // w) + [1] * (23 % w)) for r in range(grid.shape[1]))
        assert err == pytest.approx(manual, rel=1e-9)
        assert layout.error <= err


def _brute_window(grid, widths, row, k):
    rows = range(max(0, row - k), min(grid.shape[1], row + k + 1))
    return min(sum(layout_error(grid[:, q], c) for q in rows) for c in compositions(grid.shape[2], widths))


def test_window_objective_is_optimal_over_neighbours():
    grid = _grid(seed=3, U=5, rows=5, n=8, C=1)
    widths = [1, 2, 3]
    layout = distribute(grid, widths, window=1, progress=False, block_rows=2)
    for r in range(5):
        assert layout.row_objective[r] == pytest.approx(_brute_window(grid, widths, r, 1), rel=1e-9)
        assert layout.row_error[r] == pytest.approx(layout_error(grid[:, r], layout.scanline_widths(r)), rel=1e-9)


def test_window_makes_neighbouring_scanlines_agree_more():
    rng = np.random.default_rng(4)
    base = rng.random((9, 1, 60, 1))
    grid = np.repeat(base, 12, axis=1) + 0.15 * rng.random((9, 12, 60, 1))

    def changes(layout):
        return sum(not np.array_equal(layout.scanline_widths(r), layout.scanline_widths(r + 1)) for r in range(11))

    plain = distribute(grid, [1, 2, 3, 5, 9], progress=False)
    smooth = distribute(grid, [1, 2, 3, 5, 9], window=2, progress=False)
    assert changes(smooth) <= changes(plain)
    assert smooth.error >= plain.error  # the window trades exact error for smoothness


def _weighted_lens_error(epi, s, w, a):
    x = epi[:, s : s + w]
    U = x.shape[0]
    e_spatial = float(((x - x.mean(axis=1, keepdims=True)) ** 2).sum())
    from lenticad.solver.reference import bin_overlaps

    o = bin_overlaps(U, w)  # (w, U)
    means = np.einsum("ju,uxc->jxc", o, x) / o.sum(axis=1)[:, None, None]
    e_angular = float(np.einsum("ju,juxc->", o, (x[None] - means[:, None]) ** 2))
    return a * e_spatial + (1 - a) * e_angular


@pytest.mark.parametrize("a", [0.0, 0.5, 1.0])
def test_weighted_error_is_optimal(a):
    rng = np.random.default_rng(5)
    epi = rng.random((7, 9, 2))
    widths = [1, 2, 3, 4]
    layout = distribute(epi[:, None], widths, weight=a, progress=False)

    def cost(c):
        total, s = 0.0, 0
        for w in c:
            total += _weighted_lens_error(epi, s, w, a)
            s += w
        return total

    assert layout.row_objective[0] == pytest.approx(min(cost(c) for c in compositions(9, widths)), rel=1e-9, abs=1e-12)
    assert layout.row_error[0] == pytest.approx(layout_error(epi, layout.scanline_widths(0)), rel=1e-9)


def test_weight_steers_lens_size():
    grid = _grid(seed=6, U=9, rows=4, n=60)
    spatial = distribute(grid, [1, 2, 3, 5, 9], weight=1.0, progress=False)
    angular = distribute(grid, [1, 2, 3, 5, 9], weight=0.0, progress=False)
    assert np.mean(spatial.widths) < np.mean(angular.widths)


def test_ties_pick_narrowest_deterministically():
    # a constant scanline: every layout has zero error; the narrowest element must win every tie
    result = distribute_scanline(np.full((5, 12, 3), 0.3), [1, 2, 3, 4])
    assert result.error == 0.0
    assert result.widths.tolist() == [1] * 12


@pytest.mark.smoke
@pytest.mark.parametrize("window", [0, 1])
def test_deterministic_across_runs_and_threads(window):
    # window 0 hands scanlines to whichever thread comes free first (an atomic counter): a different
    # thread, the same bits
    import numba

    grid = _grid(seed=7, rows=9, n=80)
    first = distribute(grid, [1, 2, 3, 5, 8], window=window, progress=False, block_rows=4)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = distribute(grid, [1, 2, 3, 5, 8], window=window, progress=False, block_rows=3)
    finally:
        numba.set_num_threads(before)
    again = distribute(grid, [1, 2, 3, 5, 8], window=window, progress=False, block_rows=4)
    for other in (single, again):
        np.testing.assert_array_equal(first.widths, other.widths)
        assert first.pixels.tobytes() == other.pixels.tobytes()
        assert first.row_error.tobytes() == other.row_error.tobytes()
        assert first.regular_error == other.regular_error


def test_progress_callback_reports_every_block():
    # with a window the scanlines are solved block by block, and the callback hears after each block
    seen = []
    grid = _grid(rows=5, n=10)
    distribute(grid, [1, 2], window=1, progress=lambda done, total: seen.append((done, total)), block_rows=2)
    assert seen == [(2, 5), (4, 5), (5, 5)]


def test_one_pass_solve_reports_progress_while_it_runs(monkeypatch):
    # without a window every scanline is one parallel call on a worker thread; this thread polls its counter
    from lenticad.solver import distribution

    monkeypatch.setattr(distribution, "PROGRESS_POLL_S", 0.001)
    rows = 96
    grid = np.random.default_rng(3).random((25, rows, 1916, 3), dtype=np.float32)
    seen = []
    threads_before = threading.active_count()
    distribute(grid, [1, 2, 3, 5, 8, 12, 25], progress=lambda done, total: seen.append((done, total)))
    assert threading.active_count() == threads_before  # the worker has finished
    done = [d for d, _ in seen]
    assert all(t == rows for _, t in seen)
    assert done == sorted(done) and done[-1] == rows
    assert any(0 < d < rows for d in done), done  # it moved while the solve ran


def test_an_error_in_the_progress_callback_stops_the_solve():
    # Ctrl-C lands in the main thread, which is polling: the solve stops after the scanlines in hand
    grid = np.random.default_rng(4).random((25, 64, 1916, 3), dtype=np.float32)
    threads_before = threading.active_count()

    def interrupt(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        distribute(grid, [1, 2, 3, 5, 8, 12, 25], progress=interrupt)
    assert threading.active_count() == threads_before


def test_the_python_api_writes_nothing_to_stdout(capsys):
    """``lenticad.optimize`` in a script: progress (where any) goes to stderr, never into the script's stdout."""
    from helpers import SAMPLES

    from lenticad import load_lightfield, load_profile, optimize

    optimize(load_lightfield(SAMPLES / "layered_planes"), load_profile(), width_mm=20.0)
    assert capsys.readouterr().out == ""
