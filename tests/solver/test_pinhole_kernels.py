"""The pinhole kernels' faster forms (side-by-side prefix chains summed in place, a vectorised nearest-value
search, channel sums side by side, pixels from the grid or from its centred copy) give the bits of the plain
serial forms they replaced, for any channel count."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.solver.errors import (
    angular_bins,
    centre_scanline,
    centre_with_energy,
    centred_lens_pixels,
    column_prefix,
    energy_prefix,
    exact_error_table,
    lens_pixels,
)


@numba.njit(cache=False)
def serial_centre(grid, row, xc, ref):
    U, _, n, C = grid.shape
    mean = np.zeros(C)
    for u in range(U):
        for col in range(n):
            for c in range(C):
                v = np.float64(grid[u, row, col, c])
                xc[c, u, col] = v
                mean[c] += v
    for c in range(C):
        mean[c] /= U * n
        best = xc[c, 0, 0]
        gap = abs(best - mean[c])
        for u in range(U):
            for col in range(n):
                g = abs(xc[c, u, col] - mean[c])
                if g < gap:
                    gap = g
                    best = xc[c, u, col]
        ref[c] = best
        for u in range(U):
            for col in range(n):
                xc[c, u, col] -= best


@numba.njit(cache=False)
def serial_table(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, out):
    C, U, n = xc.shape
    inv_u = 1.0 / U
    prefix = np.empty(n + 1)
    acc = np.empty(n)
    for k in range(widths.shape[0]):
        w = widths[k]
        for s in range(n):
            out[k, s] = pe[s + w] - pe[s] if s + w <= n else np.inf
        if w > n:
            continue
        for b in range(width_ptr[k], width_ptr[k + 1]):
            for c in range(C):
                for col in range(n):
                    acc[col] = bin_wt[bin_ptr[b]] * xc[c, bin_u[bin_ptr[b]], col]
                for e in range(bin_ptr[b] + 1, bin_ptr[b + 1]):
                    for col in range(n):
                        acc[col] += bin_wt[e] * xc[c, bin_u[e], col]
                prefix[0] = 0.0
                run = 0.0
                for col in range(n):
                    run += acc[col]
                    prefix[col + 1] = run
                for s in range(n - w + 1):
                    d = prefix[s + w] - prefix[s]
                    out[k, s] -= d * d * inv_u
        for s in range(n - w + 1):
            if out[k, s] < 0.0:
                out[k, s] = 0.0
            if w == 1 and U == 1:
                out[k, s] = 0.0


@numba.njit(cache=False)
def serial_column_prefix(xc, pu):
    C, U, n = xc.shape
    for c in range(C):
        for u in range(U):
            run = 0.0
            pu[c, u, 0] = 0.0
            for col in range(n):
                run += xc[c, u, col]
                pu[c, u, col + 1] = run


@numba.njit(cache=False)
def serial_pixels(xc, ref, start, w, bin_start, bin_ptr, bin_u, bin_wt, out):
    C, U, n = xc.shape
    for j in range(w):
        b = bin_start + j
        for c in range(C):
            total = 0.0
            for col in range(start, start + w):
                for e in range(bin_ptr[b], bin_ptr[b + 1]):
                    total += bin_wt[e] * xc[c, bin_u[e], col]
            out[start + j, c] = total * (1.0 / U) + ref[c]


@settings(max_examples=40, deadline=None)
@given(
    U=st.integers(1, 26),
    n=st.integers(1, 40),
    C=st.integers(1, 4),
    widths=st.sets(st.integers(1, 12), min_size=1, max_size=5),
    seed=st.integers(0, 2**31 - 1),
    levels=st.sampled_from([0, 2, 5]),  # 0: continuous values; else few levels, so the nearest value ties
    float32=st.booleans(),
)
def test_pinhole_kernels_give_the_bits_of_the_serial_forms(U, n, C, widths, seed, levels, float32):
    rng = np.random.default_rng(seed)
    grid = rng.random((U, 2, n, C))
    if levels:
        grid = np.floor(grid * levels) / max(levels - 1, 1)
    grid = grid.astype(np.float32 if float32 else np.float64)
    W = np.asarray(sorted(widths), dtype=np.int64)
    width_ptr, bin_ptr, bin_u, bin_wt = angular_bins(U, W)
    xa, xb = np.empty((C, U, n)), np.empty((C, U, n))
    ra, rb = np.empty(C), np.empty(C)
    assert centre_scanline(grid, 1, xa, ra)
    serial_centre(grid, 1, xb, rb)
    assert np.array_equal(ra, rb) and np.array_equal(xa, xb)
    pe = np.empty(n + 1)
    energy_prefix(xa, pe)
    xe, re_, pe2 = np.empty((C, U, n)), np.empty(C), np.full(n + 1, np.nan)
    assert centre_with_energy(grid, 1, xe, re_, pe2)  # centring and energy in one pass: the same bits
    assert np.array_equal(xe, xa) and np.array_equal(re_, ra) and np.array_equal(pe2, pe)
    pua, pub = np.empty((C, U, n + 1)), np.empty((C, U, n + 1))
    column_prefix(xa, pua)  # eight rows side by side, the rest one by one
    serial_column_prefix(xa, pub)
    assert np.array_equal(pua, pub)
    ta, tb = np.empty((W.size, n)), np.empty((W.size, n))
    exact_error_table(xa, W, width_ptr, bin_ptr, bin_u, bin_wt, pe, ta)
    serial_table(xa, W, width_ptr, bin_ptr, bin_u, bin_wt, pe, tb)
    assert np.array_equal(ta, tb)
    for k, w in enumerate(W):
        if w > n:
            continue
        pa, pb = np.zeros((n, C)), np.zeros((n, C))
        start = int(rng.integers(0, n - w + 1))
        lens_pixels(grid, 1, ra, start, int(w), width_ptr[k], bin_ptr, bin_u, bin_wt, pa)
        serial_pixels(xa, ra, start, int(w), width_ptr[k], bin_ptr, bin_u, bin_wt, pb)
        assert np.array_equal(pa, pb)
        pc = np.zeros((n, C))  # from the centred copy (the one-pass solve without a window)
        centred_lens_pixels(xa, ra, start, int(w), width_ptr[k], bin_ptr, bin_u, bin_wt, pc)
        assert np.array_equal(pc, pb)


def test_grids_read_in_place_or_copied_by_block_solve_alike():
    # a C-contiguous grid is read in place, any other is copied block by block; the work buffer is
    # reused across blocks (and the kernel allocates its own when handed a short one)
    from lenticad.solver import distribute
    from lenticad.solver.distribution import BlockBuffers, block_work_size, run_block, width_tables

    rng = np.random.default_rng(3)
    grid = rng.random((6, 7, 30, 3))
    for kw in ({}, {"window": 1, "weight": 0.4}, {"error_model": "optics"}):
        a = distribute(grid, (1, 2, 3, 5), progress=False, block_rows=3, **kw)
        b = distribute(np.asfortranarray(grid), (1, 2, 3, 5), progress=False, block_rows=3, **kw)
        for x, y in ((a.widths, b.widths), (a.pixels, b.pixels), (a.row_error, b.row_error)):
            assert np.array_equal(x, y)
    tables, dp_mask, regular_k, one_k = width_tables((1, 2, 3, 5), (2, 3, 5), 6)
    full = block_work_size(7, 0, len(tables[0]), grid.shape, False, None)
    ws = (tables, dp_mask, regular_k, one_k)
    r1 = run_block(grid, (0, 7), 0, ws, None, None, BlockBuffers(np.empty(full)))
    r2 = run_block(grid, (0, 7), 0, ws, None, None, BlockBuffers(np.empty(3)))
    assert np.array_equal(r1.pixels, r2.pixels) and np.array_equal(r1.objective, r2.objective)


@pytest.mark.slow
def test_one_pass_and_two_phase_solves_give_the_same_bits():
    # without a window every scanline is solved in one pass (solve_rows); the windowed kernel (solve_block)
    # run with a zero window must give the same bits: both paths share the tables, program and pixel kernels
    from lenticad.solver.distribution import regular_widths, run_block, transfer_tables, width_tables
    from lenticad.solver.landing import LensTransfer

    rng = np.random.default_rng(11)
    U, rows, n = 6, 5, 31
    grid = rng.random((U, rows, n, 3)).astype(np.float32)
    cand = (1, 2, 3, 5)
    tables, dp_mask, regular_k, one_k = width_tables(cand, regular_widths(cand, n), U)
    spill = {}
    for w in tables[0]:
        own = rng.random((U, int(w)))
        own /= own.sum(axis=1, keepdims=True) * 1.05
        left, right = np.zeros_like(own), np.zeros_like(own)
        left[-1], right[0] = 0.02, 0.03
        spill[int(w)] = LensTransfer(own + left + right, left, right)
    optics = transfer_tables(tables[0], U, "optics", spill)
    assert int(optics.steps[0]) == 1  # the light that reaches a neighbour: the step costs are charged
    cases = [(None, None), (0.4, None), (None, optics)]
    for weight, tt in cases:
        ws = (tables, dp_mask, regular_k, one_k)
        a = run_block(grid, (0, rows), 0, ws, weight, tt)
        b = run_block(grid, (0, rows), 0, ws, weight, tt, two_phase=True)
        assert all(np.array_equal(x, y) for x, y in zip(a.widths, b.widths, strict=True))
        for x, y in ((a.objective, b.objective), (a.exact_error, b.exact_error)):
            assert np.array_equal(x, y)
        assert np.array_equal(a.regular_error, b.regular_error) and np.array_equal(a.pixels, b.pixels)
