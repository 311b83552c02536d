"""The dynamic program of paper Algorithm 1, the multi-scanline window and the regular baselines.

For one scanline of ``n`` columns and candidate widths ``L`` the program fills

    cost[0] = 0,   cost[e] = min_{w in L, w <= e}  cost[e - w] + err(e - w, w)

left to right (O(|L| n) time and space) and backtracks from ``cost[n]``. Ties are broken
deterministically: among equal costs the *narrowest* last element wins, at every prefix, so the
chosen layout is the same on every run and thread count.

``err`` is the exact box error of :mod:`lenticad.solver.errors` or, with ``weight=a``, the
spatial/angular weighted error; with ``window=k`` the error of a lens on scanline ``r`` is the sum
of its errors on scanlines ``r-k .. r+k`` (clipped at the print's edges). Pixel values and the
reported ``row_error`` are always the exact box means and errors of the scanline itself.

Scanlines are solved in parallel with numba; each scanline is independent, so results do not depend on
the thread count. Without a window every scanline of the grid goes in one parallel call: each thread takes
the next scanline from an atomic counter when it comes free (:mod:`lenticad.solver.scheduling`) and solves it
in one pass (its tables, program and pixels while its centred copy is in that core's cache; one scanline's
tables per thread), while the calling thread reports progress. With a window the scanlines go in blocks, and
a block's error tables (its targets and their window's halo) are held at a time, never all of them.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
from numba import prange

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)
from ..exceptions import ParameterError
from ..kinds import ErrorModel, names
from ..layout import Layout, Sampling, ScanlineLayout
from .errors import (
    CHAINS,
    angular_bins,
    centre_with_energy,
    centred_lens_pixels,
    exact_error_table,
    lens_pixels,
    table_with_scratch,
    weighted_error_table,
)
from .optics_model import (
    TransferTables,
    build_tables,
    empty_tables,
    optics_error_table,
    optics_lens_pixels,
    scratch_size,
    viewing_record,
)
from .scheduling import fetch_add

if TYPE_CHECKING:  # for annotations only (landing imports this package's kernels)
    from .landing import LensTransfer

#: Error models the solver knows: the paper's pinhole box error, and what the built lenses show.
ERROR_MODELS = names(ErrorModel)

#: Two layouts whose objectives differ by less than this part of the scanline's all-bare-pixel objective (plus
#: :data:`NOISE_PER_SAMPLE` per sample) are a tie: the difference is the sums' rounding, and the README's rule
#: (the narrowest last element) decides, not the last bit.
TIE_RELATIVE = 1e-12
#: A squared error per sample below this (200 dB) is the arithmetic's noise, never a reason to prefer a layout.
NOISE_PER_SAMPLE = 1e-20

#: Regular lenticulars the paper compares against (Table 1): 2, 5, 10 and 20 views per lens.
PAPER_REGULAR_VIEWS = (2, 5, 10, 20)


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


class WidthSet(NamedTuple):
    """A solve's widths as the kernels take them (:func:`width_tables`): ``tables`` (all widths, width_ptr,
    bin_ptr, bin_u, bin_wt), the DP's mask of candidates ``dp_mask``, the regular baselines' indices
    ``regular_k`` and the bare pixel's index ``one_k``."""

    tables: tuple
    dp_mask: np.ndarray
    regular_k: np.ndarray
    one_k: int


class BlockBuffers(NamedTuple):
    """Memory a caller of :func:`run_block` keeps across blocks (each None: made for the call).

    ``work`` (:func:`block_work_size` floats) the windowed kernel's tables; ``pixels_out`` ((hi - lo, n, C), e.g.
    the layout's own rows) receives the pixels; ``elem_buf`` (>= (hi - lo, n) int32) the chosen widths before they
    are copied out; ``scratch`` (:func:`rows_scratch`) the one-pass kernel's per-thread scratch; ``taken`` (2,)
    int64 the counters of :func:`_solve_rows` (a progress bar reads ``taken[1]``)."""

    work: np.ndarray | None = None
    pixels_out: np.ndarray | None = None
    elem_buf: np.ndarray | None = None
    scratch: RowScratch | None = None
    taken: np.ndarray | None = None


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
        # what a step after an element ending at e costs at best: over the widths up to each k (their crossing
        # right cost: the next element is wider) and from each k up (their plain right cost)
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
    if bin_ptr is None:  # the optics model: see _solve_rows_on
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
    cost, choice, back, sbest, sback, stop = dp.cost, dp.choice, dp.back, dp.sbest, dp.sback, dp.stop
    K, n = obj.shape
    scale = 0.0
    for s in range(n):
        v = obj[one_k, s]
        if v < np.inf:
            scale += abs(v)
    tol = TIE_RELATIVE * scale + noise_floor
    if steps:
        final = _dp_with_steps(obj, lt, rt, widths, dp_mask, n, sbest, sback, back, stop, tol)
        objective[t] = final
        if not final < np.inf:
            elem_count[t] = 0
            return 0
        m = 0
        while m < n and back[m] >= 0:
            m += 1
    else:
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
        objective[t] = cost[n]
        if not cost[n] < np.inf:  # untileable or non-finite window neighbour: reported by the caller
            elem_count[t] = 0
            return 0
        # backtrack right to left
        m = 0
        e = n
        while e > 0:
            k = choice[e]
            back[m] = k
            m += 1
            e -= widths[k]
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
        k = regular_k[i]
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
        regular_error[t, i] = acc if acc > noise_floor else 0.0
    return m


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
def _solve_block(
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
    optics = bin_ptr is None  # see _solve_rows_on
    U, _, n, C = grid.shape
    K = widths.shape[0]
    max_w = 1
    for k in range(K):
        if widths[k] > max_w:
            max_w = widths[k]
    steps = optics and tt.steps[0] != 0
    targets = target_hi - target_lo
    # the block's tables and what phase 2 reads again of each target scanline (the optics model's column
    # prefix; the pinhole model's pixels read the grid again), carved from ``work``: a buffer kept across
    # blocks costs no fresh pages (see block_work_size)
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
    ltab = buf[off : off + sizes[2]].reshape((rows if steps else 0, 2 * K, n))  # beside deeper / shallower
    off += sizes[2]
    rtab = buf[off : off + sizes[3]].reshape((rows if steps else 0, 2 * K, n))
    off += sizes[3]
    keep_pu = buf[off : off + sizes[4]].reshape((targets if optics else 0, C, U, n + 1))
    off += sizes[4]
    refs = buf[off : off + sizes[5]].reshape((rows, C))
    # Scanlines are dealt to a fixed number of chunks (row i goes to chunk i % chunks) and each
    # chunk allocates its scratch once: per-row allocation of megabyte buffers costs page faults
    # and serialises threads. Every row's arithmetic is independent of the chunking.
    chunks = max(1, min(rows, threads))
    # phase 1: error tables of every scanline in the block (targets and their window halo)
    for ch in prange(chunks):
        xc = np.empty((C, U, n))  # the scanline's centred copy, hot in this core's cache for its tables
        pre = np.empty((CHAINS, n + 1))
        pe = np.empty(n + 1)
        pu_halo = np.empty((C, U, n + 1) if (weighted or optics) else (0, 0, 0))
        acc = np.empty(n)
        pg = np.empty(n + 1)
        xbar = np.empty((C, U))
        pv = np.empty((C, max_w))
        gv = np.empty(scratch_size(max_w, U))
        for r in range(ch, rows, chunks):
            target = target_lo <= r < target_hi
            pu = keep_pu[r - target_lo] if target and optics else pu_halo
            ref = refs[r]
            wrow = wtab[r] if weighted else exact[r]  # rows a setting does not use: a stand-in never written
            lrow = ltab[r] if steps else exact[r]
            rrow = rtab[r] if steps else exact[r]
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
    # phase 2: dynamic program per target scanline, regular baselines, pixel values
    chunks = max(1, min(targets, threads))
    for ch in prange(chunks):
        obj_sum = np.empty((K if window > 0 else 0, n))
        dp = _dp_scratch(n, K, steps)  # a call: numba's parfor does not hoist it out of the prange (shared)
        back = dp.back
        xbar2 = np.empty((C, U))
        pv2 = np.empty((C, max_w))
        gv2 = np.empty(scratch_size(max_w, U))
        lsum = np.empty((2 * K if (steps and window > 0) else 0, n))
        rsum = np.empty((2 * K if (steps and window > 0) else 0, n))
        for t in range(ch, targets, chunks):
            r = target_lo + t
            if not finite[r]:
                objective[t] = np.nan
                elem_count[t] = 0
                continue
            if window == 0:
                obj = wtab[r] if weighted else exact[r]
            else:
                obj = obj_sum
                obj[:, :] = 0.0
                for q in range(max(0, r - window), min(rows, r + window + 1)):
                    src = wtab[q] if weighted else exact[q]
                    for k in range(K):
                        for s in range(n):
                            obj[k, s] += src[k, s]
            lrow = ltab[r] if steps else exact[r]  # the row's own step costs (what its error is charged)
            rrow = rtab[r] if steps else exact[r]
            lt, rt = lrow, rrow
            if steps and window > 0:  # the DP's step costs: summed over the window
                lt = lsum
                rt = rsum
                lt[:, :] = 0.0
                rt[:, :] = 0.0
                for q in range(max(0, r - window), min(rows, r + window + 1)):
                    for k in range(2 * K):
                        for s in range(n):
                            lt[k, s] += ltab[q, k, s]
                            rt[k, s] += rtab[q, k, s]
            m = _choose_lenses(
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
                objective,
                elem_count,
                elem_w,
                exact_error,
                regular_error,
                NOISE_PER_SAMPLE * U * n * C,
            )
            ref = refs[r]
            s = np.int64(0)  # not the literal 0: one compiled optics_lens_pixels, not two
            for i in range(m):
                k = back[m - 1 - i]
                w = widths[k]
                if optics:
                    optics_lens_pixels(
                        keep_pu[t],
                        ref,
                        s,
                        w,
                        k,
                        tt,
                        xbar2,
                        pv2,
                        gv2,
                        pixels[t],
                    )
                else:
                    lens_pixels(grid, row0 + r, ref, s, w, width_ptr[k], bin_ptr, bin_u, bin_wt, pixels[t])
                s += w


@numba.njit(cache=True)
def _rows_scratch(threads, C, U, n, K, max_w, weighted, optics, steps):  # pragma: no cover - compiled
    """The per-thread scratch of :func:`_solve_rows` (leading axis: the chunk, one per thread),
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
def _solve_rows_on(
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
    """One thread's share of :func:`_solve_rows`: scanlines taken from ``taken`` until none is left, each
    one's tables, dynamic program and pixels in one pass in scratch chunk ``ch``, while its centred copy and
    tables are still in that core's cache. The same kernels in the same order as the two-phase form, so the
    same bits. Releases the GIL.

    The optics model is solved when ``bin_ptr`` (the pinhole model's angular bins) is None: numba then
    prunes the pinhole model's branches before typing them, so a run compiles only its own model's kernels
    (a flag argument would compile both)."""
    optics = bin_ptr is None
    U, _, n, C = grid.shape
    steps = optics and tt.steps[0] != 0
    objective, elem_count, pixels, finite = out.objective, out.elem_count, out.pixels, out.finite
    xc, ref, pre, pe, pu = scratch.xc[ch], scratch.ref[ch], scratch.pre[ch], scratch.pe[ch], scratch.pu[ch]
    acc, pg, xbar, pv, gv = scratch.acc[ch], scratch.pg[ch], scratch.xbar[ch], scratch.pv[ch], scratch.gv[ch]
    exact, wtab, ltab, rtab = scratch.exact[ch], scratch.wtab[ch], scratch.ltab[ch], scratch.rtab[ch]
    d = scratch.dp
    dp = DpScratch(d.cost[ch], d.choice[ch], d.back[ch], d.sbest[ch], d.sback[ch], d.stop[ch])
    back = dp.back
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
            m = _choose_lenses(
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
                objective,
                elem_count,
                out.elem_w,
                out.exact_error,
                out.regular_error,
                NOISE_PER_SAMPLE * U * n * C,
            )
            s = np.int64(0)  # not the literal 0: one compiled optics_lens_pixels, not two
            for i in range(m):
                k = back[m - 1 - i]
                w = widths[k]
                if optics:
                    optics_lens_pixels(
                        pu,
                        ref,
                        s,
                        w,
                        k,
                        tt,
                        xbar,
                        pv,
                        gv,
                        pixels[r],
                    )
                else:
                    centred_lens_pixels(xc, ref, s, w, width_ptr[k], bin_ptr, bin_u, bin_wt, pixels[r])
                s += w
        fetch_add(taken, 1, 1)


def _solve_rows(grid, row0, rows, *args) -> None:
    """:func:`_solve_block` without a window (every scanline its own target), on as many threads as
    ``scratch`` has chunks (numba's thread count when it was made), each running :func:`_solve_rows_on`.

    The arguments are :func:`_solve_rows_on`'s after ``ch``; its last two are ``scratch``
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
            _solve_rows_on(ch, grid, row0, rows, *args)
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


def regular_widths(candidate_widths: Sequence[int], columns: int) -> tuple[int, ...]:
    """Widths of the regular lenticulars to compare against: every candidate lens width and the
    paper's 2/5/10/20 views, each no wider than the scanline.

    A regular lenticular of width ``w`` is ``columns // w`` lenses of width ``w`` from the left
    edge; the ``columns % w`` pixels left at the right edge are bare one-pixel elements. With width
    1 among the candidates every regular layout is one the solver could choose, so the adaptive
    error is never larger.
    """
    widths = {int(w) for w in candidate_widths if int(w) > 1} | set(PAPER_REGULAR_VIEWS)
    return tuple(sorted(w for w in widths if w <= columns))


def check_tileable(widths: Sequence[int], columns: int) -> None:
    """Raise :class:`ParameterError` unless ``columns`` is a sum of the candidate widths."""
    reach = np.zeros(columns + 1, dtype=bool)
    reach[0] = True
    for e in range(1, columns + 1):
        reach[e] = any(w <= e and reach[e - w] for w in widths)
    if not reach[columns]:
        raise ParameterError(
            f"widths {list(widths)}: a scanline of {columns} columns cannot be tiled by these widths "
            "(add width 1 for bare pixels, or a width that fits)"
        )


def check_widths(widths: Sequence[int]) -> tuple[int, ...]:
    """Candidate widths as sorted unique whole pixel counts >= 1, or a one-line :class:`ParameterError`."""
    try:
        values = [int(w) for w in widths]
    except (TypeError, ValueError):
        raise ParameterError(f"`widths`: expected whole numbers of pixels, got {widths!r}") from None
    if not values:
        raise ParameterError("`widths`: at least one candidate width is needed")
    if any(w < 1 for w in values) or any(int(w) != float(w) for w in widths):
        raise ParameterError(f"`widths`: each width must be a whole number of pixels >= 1, got {list(widths)}")
    return tuple(sorted(set(values)))


def _check_grid(grid: np.ndarray, name: str = "grid") -> np.ndarray:
    grid = np.asarray(grid)
    if grid.ndim != 4:
        raise ParameterError(f"{name}: expected an array shaped (U, rows, n, C), got shape {grid.shape}")
    if grid.dtype not in (np.float32, np.float64):
        grid = grid.astype(np.float64)
    if min(grid.shape) < 1:
        raise ParameterError(f"{name}: every axis must be non-empty, got shape {grid.shape}")
    return grid


def check_weight(weight: float | None) -> float | None:
    """The spatial/angular weighting factor as a float in [0, 1] (None: the plain error); a ParameterError else."""
    if weight is None:
        return None
    w = float(weight)
    if not 0.0 <= w <= 1.0:
        raise ParameterError(f"`weight`: the spatial/angular factor must be in [0, 1], got {weight}")
    return w


def check_error_model(error_model: str, transfer) -> str:
    """Validate the ``error_model`` keyword (and that ``transfer`` goes with the optics model)."""
    if error_model not in ERROR_MODELS:
        raise ParameterError(f"`error_model`: expected one of {', '.join(ERROR_MODELS)}, got {error_model!r}")
    if error_model == "pinhole" and transfer is not None:
        raise ParameterError("transfer: transfer matrices apply to `error_model=optics` only")
    return error_model


def transfer_tables(all_widths: np.ndarray, U: int, error_model: str, transfer, viewing=None) -> TransferTables | None:
    """The optics model's tables for the DP's widths (None for the pinhole model)."""
    if error_model == "pinhole":
        return None
    try:
        return build_tables(all_widths, U, transfer, viewing=viewing)
    except ValueError as exc:
        raise ParameterError(f"transfer: {exc}") from None


@dataclass
class _BlockResult:
    widths: list[np.ndarray]
    objective: np.ndarray
    exact_error: np.ndarray
    regular_error: np.ndarray
    pixels: np.ndarray


def block_work_size(block_rows: int, window: int, K: int, grid_shape, weighted: bool, transfer) -> int:
    """Floats of the work buffer ``_solve_block`` carves a block of ``block_rows`` target scanlines from
    (none without a window: :func:`_solve_rows` keeps one scanline's tables per thread)."""
    U, rows, n, C = grid_shape
    if window == 0:
        return 0
    targets = min(block_rows, rows)
    halo = min(rows, targets + 2 * window)
    optics = transfer is not None
    steps = optics and int(transfer.steps[0]) != 0
    tables = halo * K * n * (1 + int(weighted) + 2 * int(steps))
    keep = targets * C * U * (n + 1) if optics else 0
    return tables + keep + halo * C


def rows_scratch(grid_shape, widths: np.ndarray, weighted: bool, tt: TransferTables | None):
    """:func:`_rows_scratch` for a solve of ``grid_shape`` (U, rows, n, C) over ``widths`` on numba's
    threads (``tt``: the optics model's tables, None for the pinhole model)."""
    U, _, n, C = grid_shape
    steps = tt is not None and int(tt.steps[0]) != 0
    threads = numba.get_num_threads()
    return _rows_scratch(threads, C, U, n, len(widths), int(max(widths)), weighted, tt is not None, steps)


def run_block(
    grid,
    span: tuple[int, int],
    window: int,
    widths: WidthSet,
    weight,
    transfer: TransferTables | None = None,
    buffers: BlockBuffers | None = None,
    two_phase: bool = False,
) -> _BlockResult:
    """Solve target scanlines ``span`` = (lo, hi), ``lo .. hi-1``, of ``grid`` over ``widths`` (a
    :class:`WidthSet`); ``transfer`` given selects the optics model. ``buffers`` (:class:`BlockBuffers`) is the
    memory kept across blocks: fresh megabyte arrays per block cost page faults. ``two_phase`` runs the windowed
    kernel even without a window (the tests check that both kernels give the same bits)."""
    lo, hi = span
    tables, dp_mask, regular_k, one_k = widths
    work, pixels_out, elem_buf, scratch, taken = buffers or BlockBuffers()
    rows = grid.shape[1]
    halo_lo, halo_hi = max(0, lo - window), min(rows, hi + window)
    # a contiguous copy of the block: one compiled layout for every call, and faster access
    if grid.flags.c_contiguous:  # read in place: no copy of the block
        block, row0 = grid, halo_lo
    else:  # a contiguous copy of the block: one compiled layout for every call
        block, row0 = np.ascontiguousarray(grid[:, halo_lo:halo_hi]), 0
    widths, width_ptr, bin_ptr, bin_u, bin_wt = tables
    t = hi - lo
    n, C = grid.shape[2], grid.shape[3]
    elem_w = np.zeros((t, n), dtype=np.int32) if elem_buf is None else elem_buf[:t]
    elem_count = np.zeros(t, dtype=np.int64)
    objective = np.zeros(t)
    exact_error = np.zeros(t)
    regular_error = np.zeros((t, max(1, regular_k.size)))
    pixels = np.zeros((t, n, C)) if pixels_out is None else pixels_out
    finite = np.ones(halo_hi - halo_lo, dtype=np.bool_)
    tt = transfer if transfer is not None else empty_tables()
    bins = None if transfer is not None else bin_ptr  # None: the optics model (see _solve_rows_on)
    common = (widths, width_ptr, bins, bin_u, bin_wt, dp_mask, weight is not None, 0.5 if weight is None else weight)
    outputs = BlockOutputs(elem_w, elem_count, objective, exact_error, regular_error, pixels, finite)
    if window == 0 and not two_phase:  # each scanline its own target: tables, program and pixels in one pass
        if scratch is None or scratch.xc.shape[0] < numba.get_num_threads():
            scratch = rows_scratch(grid.shape, widths, weight is not None, transfer)
        taken = np.zeros(2, dtype=np.int64) if taken is None else taken
        _solve_rows(block, row0, t, *common, regular_k, one_k, outputs, tt, scratch, taken)
    else:
        _solve_block(
            block,
            row0,
            halo_hi - halo_lo,
            *common,
            window,
            lo - halo_lo,
            hi - halo_lo,
            regular_k,
            one_k,
            *outputs,
            numba.get_num_threads(),
            tt,
            np.empty(0) if work is None else work,
        )
    if not finite.all():
        bad = halo_lo + int(np.argmin(finite))
        raise ParameterError(f"grid: scanline {bad} holds NaN or infinite values")
    if not np.all(np.isfinite(objective)):  # pragma: no cover - excluded by check_tileable and the finite check
        raise ParameterError("grid: a scanline has no finite-error layout")
    return _BlockResult(
        widths=[elem_w[i, : elem_count[i]].copy() for i in range(t)],
        objective=objective,
        exact_error=exact_error,
        regular_error=regular_error[:, : regular_k.size],
        pixels=pixels,
    )


#: Seconds between two looks at a one-pass solve's progress.
PROGRESS_POLL_S = 0.05


def solve_with_progress(
    solve: Callable[[np.ndarray], _BlockResult], rows: int, report: Callable[[int], None]
) -> _BlockResult:
    """Run ``solve(taken)`` (a one-pass solve of ``rows`` scanlines and its counters, see :func:`_solve_rows`)
    on a worker thread while this thread reports ``taken[1]``, the scanlines finished, every
    :data:`PROGRESS_POLL_S` seconds: one parallel call for the whole grid (no wait for the slowest thread at
    the end of every block) and a progress bar that still moves. An exception here (Ctrl-C, or one raised by
    ``report``) stops the solve after the scanlines in hand and is raised again once the worker has
    returned; one in the worker is raised here."""
    taken = np.zeros(2, dtype=np.int64)
    threads = numba.get_num_threads()
    out: dict[str, object] = {}

    def work() -> None:
        numba.set_num_threads(threads)  # numba's thread count belongs to the calling thread
        try:
            out["result"] = solve(taken)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            out["error"] = exc

    worker = threading.Thread(target=work, name="lenticad-solve", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(PROGRESS_POLL_S)
            report(int(min(taken[1], rows)))
    except BaseException:
        taken[0] = rows  # no thread takes another scanline
        worker.join()
        raise
    if "error" in out:
        raise out["error"]  # type: ignore[misc]
    return out["result"]  # type: ignore[return-value]


def width_tables(candidates: tuple[int, ...], regular: tuple[int, ...], U: int):
    """The kernels' width tables for ``candidates`` and the ``regular`` baselines (the bare pixel always in):
    ((all widths, width_ptr, bin_ptr, bin_u, bin_wt), the DP's mask of candidates, the regular widths' indices,
    the bare pixel's index)."""
    all_widths = np.asarray(sorted(set(candidates) | set(regular) | {1}), dtype=np.int64)
    width_ptr, bin_ptr, bin_u, bin_wt = angular_bins(U, all_widths)
    dp_mask = np.isin(all_widths, candidates)
    index = {int(w): i for i, w in enumerate(all_widths)}
    regular_k = np.asarray([index[w] for w in regular], dtype=np.int64)
    return WidthSet((all_widths, width_ptr, bin_ptr, bin_u, bin_wt), dp_mask, regular_k, index[1])


def distribute_scanline(
    epi: np.ndarray,
    widths: Sequence[int],
    *,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
) -> ScanlineLayout:
    """Optimal elements of one scanline under the exact box error (or the optics model).

    Parameters
    ----------
    epi : (U, n, C) array
        One scanline's EPI: U angular samples, n columns, C channels (a 2-D (U, n) array is one channel).
    widths : sequence of int
        Candidate element widths in pixels.
    error_model : "pinhole" or "optics"
        The paper's box error, or the error through each width's transfer matrix
        (:mod:`lenticad.solver.optics_model`).
    transfer : dict int -> (U, w) array, optional
        With ``optics``: the transfer matrix of each lens width (a perfect lens where absent).

    Returns
    -------
    ScanlineLayout
        ``.widths`` left to right summing to n, ``.error`` the minimum total error, ``.pixels``
        per element an array (w, C) indexed by angular bin.
    """
    epi = np.asarray(epi)
    if epi.ndim == 2:
        epi = epi[:, :, None]
    if epi.ndim != 3:
        raise ParameterError(f"epi: expected an array shaped (U, n, C), got shape {epi.shape}")
    grid = _check_grid(epi[:, None], "epi")
    candidates = check_widths(widths)
    check_error_model(error_model, transfer)
    n = grid.shape[2]
    check_tileable(candidates, n)
    widths_set = width_tables(candidates, (), grid.shape[0])
    tt = transfer_tables(widths_set.tables[0], grid.shape[0], error_model, transfer)
    res = run_block(grid, (0, 1), 0, widths_set, None, tt)
    w = res.widths[0].astype(np.int64)
    starts = np.concatenate(([0], np.cumsum(w)[:-1]))
    pixels = [res.pixels[0, s : s + wi].copy() for s, wi in zip(starts, w)]
    return ScanlineLayout(widths=w, error=float(res.objective[0]), pixels=pixels)


def distribute(
    grid: np.ndarray,
    widths: Sequence[int],
    *,
    weight: float | None = None,
    window: int = 0,
    sampling: Sampling | None = None,
    block_rows: int = 32,
    progress: Callable[[int, int], None] | bool = True,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
    viewing=None,
    **layout_fields,
) -> Layout:
    """Optimal layout of every scanline of a display grid.

    Parameters
    ----------
    grid : (U, rows, n, C) float32 or float64 array
        The light field resampled to the print's sampling (angular samples first).
    widths : sequence of int
        Candidate element widths in pixels (1 = bare "no lens" pixel).
    weight : float in [0, 1] or None
        Spatial/angular weighting factor ``a`` (see :mod:`lenticad.solver.errors`); None is the
        exact box error.
    window : int >= 0
        Multi-scanline window half-width ``k``: a lens's error is summed over scanlines r-k..r+k.
    sampling : Sampling, optional
        Physical sampling to record in the layout; by default only the grid's shape.
    block_rows : int
        With a window: scanlines solved per block, which bounds the memory of their error tables. Without
        one, every scanline is solved in one parallel call and each thread holds one scanline's tables.
    progress : bool or callable(done, total)
        True shows a Rich progress bar. A callable is told the scanlines done after each block (with a
        window) or every :data:`PROGRESS_POLL_S` seconds (without), and at the end.
    error_model : "pinhole" or "optics"
        ``pinhole``: the paper's box error (each bin shows the mean of its rays). ``optics``: the error
        of the bounded pixel solve through each width's transfer matrix (``transfer``; a perfect lens
        where absent), see :mod:`lenticad.solver.optics_model`. :func:`lenticad.optimize` defaults to
        ``optics`` with the designed lenses of the profile; this low-level function has no profile and
        defaults to ``pinhole``.
    transfer : dict int -> (U, w) array or LensTransfer, optional
        Transfer matrix of each lens width, for ``optics``; a :class:`~lenticad.solver.landing.LensTransfer`
        also says which light reaches the neighbours, so width steps are charged the backlight they show.
    viewing : Viewing, optional
        Where the viewer will be (:class:`~lenticad.solver.optics_model.Viewing`): every angular sample of
        a lens (its spread, residual and step backlight) counts by how much of the viewer's path sees it.
        None: every direction of the field alike.
    **layout_fields
        Passed to :class:`~lenticad.layout.Layout` (``profile``, ``values``, ``source``).
    """
    grid = _check_grid(grid)
    candidates = check_widths(widths)
    weight = check_weight(weight)
    if int(window) != window or window < 0:
        raise ParameterError(f"`window`: expected a whole number >= 0, got {window}")
    window = int(window)
    check_error_model(error_model, transfer)
    if block_rows < 1:
        raise ParameterError(f"`block_rows`: expected >= 1, got {block_rows}")
    U, rows, n, C = grid.shape
    check_tileable(candidates, n)
    regular = regular_widths(candidates, n)
    widths_set = width_tables(candidates, regular, U)
    tables = widths_set.tables
    tt = transfer_tables(tables[0], U, error_model, transfer, viewing)

    all_widths: list[np.ndarray] = []
    objective = np.empty(rows)
    exact_error = np.empty(rows)
    regular_rows = np.empty((rows, len(regular)))
    pixels = np.empty((rows, n, C))

    def run(report: Callable[[int], None]) -> None:
        if window == 0:  # one parallel call for every scanline (each thread holds one scanline's tables)

            def solve(taken: np.ndarray) -> _BlockResult:
                return run_block(grid, (0, rows), 0, widths_set, weight, tt, BlockBuffers(None, pixels, taken=taken))

            if progress is False:  # nobody to tell: solved in this thread (no worker to start, ~1 ms)
                res = solve(np.zeros(2, dtype=np.int64))
            else:
                res = solve_with_progress(solve, rows, report)
            all_widths.extend(res.widths)
            objective[:] = res.objective
            exact_error[:] = res.exact_error
            regular_rows[:] = res.regular_error
            report(rows)
            return
        work = np.empty(block_work_size(block_rows, window, len(tables[0]), grid.shape, weight is not None, tt))
        elem_buf = np.empty((min(block_rows, rows), n), dtype=np.int32)
        for lo in range(0, rows, block_rows):
            hi = min(rows, lo + block_rows)
            res = run_block(grid, (lo, hi), window, widths_set, weight, tt, BlockBuffers(work, pixels[lo:hi], elem_buf))
            all_widths.extend(res.widths)
            objective[lo:hi] = res.objective
            exact_error[lo:hi] = res.exact_error
            regular_rows[lo:hi] = res.regular_error
            report(hi)

    _reporting(run, progress, rows)
    counts = np.asarray([w.size for w in all_widths], dtype=np.int64)
    row_offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    flat = np.concatenate(all_widths).astype(np.int32) if all_widths else np.zeros(0, np.int32)
    if sampling is None:
        sampling = Sampling(columns=n, rows=rows, angular_samples=U, channels=C)
    regular_error = {w: math.fsum(regular_rows[:, i]) for i, w in enumerate(regular)}
    return Layout(
        sampling=sampling,
        widths=flat,
        row_offsets=row_offsets,
        pixels=pixels,
        row_error=exact_error,
        row_objective=objective,
        candidate_widths=candidates,
        regular_error=regular_error,
        weight=weight,
        window=window,
        error_model=error_model,
        viewing=viewing_record(viewing) if error_model == "optics" else None,
        **layout_fields,
    )


def _reporting(run: Callable[[Callable[[int], None]], None], progress, rows: int) -> None:
    """``run(report)`` with ``report(done)`` telling ``progress``: True a Rich bar on stderr (none where stderr is
    no terminal, never on a script's stdout), a callable ``progress(done, rows)``, else nobody."""
    if progress is True:
        from rich.console import Console
        from rich.progress import Progress

        err = Console(stderr=True)
        with Progress(transient=True, console=err, disable=not err.is_terminal) as bar:
            task = bar.add_task("solving scanlines", total=rows)
            run(lambda done: bar.update(task, completed=done))
    elif callable(progress):
        run(lambda done: progress(done, rows))
    else:
        run(lambda done: None)


def regular_layout(
    grid: np.ndarray,
    width: int,
    *,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
    viewing=None,
    **layout_fields,
) -> Layout:
    """The regular lenticular of ``width`` (see :func:`regular_widths`) of a grid, as a Layout with
    its pixels and errors under ``error_model`` (``grid`` (U, rows, n, C); box means for the pinhole
    model, the bounded optics solve for ``optics``)."""
    grid = _check_grid(grid)
    check_error_model(error_model, transfer)
    U, rows, n, C = grid.shape
    if not 1 <= width <= n:
        raise ParameterError(f"regular width: expected 1..{n}, got {width}")
    line = [width] * (n // width) + [1] * (n % width)
    tables, dp_mask, regular_k, one_k = width_tables((1, width), (), U)
    all_widths, width_ptr, bin_ptr, bin_u, bin_wt = tables
    tt = transfer_tables(all_widths, U, error_model, transfer, viewing)
    index = {int(w): i for i, w in enumerate(all_widths)}
    pixels = np.empty((rows, n, C))
    errors = np.empty(rows)
    xc = np.empty((C, U, n))
    ref = np.empty(C)
    pe = np.empty(n + 1)
    table = np.empty((all_widths.size, n))
    lt, rt = np.zeros((2 * table.shape[0], n)), np.zeros((2 * table.shape[0], n))  # beside deeper / shallower
    if tt is not None:
        max_w = int(all_widths.max())
        pu, xbar, pv, gv = (
            np.empty((C, U, n + 1)),
            np.empty((C, U)),
            np.empty((C, max_w)),
            np.empty(scratch_size(max_w, U)),
        )
    ks = [index[w] for w in line]
    starts = np.concatenate(([0], np.cumsum(line)[:-1])).astype(np.int64)
    for r in range(rows):
        block = np.ascontiguousarray(grid[:, r : r + 1])
        centre_with_energy(block, 0, xc, ref, pe)
        if tt is None:
            exact_error_table(xc, all_widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, table)
        else:
            optics_error_table(xc, ref, all_widths, tt, pe, pu, xbar, pv, gv, table, False, 0.5, table, lt, rt)
        for w, k, s in zip(line, ks, starts):
            if tt is None:
                lens_pixels(block, 0, ref, s, w, width_ptr[k], bin_ptr, bin_u, bin_wt, pixels[r])
            else:
                optics_lens_pixels(pu, ref, s, w, k, tt, xbar, pv, gv, pixels[r])
        errors[r] = sequence_error(table, lt, rt, ks, starts, tt is not None and bool(tt.steps[0]))
    widths = np.tile(np.asarray(line, dtype=np.int32), rows)
    offsets = np.arange(rows + 1, dtype=np.int64) * len(line)
    sampling = layout_fields.pop("sampling", None) or Sampling(columns=n, rows=rows, angular_samples=U, channels=C)
    return Layout(
        sampling=sampling,
        widths=widths,
        row_offsets=offsets,
        pixels=pixels,
        row_error=errors,
        row_objective=errors.copy(),
        candidate_widths=(1, width),
        error_model=error_model,
        viewing=viewing_record(viewing) if error_model == "optics" else None,
        regular_px=int(width),
        **layout_fields,
    )


def sequence_error(table: np.ndarray, lt: np.ndarray, rt: np.ndarray, ks, starts, steps: bool) -> float:
    """Error of one scanline's elements (width indices ``ks`` at ``starts``, widths ascending with the index) from
    its tables (K, n): each element's own error, plus with ``steps`` its step costs (2K, n) at every width step
    (row ``k`` beside a wider, deeper neighbour, row ``K + k`` beside a narrower one) and at the print's edges."""
    K = table.shape[0]
    terms = [table[k, s] for k, s in zip(ks, starts)]
    if steps:
        for i, (k, s) in enumerate(zip(ks, starts)):
            if i == 0:
                terms.append(lt[k, s])
            elif ks[i - 1] != k:
                terms.append(lt[k if ks[i - 1] > k else K + k, s])
            if i == len(ks) - 1:
                terms.append(rt[k, s])
            elif ks[i + 1] != k:
                terms.append(rt[k if ks[i + 1] > k else K + k, s])
    return math.fsum(terms)


def layout_model_error(
    grid: np.ndarray,
    layout: Layout,
    *,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
    viewing=None,
) -> tuple[float, dict[int, float]]:
    """Total error of ``layout``'s elements and of each regular lenticular of ``layout.regular_error``
    under ``error_model`` (each element's pixels solved by that model), on ``grid`` (U, rows, n, C).

    How a layout solved with one model scores under the other (``psnr.json`` reports both).
    """
    grid = _check_grid(grid)
    check_error_model(error_model, transfer)
    U, rows, n, C = grid.shape
    regular = tuple(sorted(layout.regular_error))
    widths_used = {int(w) for w in np.unique(layout.widths)}
    tables, _, _, _ = width_tables(tuple(sorted(widths_used | {1})), regular, U)
    all_widths, width_ptr, bin_ptr, bin_u, bin_wt = tables
    tt = transfer_tables(all_widths, U, error_model, transfer, viewing)
    index = {int(w): i for i, w in enumerate(all_widths)}
    xc, ref, pe = np.empty((C, U, n)), np.empty(C), np.empty(n + 1)
    table = np.empty((all_widths.size, n))
    max_w = int(all_widths.max())
    pu, xbar, pv, gv = np.empty((C, U, n + 1)), np.empty((C, U)), np.empty((C, max_w)), np.empty(scratch_size(max_w, U))
    lt, rt = np.zeros((2 * table.shape[0], n)), np.zeros((2 * table.shape[0], n))  # beside deeper / shallower
    steps = tt is not None and bool(tt.steps[0])
    adaptive = np.zeros(rows)
    reg = np.zeros((rows, len(regular)))
    for r in range(rows):
        centre_with_energy(np.ascontiguousarray(grid[:, r : r + 1]), 0, xc, ref, pe)
        if tt is None:
            exact_error_table(xc, all_widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, table)
        else:
            optics_error_table(xc, ref, all_widths, tt, pe, pu, xbar, pv, gv, table, False, 0.5, table, lt, rt)
        w_row = layout.scanline_widths(r).astype(np.int64)
        starts = np.concatenate(([0], np.cumsum(w_row)[:-1]))
        adaptive[r] = sequence_error(table, lt, rt, [index[int(w)] for w in w_row], starts, steps)
        for i, w in enumerate(regular):
            line = [w] * (n // w) + [1] * (n % w)
            reg[r, i] = sequence_error(
                table, lt, rt, [index[v] for v in line], np.concatenate(([0], np.cumsum(line)[:-1])), steps
            )
    return math.fsum(adaptive), {w: math.fsum(reg[:, i]) for i, w in enumerate(regular)}
