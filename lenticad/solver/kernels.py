"""The compiled kernels of the dynamic program (paper Algorithm 1), one scanline or a block of them at a time.

For one scanline of ``n`` columns and candidate widths ``L`` the program fills

    cost[0] = 0,   cost[e] = min_{w in L, w <= e}  cost[e - w] + err(e - w, w)

left to right (O(|L| n) time and space) and backtracks from ``cost[n]``. Ties are broken
deterministically: among equal costs the *narrowest* last element wins, at every prefix, so the
chosen layout is the same on every run and thread count. With the optics model's step costs the last
element's width is the program's state (:func:`_dp_with_steps`).

Two kernels solve many scanlines: :func:`solve_rows` (no window: each thread takes the next scanline from an
atomic counter, :mod:`lenticad.solver.scheduling`, and solves it in one pass while its centred copy is in that
core's cache) and :func:`solve_block` (a window: a block's error tables, then each target's program over its
window's sum). Both share the per-scanline phase after the tables, :func:`_finish_scanline`. The API around
them (validation, progress, the regular baselines) is :mod:`lenticad.solver.distribution`.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numba
import numpy as np
from numba import prange

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)
from .errors import (
    CHAINS,
    centre_with_energy,
    centred_lens_pixels,
    lens_pixels,
    table_with_scratch,
    weighted_error_table,
)
from .optics_model import optics_error_table, optics_lens_pixels, scratch_size
from .scheduling import fetch_add

#: Two layouts whose objectives differ by less than this part of the scanline's all-bare-pixel objective (plus
#: :data:`NOISE_PER_SAMPLE` per sample) are a tie: the difference is the sums' rounding, and the README's rule
#: (the narrowest last element) decides, not the last bit.
TIE_RELATIVE = 1e-12
#: A squared error per sample below this (200 dB) is the arithmetic's noise, never a reason to prefer a layout.
NOISE_PER_SAMPLE = 1e-20


class BlockOutputs(NamedTuple):
    """What the solve kernels write per target scanline ``t`` of a block (``finite``: per block row).

    ``elem_w`` (t, n) int32 the chosen widths left to right, ``elem_count`` (t,) how many, ``objective`` (t,) the
    DP's total, ``exact_error`` (t,) the layout's own error, ``regular_error`` (t, R) the regular baselines',
    ``pixels`` (t, n, C) the pixel values, ``finite`` (rows,) bool whether each block row's tables are finite.
    """

    elem_w: np.ndarray
    elem_count: np.ndarray
    objective: np.ndarray
    exact_error: np.ndarray
    regular_error: np.ndarray
    pixels: np.ndarray
    finite: np.ndarray


class DpScratch(NamedTuple):
    """One scanline's dynamic-program scratch: ``cost`` (n+1,), ``choice`` (n+1,) int64, ``back`` (n,) int64 (the
    chosen width indices, right to left) and, with step costs, ``sbest``/``sback`` (n+1, K) and ``stop`` (n+1, 4K)."""

    cost: np.ndarray
    choice: np.ndarray
    back: np.ndarray
    sbest: np.ndarray
    sback: np.ndarray
    stop: np.ndarray


class RowScratch(NamedTuple):
    """Per-thread scratch of the one-pass solve (leading axis: the thread's chunk), made once per solve by
    :func:`rows_scratch`: the scanline's centred copy ``xc`` (T, C, U, n), its reference ``ref`` (T, C), the error
    tables' prefix sums (``pre``, ``pe``, ``pu``, ``acc``, ``pg``), the pixel solve's ``xbar``, ``pv``, ``gv``, the
    tables ``exact``, ``wtab`` (weighted), ``ltab``/``rtab`` (step costs) and the DP's scratch ``dp``."""

    xc: np.ndarray
    ref: np.ndarray
    pre: np.ndarray
    pe: np.ndarray
    pu: np.ndarray
    acc: np.ndarray
    pg: np.ndarray
    xbar: np.ndarray
    pv: np.ndarray
    gv: np.ndarray
    exact: np.ndarray
    wtab: np.ndarray
    ltab: np.ndarray
    rtab: np.ndarray
    dp: DpScratch


@numba.njit(cache=True, nogil=True)
def _dp_with_steps(obj, lt, rt, widths, dp_mask, n, best, bk, back, top, tol):  # pragma: no cover - compiled
    """The DP with the last element's width as state: a step between elements of different widths (and
    each print edge) adds a right step cost of the element before it and a left one of the element after it.

    ``lt`` / ``rt`` (2K, n): rows ``k`` are the costs beside a wider (deeper) neighbour, rows ``K + k`` beside a
    narrower (shallower) one (:func:`~lenticad.solver.optics_model.optics_error_table`; ``widths`` ascending, so
    a wider lens sits deeper); the print's edges read rows ``k``. So each step is charged for the pair of widths it
    joins, exactly.

    ``best`` (n+1, K), ``bk`` (n+1, K) int64 and ``top`` (n+1, 4K) scratch; ``back`` (n,) receives the
    width indices right to left, ``-1`` after the last. Returns the minimum total (inf when untileable).
    Ties (totals within ``tol`` of each other) go to the element before of the same width, then to the narrowest
    other width. For each end
    ``e`` the cheapest step out of an element ending there is kept per width for the narrower elements (a prefix
    minimum, ``top[e, :K]``, its width index at ``[e, K:2K]``) and for the wider ones (a suffix minimum,
    ``[e, 2K:3K]`` and ``[e, 3K:]``), so a state costs O(1) instead of O(K): O(K n) in all.
    """
    K = widths.shape[0]
    for e in range(n + 1):
        for k in range(K):
            best[e, k] = np.inf
            bk[e, k] = -2
    for e in range(1, n + 1):
        for k in range(K):
            if not dp_mask[k]:
                continue
            w = widths[k]
            if w > e:
                continue
            e0 = e - w
            if e0 == 0:
                c = obj[k, 0] + lt[k, 0]
                arg = -1
            else:
                c = best[e0, k]  # same width before: no step
                arg = k
                # the cheapest narrower element ending at e0 (this lens is the deeper one: it pays its plain left
                # cost, the narrower one its crossing right cost), then the cheapest wider one (the other way)
                if k > 0:
                    alt_k = int(top[e0, K + k - 1])
                    if alt_k >= 0:
                        v = top[e0, k - 1] + lt[K + k, e0]
                        if v < c - tol:
                            c = v
                            arg = alt_k
                if k < K - 1:
                    alt_k = int(top[e0, 3 * K + k + 1])
                    if alt_k >= 0:
                        v = top[e0, 2 * K + k + 1] + lt[k, e0]
                        if v < c - tol:
                            c = v
                            arg = alt_k
                c += obj[k, e0]
            if c < best[e, k]:
                best[e, k] = c
                bk[e, k] = arg
        _step_minima(best, rt, widths, e, n, top, tol)
    return _backtrack_steps(best, bk, rt, widths, n, back, tol)


@numba.njit(cache=True, nogil=True, inline="always")
def _step_minima(best, rt, widths, e, n, top, tol):  # pragma: no cover - compiled
    """:func:`_dp_with_steps`' ``top[e]``: what a step after an element ending at ``e`` costs at best, over the
    widths up to each ``k`` (their crossing right cost: the next element is wider) and from each ``k`` up (their
    plain right cost), with the width index of each minimum."""
    K = widths.shape[0]
    v1 = np.inf
    i1 = -1
    for k2 in range(K):
        if e < n and best[e, k2] < np.inf:
            q = best[e, k2] + rt[k2, e - widths[k2]]
            if q < v1 - tol:
                v1, i1 = q, k2
        top[e, k2] = v1
        top[e, K + k2] = i1
    v1 = np.inf
    i1 = -1
    for k2 in range(K - 1, -1, -1):
        if e < n and best[e, k2] < np.inf:
            q = best[e, k2] + rt[K + k2, e - widths[k2]]
            if q <= v1 + tol:  # the narrowest of equals
                v1, i1 = q, k2
        top[e, 2 * K + k2] = v1
        top[e, 3 * K + k2] = i1


@numba.njit(cache=True, nogil=True, inline="always")
def _backtrack_steps(best, bk, rt, widths, n, back, tol):  # pragma: no cover - compiled
    """:func:`_dp_with_steps`' end: the cheapest last element (with its right step cost at the print's edge) and
    the width indices right to left into ``back`` (``-1`` after the last); returns the total (inf: untileable)."""
    K = widths.shape[0]
    final = np.inf
    kf = -1
    for k in range(K):
        if best[n, k] < np.inf:
            v = best[n, k] + rt[k, n - widths[k]]
            if v < final - tol:
                final = v
                kf = k
    for i in range(n):
        back[i] = -1
    if kf < 0:
        return final
    e = n
    k = kf
    m = 0
    while e > 0:
        back[m] = k
        m += 1
        prev = bk[e, k]
        e -= widths[k]
        k = prev
    return final


@numba.njit(cache=True, nogil=True, inline="always")
def _scanline_tables(
    grid,
    row,
    xc,
    ref,
    pe,
    pu,
    pre,
    acc,
    pg,
    xbar,
    pv,
    gv,
    exact,
    wtab,
    ltab,
    rtab,
    widths,
    width_ptr,
    bin_ptr,
    bin_u,
    bin_wt,
    weighted,
    spatial_weight,
    steps,
    tt,
):  # pragma: no cover - compiled
    """Centre scanline ``row`` of ``grid`` into ``xc`` / ``ref`` and fill its error tables: ``exact`` (K, n), with
    ``weighted`` ``wtab``, with ``steps`` the optics model's step costs ``ltab`` / ``rtab``; ``pu`` receives the
    optics model's column prefix (also used by the weighted pinhole table). Returns whether the scanline is
    finite (its tables are garbage otherwise)."""
    finite = centre_with_energy(grid, row, xc, ref, pe)
    if not finite:
        return False
    if bin_ptr is None:  # the optics model: see solve_rows_on
        wout = wtab if weighted else exact  # the kernel writes these only when asked to
        lout = ltab if steps else exact
        rout = rtab if steps else exact
        optics_error_table(
            xc,
            ref,
            widths,
            tt,
            pe,
            pu,
            xbar,
            pv,
            gv,
            exact,
            weighted,
            spatial_weight,
            wout,
            lout,
            rout,
        )
        return True
    table_with_scratch(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, exact, pre)
    if weighted:
        weighted_error_table(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, spatial_weight, wtab, pu, acc, pg)
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _choose_lenses(
    obj,
    exact_r,
    lrow,
    rrow,
    lt,
    rt,
    steps,
    widths,
    dp_mask,
    regular_k,
    one_k,
    dp,
    t,
    objective,
    elem_count,
    elem_w,
    exact_error,
    regular_error,
    noise_floor,
):  # pragma: no cover - compiled
    """The dynamic program of one target scanline ``t`` over its objective ``obj`` (K, n) (step costs
    ``lt`` / ``rt`` with ``steps``), then its chosen widths, exact error (its own table ``exact_r`` and step
    costs ``lrow`` / ``rrow``) and regular baselines' errors into the block's outputs (:class:`BlockOutputs`'
    fields).

    ``dp.back`` (n,) receives the chosen width indices right to left. Returns their count (0 when no layout
    has a finite objective, which the caller reports). Scratch: ``dp`` (:class:`DpScratch`).

    Totals within ``tol = TIE_RELATIVE * (the all-bare-pixel objective) + noise_floor`` are equal (their
    difference is the last bits of the sums): the narrowest last element wins, as the README says.
    """
    back = dp.back
    K, n = obj.shape
    scale = 0.0
    for s in range(n):
        v = obj[one_k, s]
        if v < np.inf:
            scale += abs(v)
    tol = TIE_RELATIVE * scale + noise_floor
    if steps:
        final = _dp_with_steps(obj, lt, rt, widths, dp_mask, n, dp.sbest, dp.sback, back, dp.stop, tol)
    else:
        final = _plain_dp(obj, widths, dp_mask, n, dp.cost, dp.choice, back, tol)
    objective[t] = final
    if not final < np.inf:  # untileable or non-finite window neighbour: reported by the caller
        elem_count[t] = 0
        return 0
    m = 0
    while m < n and back[m] >= 0:
        m += 1
    elem_count[t] = m
    total = 0.0
    s = 0
    for i in range(m):
        k = back[m - 1 - i]
        w = widths[k]
        elem_w[t, i] = w
        total += exact_r[k, s]
        if steps:  # the backlight (and a deeper neighbour's black) at width steps, the backlight at the edges
            if i == 0:
                total += lrow[k, s]
            elif back[m - i] != k:
                total += lrow[k if back[m - i] > k else K + k, s]
            if i == m - 1:
                total += rrow[k, s]
            elif back[m - 2 - i] != k:
                total += rrow[k if back[m - 2 - i] > k else K + k, s]
        s += w
    exact_error[t] = total if total > noise_floor else 0.0  # below the arithmetic's noise: a perfect match
    for i in range(regular_k.shape[0]):
        regular_error[t, i] = _regular_error(exact_r, lrow, rrow, steps, widths, regular_k[i], one_k, noise_floor)
    return m


@numba.njit(cache=True, nogil=True, inline="always")
def _plain_dp(obj, widths, dp_mask, n, cost, choice, back, tol):  # pragma: no cover - compiled
    """Paper Algorithm 1 over the objective ``obj`` (K, n): the minimum total (inf: untileable), and the chosen
    width indices right to left into ``back`` (n,) with ``-1`` after the last; ``cost``, ``choice`` (n+1,)
    scratch. Totals within ``tol`` are equal: the narrowest last element wins."""
    K = widths.shape[0]
    cost[0] = 0.0
    for e in range(1, n + 1):
        best = np.inf
        arg = -1
        for k in range(K):
            if not dp_mask[k]:
                continue
            w = widths[k]
            if w <= e:
                c = cost[e - w] + obj[k, e - w]
                if c < best - tol:
                    best = c
                    arg = k
        cost[e] = best
        choice[e] = arg
    for i in range(n):
        back[i] = -1
    if not cost[n] < np.inf:
        return cost[n]
    m = 0  # backtrack right to left
    e = n
    while e > 0:
        k = choice[e]
        back[m] = k
        m += 1
        e -= widths[k]
    return cost[n]


@numba.njit(cache=True, nogil=True, inline="always")
def _regular_error(exact_r, lrow, rrow, steps, widths, k, one_k, noise_floor):  # pragma: no cover - compiled
    """The error of the regular lenticular of width index ``k`` from the left edge (bare pixels after its last
    lens) from the scanline's table ``exact_r`` (K, n) and, with ``steps``, its step costs ``lrow`` / ``rrow``."""
    K, n = exact_r.shape
    w = widths[k]
    acc = 0.0
    s = 0
    while s + w <= n:
        acc += exact_r[k, s]
        if steps:
            if s == 0:
                acc += lrow[k, s]
            if s + 2 * w > n:  # the last lens: the print's edge, or bare pixels (shallower) beside it
                acc += rrow[k if s + w == n else K + k, s]
        s += w
    if steps and s < n:  # the bare pixels after the last lens: a deeper neighbour on their left
        acc += lrow[one_k, s]  # (s == 0, no lens fits: the print's edge, the same row)
        acc += rrow[one_k, n - 1]
    while s < n:
        acc += exact_r[one_k, s]
        s += 1
    return acc if acc > noise_floor else 0.0


@numba.njit(cache=True, nogil=True)
def _dp_scratch(n, K, steps):  # pragma: no cover - compiled
    """A fresh :class:`DpScratch` for one thread's scanlines of ``n`` pixels over ``K`` widths."""
    return DpScratch(
        np.empty(n + 1),
        np.empty(n + 1, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty((n + 1, K if steps else 0)),
        np.empty((n + 1, K if steps else 0), dtype=np.int64),
        np.empty((n + 1 if steps else 0, 4 * K)),
    )


@numba.njit(parallel=True, cache=True)
def solve_block(
    grid,
    row0,
    rows,
    widths,
    width_ptr,
    bin_ptr,
    bin_u,
    bin_wt,
    dp_mask,
    weighted,
    spatial_weight,
    window,
    target_lo,
    target_hi,
    regular_k,
    one_k,
    elem_w,
    elem_count,
    objective,
    exact_error,
    regular_error,
    pixels,
    finite,
    threads,
    tt,
    work,
):  # pragma: no cover - compiled
    """Solve the block of scanlines ``row0 .. row0+rows-1`` of ``grid`` (targets ``target_lo .. target_hi-1``
    of the block, the rest their window's halo) into the outputs (:class:`BlockOutputs`' fields, one argument
    each: arrays that reach a prange body inside a tuple lose their writes there, in numba's parfor lowering)."""
    optics = bin_ptr is None  # see solve_rows_on
    U, _, n, C = grid.shape
    K = widths.shape[0]
    max_w = 1
    for k in range(K):
        if widths[k] > max_w:
            max_w = widths[k]
    steps = optics and tt.steps[0] != 0
    targets = target_hi - target_lo
    exact, wtab, ltab, rtab, keep_pu, refs = _carve_tables(work, rows, targets, K, n, C, U, weighted, steps, optics)
    # Scanlines are dealt to a fixed number of chunks (row i goes to chunk i % chunks) and each
    # chunk allocates its scratch once: per-row allocation of megabyte buffers costs page faults
    # and serialises threads. Every row's arithmetic is independent of the chunking.
    chunks = max(1, min(rows, threads))
    for ch in prange(chunks):  # phase 1: error tables of every scanline in the block (targets and their halo)
        _block_tables_share(
            ch,
            chunks,
            grid,
            row0,
            target_lo,
            target_hi,
            exact,
            wtab,
            ltab,
            rtab,
            keep_pu,
            refs,
            finite,
            widths,
            width_ptr,
            bin_ptr,
            bin_u,
            bin_wt,
            weighted,
            spatial_weight,
            steps,
            tt,
            max_w,
        )
    chunks = max(1, min(targets, threads))
    for ch in prange(chunks):  # phase 2: dynamic program per target scanline, regular baselines, pixel values
        _block_targets_share(
            ch,
            chunks,
            grid,
            row0,
            target_lo,
            targets,
            window,
            exact,
            wtab,
            ltab,
            rtab,
            keep_pu,
            refs,
            widths,
            width_ptr,
            bin_ptr,
            bin_u,
            bin_wt,
            dp_mask,
            regular_k,
            one_k,
            weighted,
            steps,
            tt,
            max_w,
            elem_w,
            elem_count,
            objective,
            exact_error,
            regular_error,
            pixels,
            finite,
        )


class BlockTables(NamedTuple):
    """A windowed block's tables (:func:`_carve_tables`): ``exact`` (rows, K, n), ``wtab`` (weighted), the step
    costs ``ltab`` / ``rtab`` (rows, 2K, n; beside a deeper / a shallower neighbour), the optics model's column
    prefix of each target ``keep_pu`` (targets, C, U, n+1; phase 2 reads it again) and the centring values
    ``refs`` (rows, C)."""

    exact: np.ndarray
    wtab: np.ndarray
    ltab: np.ndarray
    rtab: np.ndarray
    keep_pu: np.ndarray
    refs: np.ndarray


@numba.njit(cache=True)
def _carve_tables(work, rows, targets, K, n, C, U, weighted, steps, optics):  # pragma: no cover - compiled
    """:class:`BlockTables` carved from ``work`` (a buffer kept across blocks costs no fresh pages, see
    :func:`block_work_size`), or from a fresh buffer where ``work`` is too short; a setting's unused tables are
    empty."""
    sizes = (
        rows * K * n,
        (rows if weighted else 0) * K * n,
        (rows if steps else 0) * 2 * K * n,
        (rows if steps else 0) * 2 * K * n,
        (targets if optics else 0) * C * U * (n + 1),
        rows * C,
    )
    need = 0
    for v in sizes:
        need += v
    buf = work if work.shape[0] >= need else np.empty(need)
    off = 0
    exact = buf[off : off + sizes[0]].reshape((rows, K, n))
    off += sizes[0]
    wtab = buf[off : off + sizes[1]].reshape((rows if weighted else 0, K, n))
    off += sizes[1]
    ltab = buf[off : off + sizes[2]].reshape((rows if steps else 0, 2 * K, n))
    off += sizes[2]
    rtab = buf[off : off + sizes[3]].reshape((rows if steps else 0, 2 * K, n))
    off += sizes[3]
    keep_pu = buf[off : off + sizes[4]].reshape((targets if optics else 0, C, U, n + 1))
    off += sizes[4]
    refs = buf[off : off + sizes[5]].reshape((rows, C))
    return BlockTables(exact, wtab, ltab, rtab, keep_pu, refs)


@numba.njit(cache=True, nogil=True)
def _block_tables_share(
    ch,
    chunks,
    grid,
    row0,
    target_lo,
    target_hi,
    exact,
    wtab,
    ltab,
    rtab,
    keep_pu,
    refs,
    finite,
    widths,
    width_ptr,
    bin_ptr,
    bin_u,
    bin_wt,
    weighted,
    spatial_weight,
    steps,
    tt,
    max_w,
):  # pragma: no cover - compiled
    """Phase 1 of :func:`solve_block` for chunk ``ch`` of ``chunks``: the error tables of block rows ``ch``,
    ``ch + chunks``, ... (:func:`_scanline_tables`) into the :class:`BlockTables` arrays, and whether each is
    finite into ``finite``."""
    optics = bin_ptr is None
    U, _, n, C = grid.shape
    xc = np.empty((C, U, n))  # the scanline's centred copy, hot in this core's cache for its tables
    pre = np.empty((CHAINS, n + 1))
    pe = np.empty(n + 1)
    pu_halo = np.empty((C, U, n + 1) if (weighted or optics) else (0, 0, 0))
    acc = np.empty(n)
    pg = np.empty(n + 1)
    xbar = np.empty((C, U))
    pv = np.empty((C, max_w))
    gv = np.empty(scratch_size(max_w, U))
    for r in range(ch, exact.shape[0], chunks):
        target = target_lo <= r < target_hi
        pu = keep_pu[r - target_lo] if target and optics else pu_halo
        wrow = wtab[r] if weighted else exact[r]  # rows a setting does not use: a stand-in never written
        lrow = ltab[r] if steps else exact[r]
        rrow = rtab[r] if steps else exact[r]
        finite[r] = _scanline_tables(
            grid,
            row0 + r,
            xc,
            refs[r],
            pe,
            pu,
            pre,
            acc,
            pg,
            xbar,
            pv,
            gv,
            exact[r],
            wrow,
            lrow,
            rrow,
            widths,
            width_ptr,
            bin_ptr,
            bin_u,
            bin_wt,
            weighted,
            spatial_weight,
            steps,
            tt,
        )


@numba.njit(cache=True, nogil=True)
def _window_sum(tables, r, window, out):  # pragma: no cover - compiled
    """``out`` = the sum of ``tables[q]`` over the block rows ``q = r - window .. r + window`` (clipped)."""
    out[:, :] = 0.0
    for q in range(max(0, r - window), min(tables.shape[0], r + window + 1)):
        src = tables[q]
        for k in range(out.shape[0]):
            for s in range(out.shape[1]):
                out[k, s] += src[k, s]


@numba.njit(cache=True, nogil=True)
def _block_targets_share(
    ch,
    chunks,
    grid,
    row0,
    target_lo,
    targets,
    window,
    exact,
    wtab,
    ltab,
    rtab,
    keep_pu,
    refs,
    widths,
    width_ptr,
    bin_ptr,
    bin_u,
    bin_wt,
    dp_mask,
    regular_k,
    one_k,
    weighted,
    steps,
    tt,
    max_w,
    elem_w,
    elem_count,
    objective,
    exact_error,
    regular_error,
    pixels,
    finite,
):  # pragma: no cover - compiled
    """Phase 2 of :func:`solve_block` for chunk ``ch`` of ``chunks``: targets ``ch``, ``ch + chunks``, ... each
    through :func:`_finish_scanline`, over its window's summed objective and step costs."""
    U, _, n, C = grid.shape
    K = widths.shape[0]
    outs = BlockOutputs(elem_w, elem_count, objective, exact_error, regular_error, pixels, finite)
    obj_sum = np.empty((K if window > 0 else 0, n))
    dp = _dp_scratch(n, K, steps)
    xbar = np.empty((C, U))
    pv = np.empty((C, max_w))
    gv = np.empty(scratch_size(max_w, U))
    lsum = np.empty((2 * K if (steps and window > 0) else 0, n))
    rsum = np.empty((2 * K if (steps and window > 0) else 0, n))
    no_pu = np.empty((0, 0, 0))
    for t in range(ch, targets, chunks):
        r = target_lo + t
        if not finite[r]:
            objective[t] = np.nan
            elem_count[t] = 0
            continue
        obj = wtab[r] if weighted else exact[r]
        if window > 0:
            obj = obj_sum
            _window_sum(wtab if weighted else exact, r, window, obj)
        lrow = ltab[r] if steps else exact[r]  # the row's own step costs (what its error is charged)
        rrow = rtab[r] if steps else exact[r]
        lt, rt = lrow, rrow
        if steps and window > 0:  # the DP's step costs: summed over the window
            lt, rt = lsum, rsum
            _window_sum(ltab, r, window, lt)
            _window_sum(rtab, r, window, rt)
        if bin_ptr is None:
            pu = keep_pu[t]
        else:
            pu = no_pu
        _finish_scanline(
            obj,
            exact[r],
            lrow,
            rrow,
            lt,
            rt,
            steps,
            widths,
            dp_mask,
            regular_k,
            one_k,
            dp,
            t,
            outs,
            refs[r],
            tt,
            pu,
            xbar,
            pv,
            gv,
            grid,
            row0 + r,
            None,
            width_ptr,
            bin_ptr,
            bin_u,
            bin_wt,
        )


@numba.njit(cache=True, nogil=True, inline="always")
def _finish_scanline(
    obj,
    exact_r,
    lrow,
    rrow,
    lt,
    rt,
    steps,
    widths,
    dp_mask,
    regular_k,
    one_k,
    dp,
    t,
    outs,
    ref,
    tt,
    pu,
    xbar,
    pv,
    gv,
    grid,
    grow,
    xc,
    width_ptr,
    bin_ptr,
    bin_u,
    bin_wt,
):  # pragma: no cover - compiled
    """The per-scanline phase both solve kernels share, after the tables: the dynamic program of target ``t``
    (:func:`_choose_lenses`, into ``outs``, a :class:`BlockOutputs`) and the pixel values of its chosen lenses
    into ``outs.pixels[t]``: the optics model's from the column prefix ``pu`` (``bin_ptr`` None), else the box
    means from the centred copy ``xc`` or, where that is None, from ``grid``'s row ``grow``."""
    U, _, n, C = grid.shape
    m = _choose_lenses(
        obj,
        exact_r,
        lrow,
        rrow,
        lt,
        rt,
        steps,
        widths,
        dp_mask,
        regular_k,
        one_k,
        dp,
        t,
        outs.objective,
        outs.elem_count,
        outs.elem_w,
        outs.exact_error,
        outs.regular_error,
        NOISE_PER_SAMPLE * U * n * C,
    )
    back = dp.back
    pix = outs.pixels[t]
    s = np.int64(0)  # not the literal 0: one compiled optics_lens_pixels, not two
    for i in range(m):
        k = back[m - 1 - i]
        w = widths[k]
        if bin_ptr is None:
            optics_lens_pixels(pu, ref, s, w, k, tt, xbar, pv, gv, pix)
        elif xc is None:
            lens_pixels(grid, grow, ref, s, w, width_ptr[k], bin_ptr, bin_u, bin_wt, pix)
        else:
            centred_lens_pixels(xc, ref, s, w, width_ptr[k], bin_ptr, bin_u, bin_wt, pix)
        s += w


@numba.njit(cache=True)
def alloc_rows_scratch(threads, C, U, n, K, max_w, weighted, optics, steps):  # pragma: no cover - compiled
    """The per-thread scratch of :func:`solve_rows` (leading axis: the chunk, one per thread),
    allocated once per solve: fresh megabyte buffers per block cost page faults, which two threads take in
    turn. Fewer chunks than threads is allowed (the kernel then runs that many)."""
    T = max(1, threads)
    dp = DpScratch(
        np.empty((T, n + 1)),
        np.empty((T, n + 1), dtype=np.int64),
        np.empty((T, n), dtype=np.int64),
        np.empty((T, n + 1, K if steps else 0)),
        np.empty((T, n + 1, K if steps else 0), dtype=np.int64),
        np.empty((T, n + 1 if steps else 0, 4 * K)),
    )
    return RowScratch(
        np.empty((T, C, U, n)),
        np.empty((T, C)),
        np.empty((T, CHAINS, n + 1)),
        np.empty((T, n + 1)),
        np.empty((T, C, U, n + 1) if (weighted or optics) else (T, 0, 0, 0)),
        np.empty((T, n)),
        np.empty((T, n + 1)),
        np.empty((T, C, U)),
        np.empty((T, C, max_w)),
        np.empty((T, scratch_size(max_w, U))),
        np.empty((T, K, n)),
        np.empty((T, K if weighted else 0, n)),
        np.empty((T, 2 * K if steps else 0, n)),  # step costs beside a deeper / a shallower neighbour
        np.empty((T, 2 * K if steps else 0, n)),
        dp,
    )


@numba.njit(cache=True, nogil=True)
def solve_rows_on(
    ch,
    grid,
    row0,
    rows,
    widths,
    width_ptr,
    bin_ptr,
    bin_u,
    bin_wt,
    dp_mask,
    weighted,
    spatial_weight,
    regular_k,
    one_k,
    out,
    tt,
    scratch,
    taken,
):  # pragma: no cover - compiled
    """One thread's share of :func:`solve_rows`: scanlines taken from ``taken`` until none is left, each
    one's tables, dynamic program and pixels in one pass in scratch chunk ``ch``, while its centred copy and
    tables are still in that core's cache. The same kernels in the same order as the two-phase form, so the
    same bits. Releases the GIL.

    The optics model is solved when ``bin_ptr`` (the pinhole model's angular bins) is None: numba then
    prunes the pinhole model's branches before typing them, so a run compiles only its own model's kernels
    (a flag argument would compile both)."""
    optics = bin_ptr is None
    U, _, n, C = grid.shape
    steps = optics and tt.steps[0] != 0
    objective, elem_count, finite = out.objective, out.elem_count, out.finite
    xc, ref, pre, pe, pu = scratch.xc[ch], scratch.ref[ch], scratch.pre[ch], scratch.pe[ch], scratch.pu[ch]
    acc, pg, xbar, pv, gv = scratch.acc[ch], scratch.pg[ch], scratch.xbar[ch], scratch.pv[ch], scratch.gv[ch]
    exact, wtab, ltab, rtab = scratch.exact[ch], scratch.wtab[ch], scratch.ltab[ch], scratch.rtab[ch]
    d = scratch.dp
    dp = DpScratch(d.cost[ch], d.choice[ch], d.back[ch], d.sbest[ch], d.sback[ch], d.stop[ch])
    while True:
        r = fetch_add(taken, 0, 1)
        if r >= rows:
            break
        finite[r] = _scanline_tables(
            grid,
            row0 + r,
            xc,
            ref,
            pe,
            pu,
            pre,
            acc,
            pg,
            xbar,
            pv,
            gv,
            exact,
            wtab,
            ltab,
            rtab,
            widths,
            width_ptr,
            bin_ptr,
            bin_u,
            bin_wt,
            weighted,
            spatial_weight,
            steps,
            tt,
        )
        if not finite[r]:
            objective[r] = np.nan
            elem_count[r] = 0
        else:
            lrow = ltab if steps else exact
            rrow = rtab if steps else exact
            _finish_scanline(
                wtab if weighted else exact,
                exact,
                lrow,
                rrow,
                lrow,
                rrow,
                steps,
                widths,
                dp_mask,
                regular_k,
                one_k,
                dp,
                r,
                out,
                ref,
                tt,
                pu,
                xbar,
                pv,
                gv,
                grid,
                row0 + r,
                xc,
                width_ptr,
                bin_ptr,
                bin_u,
                bin_wt,
            )
        fetch_add(taken, 1, 1)


def solve_rows(grid, row0, rows, *args) -> None:
    """:func:`solve_block` without a window (every scanline its own target), on as many threads as
    ``scratch`` has chunks (numba's thread count when it was made), each running :func:`solve_rows_on`.

    The arguments are :func:`solve_rows_on`'s after ``ch``; its last two are ``scratch``
    (:func:`rows_scratch`'s) and ``taken`` ((2,) int64, zero on entry): ``taken[0]`` counts the scanlines
    handed out (each thread takes the next one when it comes free,
    :func:`~lenticad.solver.scheduling.fetch_add`; setting it to ``rows`` from outside stops the solve after
    the scanlines in hand), ``taken[1]`` those finished (for a progress bar).

    Plain Python threads over a serial kernel that releases the GIL, not a ``prange``: the same scheduling
    (an atomic counter) and bits, and numba's parallel lowering, which took 40 % of a cold start's compile
    time, is not needed."""
    scratch, taken = args[-2], args[-1]
    chunks = max(1, min(rows, scratch.xc.shape[0]))
    errors: list[BaseException] = []

    def share(ch: int) -> None:
        try:
            solve_rows_on(ch, grid, row0, rows, *args)
        except BaseException as exc:  # noqa: BLE001 - raised again by the calling thread
            errors.append(exc)
            taken[0] = rows  # the other threads take no further scanline

    helpers = [threading.Thread(target=share, args=(ch,), name=f"lenticad-solve-{ch}") for ch in range(1, chunks)]
    for t in helpers:
        t.start()
    share(0)
    for t in helpers:
        t.join()
    if errors:
        raise errors[0]
