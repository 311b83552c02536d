"""Per-lens error tables of one scanline (the box-filter L2 error of paper Section 4.1).

A lens of width ``w`` pixels over columns ``[s, s+w)`` of an EPI with ``U`` angular samples has
``w`` angular bins; bin ``j`` covers ``[j*U/w, (j+1)*U/w)`` of the angular axis, sample ``u``
spanning ``[u, u+1)``. Its pixel for bin ``j`` is the overlap-weighted mean of the rays it covers
and its error the overlap-weighted sum of squared differences over all channels:

    err(s, w) = sum_j sum_c sum_{col in [s,s+w)} sum_u o_ju * (x[u,col,c] - m_jc)**2
              = E(s, w) - sum_j sum_c S_jc**2 / U

with ``o_ju`` the overlap of bin ``j`` and sample ``u``, ``S_jc`` the weighted sum of bin ``j``
(every bin carries total weight ``(U/w) * w = U``) and ``E`` the energy of the lens's rays.

Numerics: the one-pass form above cancels. Each scanline is therefore first centred on one of its
own values per channel (the data value nearest the channel mean; errors are shift invariant, a
constant scanline becomes exactly zero), every sum is float64, prefix sums are taken of the centred
data, and the result is clamped at zero (it can only dip below by rounding).

Spatial/angular weighting (paper, "Spatial vs. Angular Weighting") replaces the 2-D box by two
1-D boxes and blends them with a factor ``a`` in [0, 1]:

    e_spatial(s, w) = sum_u sum_c sum_col (x[u,col,c] - mean_col x[u,.,c])**2     (box along s only)
    e_angular(s, w) = sum_col sum_c sum_j sum_u o_ju (x[u,col,c] - mean_j x[.,col,c])**2  (box along u)
    e_weighted      = a * e_spatial + (1 - a) * e_angular

``a = 0.5`` is the paper's equal weighting; ``a = 1`` only penalises spatial blur (favours narrow
lenses), ``a = 0`` only angular blur (favours wide lenses).
"""

from __future__ import annotations

import numba
import numpy as np

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)


def angular_bins(angular_samples: int, widths: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Overlap weights of every lens bin with the angular samples, as a compressed table.

    Parameters
    ----------
    angular_samples : int
        ``U``, the number of angular samples of the EPI.
    widths : (K,) int array
        Lens widths in pixels.

    Returns
    -------
    width_ptr : (K+1,) int64
        Bins of width ``widths[k]`` are ``width_ptr[k] .. width_ptr[k+1]-1``.
    bin_ptr : (B+1,) int64
        Samples of bin ``b`` are entries ``bin_ptr[b] .. bin_ptr[b+1]-1`` of the next two arrays.
    bin_u : (S,) int64
        Angular sample index of each entry.
    bin_wt : (S,) float64
        Overlap of the bin with that sample, in samples (exact: an integer divided by ``w``).
    """
    U = int(angular_samples)
    width_ptr = [0]
    bin_ptr = [0]
    bin_u: list[int] = []
    bin_wt: list[float] = []
    for w in (int(v) for v in widths):
        for j in range(w):
            lo, hi = j * U, (j + 1) * U  # bin edges times w, exact integers
            for u in range(lo // w, -(-hi // w)):
                overlap = min((u + 1) * w, hi) - max(u * w, lo)
                if overlap > 0:
                    bin_u.append(u)
                    bin_wt.append(overlap / w)
            bin_ptr.append(len(bin_u))
        width_ptr.append(len(bin_ptr) - 1)
    return (
        np.asarray(width_ptr, dtype=np.int64),
        np.asarray(bin_ptr, dtype=np.int64),
        np.asarray(bin_u, dtype=np.int64),
        np.asarray(bin_wt, dtype=np.float64),
    )


@numba.njit(cache=True, nogil=True, fastmath={"nnan", "ninf", "nsz"})
def _min_gap(line, mean, gap):  # pragma: no cover - compiled
    """min(gap, min |line - mean|) over finite data: eight running minima side by side (a vectorised
    reduction; a minimum is exact in any order)."""
    n = line.shape[0]
    lanes = np.full(8, gap)
    n8 = n - n % 8
    for c0 in range(0, n8, 8):
        for i in range(8):
            g = abs(line[c0 + i] - mean)
            lanes[i] = g if g < lanes[i] else lanes[i]
    for col in range(n8, n):
        g = abs(line[col] - mean)
        gap = g if g < gap else gap
    for i in range(8):
        gap = lanes[i] if lanes[i] < gap else gap
    return gap


@numba.njit(cache=True, nogil=True)
def centre_scanline(grid, row, xc, ref):  # pragma: no cover - compiled
    """Copy scanline ``row`` of ``grid`` (U, rows, n, C) into ``xc`` (C, U, n) float64, centred.

    ``ref`` (C,) receives the per-channel reference (the first data value, in (u, column) order,
    nearest the channel mean). Returns False when the scanline holds a NaN or an infinity.
    """
    return centre_with_energy(grid, row, xc, ref, np.empty(0))


@numba.njit(cache=True, nogil=True)
def centre_with_energy(grid, row, xc, ref, pe):  # pragma: no cover - compiled
    """:func:`centre_scanline`, and with ``pe`` of n+1 entries (an empty one: none) its
    :func:`energy_prefix` as well, summed while the centred values are written (the same bits, one pass
    over the copy fewer)."""
    U, _, n, C = grid.shape
    finite = True
    mean = np.zeros(C)
    row_gap = np.empty(U)  # the running minimum distance to the mean after each row
    energy = pe.shape[0] == n + 1
    e = pe[1:]
    if energy:
        e[:] = 0.0
    if C == 3:  # the three channels' sums in registers, each in (u, column) order as below
        m0 = m1 = m2 = 0.0
        for u in range(U):
            src = grid[u, row]
            d0 = xc[0, u]
            d1 = xc[1, u]
            d2 = xc[2, u]
            for col in range(n):
                v0 = np.float64(src[col, 0])
                v1 = np.float64(src[col, 1])
                v2 = np.float64(src[col, 2])
                d0[col] = v0
                d1[col] = v1
                d2[col] = v2
                m0 += v0
                m1 += v1
                m2 += v2
        mean[0] = m0
        mean[1] = m1
        mean[2] = m2
    else:
        for u in range(U):
            for col in range(n):
                for c in range(C):
                    v = np.float64(grid[u, row, col, c])
                    xc[c, u, col] = v
                    mean[c] += v
    for c in range(C):
        mean[c] /= U * n
        ok = np.isfinite(mean[c])
        finite = finite and ok
        best = xc[c, 0, 0]
        if ok:
            gap = abs(best - mean[c])
            for u in range(U):
                row_gap[u] = _min_gap(xc[c, u], mean[c], gap)
                gap = row_gap[u]
            for u in range(U):  # the first value at that distance: in the first row whose minimum reaches it
                if row_gap[u] == gap:
                    line = xc[c, u]
                    for col in range(n):
                        if abs(line[col] - mean[c]) == gap:
                            best = line[col]
                            break
                    break
        ref[c] = best
        for u in range(U):
            line = xc[c, u]
            if energy:  # each column's energy in (channel, sample) order, as energy_prefix sums it
                for col in range(n):
                    v = line[col] - best
                    line[col] = v
                    e[col] += v * v
            else:
                for col in range(n):
                    line[col] -= best
    if energy:
        pe[0] = 0.0
        for col in range(n):
            pe[col + 1] = pe[col] + pe[col + 1]
    return finite


@numba.njit(cache=True, nogil=True)
def energy_prefix(xc, out):  # pragma: no cover - compiled
    """``out[i]`` (n+1,) = energy of columns ``[0, i)`` of the centred scanline ``xc`` (C, U, n)."""
    C, U, n = xc.shape
    out[0] = 0.0
    for col in range(n):
        e = 0.0
        for c in range(C):
            for u in range(U):
                e += xc[c, u, col] * xc[c, u, col]
        out[col + 1] = out[col] + e


@numba.njit(cache=True, nogil=True)
def bin_sums(xc, c, e_lo, e_hi, bin_u, bin_wt, acc):  # pragma: no cover - compiled
    """``acc[col]`` (n,) = overlap-weighted sum of channel ``c`` over one bin's samples (entries
    ``e_lo .. e_hi-1`` of the bin table), for every column at once (vectorised over columns).

    The terms are added one at a time in entry order, ``((w0*x0 + w1*x1) + w2*x2) + ...``; up to four of them
    per pass over the row, so ``acc`` is read and written once per four samples and not once per sample.
    """
    n = acc.shape[0]
    e = e_lo
    first = min(3, e_hi - e_lo)
    if first == 3:
        a0, a1, a2 = bin_wt[e], bin_wt[e + 1], bin_wt[e + 2]
        x0, x1, x2 = xc[c, bin_u[e]], xc[c, bin_u[e + 1]], xc[c, bin_u[e + 2]]
        for col in range(n):
            acc[col] = a0 * x0[col] + a1 * x1[col] + a2 * x2[col]
    elif first == 2:
        a0, a1 = bin_wt[e], bin_wt[e + 1]
        x0, x1 = xc[c, bin_u[e]], xc[c, bin_u[e + 1]]
        for col in range(n):
            acc[col] = a0 * x0[col] + a1 * x1[col]
    else:
        a0 = bin_wt[e]
        x0 = xc[c, bin_u[e]]
        for col in range(n):
            acc[col] = a0 * x0[col]
    e += first
    while e_hi - e >= 4:
        a0, a1, a2, a3 = bin_wt[e], bin_wt[e + 1], bin_wt[e + 2], bin_wt[e + 3]
        x0, x1, x2, x3 = xc[c, bin_u[e]], xc[c, bin_u[e + 1]], xc[c, bin_u[e + 2]], xc[c, bin_u[e + 3]]
        for col in range(n):
            acc[col] = acc[col] + a0 * x0[col] + a1 * x1[col] + a2 * x2[col] + a3 * x3[col]
        e += 4
    while e < e_hi:
        a0 = bin_wt[e]
        x0 = xc[c, bin_u[e]]
        for col in range(n):
            acc[col] += a0 * x0[col]
        e += 1


#: Prefix-sum chains :func:`exact_error_table` runs side by side (independent additions in flight).
CHAINS = 8


@numba.njit(cache=True, nogil=True)
def _prefix_chains(pre, n):  # pragma: no cover - compiled
    """In place, ``pre[i, col+1] += pre[i, col]`` for ``col < n`` in column order, ``pre[i, 0] = 0``: the
    (CHAINS, n+1) rows, holding each chain's terms at ``1 .. n``, become their prefix sums. Each chain adds in
    column order, so every value is that of its own serial sum. The eight chains advance together (the
    latency of each addition is hidden), two columns per step, each row read and written at one address."""
    r0 = r1 = r2 = r3 = r4 = r5 = r6 = r7 = 0.0
    p0, p1, p2, p3, p4, p5, p6, p7 = pre[0], pre[1], pre[2], pre[3], pre[4], pre[5], pre[6], pre[7]
    for i in range(8):
        pre[i, 0] = 0.0
    half = n // 2
    for h in range(half):
        c = 2 * h + 1
        r0 += p0[c]
        p0[c] = r0
        r0 += p0[c + 1]
        p0[c + 1] = r0
        r1 += p1[c]
        p1[c] = r1
        r1 += p1[c + 1]
        p1[c + 1] = r1
        r2 += p2[c]
        p2[c] = r2
        r2 += p2[c + 1]
        p2[c + 1] = r2
        r3 += p3[c]
        p3[c] = r3
        r3 += p3[c + 1]
        p3[c + 1] = r3
        r4 += p4[c]
        p4[c] = r4
        r4 += p4[c + 1]
        p4[c + 1] = r4
        r5 += p5[c]
        p5[c] = r5
        r5 += p5[c + 1]
        p5[c + 1] = r5
        r6 += p6[c]
        p6[c] = r6
        r6 += p6[c + 1]
        p6[c + 1] = r6
        r7 += p7[c]
        p7[c] = r7
        r7 += p7[c + 1]
        p7[c + 1] = r7
    for c in range(2 * half + 1, n + 1):
        r0 += p0[c]
        p0[c] = r0
        r1 += p1[c]
        p1[c] = r1
        r2 += p2[c]
        p2[c] = r2
        r3 += p3[c]
        p3[c] = r3
        r4 += p4[c]
        p4[c] = r4
        r5 += p5[c]
        p5[c] = r5
        r6 += p6[c]
        p6[c] = r6
        r7 += p7[c]
        p7[c] = r7


@numba.njit(cache=True, nogil=True)
def _box_sums8(pre, w, m, inv_u, row):  # pragma: no cover - compiled
    """``row[s] -= d_i**2 / U`` for the eight chains ``i`` in order, ``d_i = pre[i, s+w] - pre[i, s]``, for
    ``s < m``: vectorised along ``s`` (slices indexed by range() variables, so LLVM sees contiguous rows; an
    index ``s + w`` would carry a wrap-around check and become a gather). A zero chain leaves ``row`` as is."""
    h0, h1, h2, h3 = pre[0, w : w + m], pre[1, w : w + m], pre[2, w : w + m], pre[3, w : w + m]
    h4, h5, h6, h7 = pre[4, w : w + m], pre[5, w : w + m], pre[6, w : w + m], pre[7, w : w + m]
    l0, l1, l2, l3 = pre[0, :m], pre[1, :m], pre[2, :m], pre[3, :m]
    l4, l5, l6, l7 = pre[4, :m], pre[5, :m], pre[6, :m], pre[7, :m]
    out = row[:m]
    for s in range(m):
        v = out[s]
        d = h0[s] - l0[s]
        v -= d * d * inv_u
        d = h1[s] - l1[s]
        v -= d * d * inv_u
        d = h2[s] - l2[s]
        v -= d * d * inv_u
        d = h3[s] - l3[s]
        v -= d * d * inv_u
        d = h4[s] - l4[s]
        v -= d * d * inv_u
        d = h5[s] - l5[s]
        v -= d * d * inv_u
        d = h6[s] - l6[s]
        v -= d * d * inv_u
        d = h7[s] - l7[s]
        v -= d * d * inv_u
        out[s] = v


@numba.njit(cache=True, nogil=True)
def exact_error_table(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, out):  # pragma: no cover
    """Exact box error of every lens (width index ``k``, start ``s``) into ``out`` (K, n).

    Entries with ``s + widths[k] > n`` are ``inf``. ``pe`` is :func:`energy_prefix` of ``xc``.
    Each (bin, channel) pair's column prefix sum is one chain; :data:`CHAINS` of them run side by
    side and their squared box sums leave the energy in (bin, channel) order, as one at a time would.
    """
    table_with_scratch(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, out, np.empty((CHAINS, xc.shape[2] + 1)))


@numba.njit(cache=True, nogil=True)
def table_with_scratch(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, out, pre):  # pragma: no cover
    """:func:`exact_error_table` with its scratch ``pre`` (CHAINS, n+1) handed in: a thread solving many
    scanlines allocates it once, not once per scanline. Each chain's bin sums are written where its prefix
    sums will be (``pre[i, 1:]``) and summed up in place; a short last group of chains runs with zero chains
    beside it (its unused rows are zero), at the cost of a full group and not of one chain at a time."""
    C, U, n = xc.shape
    inv_u = 1.0 / U
    for k in range(widths.shape[0]):
        w = widths[k]
        row = out[k]
        if w > n:
            row[:] = np.inf
            continue
        m = n - w + 1
        hi = pe[w : w + m]
        lo = pe[:m]
        for s in range(m):
            row[s] = hi[s] - lo[s]
        row[m:] = np.inf
        chains = w * C  # chain q: bin width_ptr[k] + q // C, channel q % C
        for q0 in range(0, chains, CHAINS):
            g = min(CHAINS, chains - q0)
            for i in range(g):
                b = width_ptr[k] + (q0 + i) // C
                bin_sums(xc, (q0 + i) % C, bin_ptr[b], bin_ptr[b + 1], bin_u, bin_wt, pre[i, 1:])
            for i in range(g, CHAINS):
                pre[i, :] = 0.0
            _prefix_chains(pre, n)
            if g >= 6:  # the eight box sums (zero past g) leave row[s] in chain order, in one pass over the row
                _box_sums8(pre, w, m, inv_u, row)
            else:
                for i in range(g):
                    hi = pre[i, w : w + m]  # slices indexed by range() variables: no wrap-around checks
                    lo = pre[i, :m]
                    for s in range(m):
                        d = hi[s] - lo[s]
                        row[s] -= d * d * inv_u
        for s in range(n - w + 1):
            if row[s] < 0.0:
                row[s] = 0.0
            if w == 1 and U == 1:  # one sample shown by one pixel: exactly zero (the prefix form rounds)
                row[s] = 0.0


@numba.njit(cache=True, nogil=True)
def column_prefix(xc, pu):  # pragma: no cover - compiled
    """``pu[c, u, i]`` (C, U, n+1) = sum of ``xc[c, u, :i]`` (the centred scanline (C, U, n)), each row summed
    in column order; :data:`CHAINS` rows at a time side by side (:func:`_prefix_chains`), the rest one by one."""
    C, U, n = xc.shape
    rows = pu.reshape((C * U, n + 1))
    src = xc.reshape((C * U, n))
    full = C * U - (C * U) % CHAINS
    for r in range(C * U):  # element by element: an array-to-slice copy compiles numba's shape-mismatch error
        line = rows[r]
        srow = src[r]
        for col in range(n):
            line[col + 1] = srow[col]
    for r0 in range(0, full, CHAINS):
        _prefix_chains(rows[r0 : r0 + CHAINS], n)
    for r in range(full, C * U):
        run = 0.0
        line = rows[r]
        line[0] = 0.0
        for col in range(1, n + 1):
            run += line[col]
            line[col] = run


@numba.njit(cache=True, nogil=True)
def weighted_error_table(
    xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, spatial_weight, out, pu, acc, pg
):  # pragma: no cover
    """Spatial/angular weighted error ``a*e_spatial + (1-a)*e_angular`` into ``out`` (K, n).

    Scratch: ``pu`` (C, U, n+1), ``acc`` (n,), ``pg`` (n+1,) float64, allocated by the caller.
    """
    C, U, n = xc.shape
    inv_u = 1.0 / U
    column_prefix(xc, pu)  # prefix along columns of every (c, u) row: the spatial 1-D boxes
    for k in range(widths.shape[0]):
        w = widths[k]
        row = out[k]
        if w > n:
            row[:] = np.inf
            continue
        m = n - w + 1
        inv_w = 1.0 / w
        # e_spatial, accumulated in ``row`` (vectorised over s)
        for s in range(m):
            row[s] = 0.0
        for c in range(C):
            for u in range(U):
                hi = pu[c, u, w : w + m]  # slices indexed by range() variables: contiguous, vectorised
                lo = pu[c, u, :m]
                for s in range(m):
                    d = hi[s] - lo[s]
                    row[s] += d * d
        pe_hi = pe[w : w + m]
        pe_lo = pe[:m]
        for s in range(m):
            v = pe_hi[s] - pe_lo[s] - row[s] * inv_w
            row[s] = spatial_weight * (v if v > 0.0 else 0.0)
        # e_angular: per column, sum over bins of (bin sum)^2 * w / U, then windowed
        for col in range(n):
            pg[col + 1] = 0.0
        for b in range(width_ptr[k], width_ptr[k + 1]):
            for c in range(C):
                bin_sums(xc, c, bin_ptr[b], bin_ptr[b + 1], bin_u, bin_wt, acc)
                for col in range(n):
                    pg[col + 1] += acc[col] * acc[col]
        pg[0] = 0.0
        scale = w * inv_u
        run = 0.0
        for col in range(n):
            run += pg[col + 1] * scale
            pg[col + 1] = run
        pg_hi = pg[w : w + m]
        pg_lo = pg[:m]
        for s in range(m):
            ea = pe_hi[s] - pe_lo[s] - (pg_hi[s] - pg_lo[s])
            row[s] += (1.0 - spatial_weight) * (ea if ea > 0.0 else 0.0)
        row[m:] = np.inf


@numba.njit(cache=True, nogil=True)
def lens_pixels(grid, row, ref, start, w, bin_start, bin_ptr, bin_u, bin_wt, out):  # pragma: no cover
    """Pixel values of the lens ``[start, start+w)`` of scanline ``row`` of ``grid`` (U, rows, n, C):
    ``out[start + j, c]`` = mean of bin ``j``.

    Each ray is centred on ``ref`` (C,) as it is read, ``float64(value) - ref[c]``: the value
    :func:`centre_scanline` stores, so the scanline's centred copy need not be kept. ``bin_start`` is the
    index of the lens width's first bin in the bin table.
    """
    U, _, n, C = grid.shape
    inv_u = 1.0 / U
    for j in range(w):
        b = bin_start + j
        if C == 3:  # the three channels' sums side by side, each in (column, entry) order as below
            t0 = t1 = t2 = 0.0
            r0, r1, r2 = ref[0], ref[1], ref[2]
            for col in range(start, start + w):
                for e in range(bin_ptr[b], bin_ptr[b + 1]):
                    wt = bin_wt[e]
                    v = grid[bin_u[e], row, col]
                    t0 += wt * (np.float64(v[0]) - r0)
                    t1 += wt * (np.float64(v[1]) - r1)
                    t2 += wt * (np.float64(v[2]) - r2)
            out[start + j, 0] = t0 * inv_u + ref[0]
            out[start + j, 1] = t1 * inv_u + ref[1]
            out[start + j, 2] = t2 * inv_u + ref[2]
            continue
        for c in range(C):
            total = 0.0
            for col in range(start, start + w):
                for e in range(bin_ptr[b], bin_ptr[b + 1]):
                    total += bin_wt[e] * (np.float64(grid[bin_u[e], row, col, c]) - ref[c])
            out[start + j, c] = total * inv_u + ref[c]


@numba.njit(cache=True, nogil=True)
def centred_lens_pixels(xc, ref, start, w, bin_start, bin_ptr, bin_u, bin_wt, out):  # pragma: no cover
    """:func:`lens_pixels` from the centred scanline ``xc`` (C, U, n) of :func:`centre_scanline` and its
    ``ref`` (C,): the same rays in the same order (``xc`` holds ``float64(value) - ref[c]``), so the same bits,
    read from a copy still in the cache instead of from the grid."""
    C, U, n = xc.shape
    inv_u = 1.0 / U
    for j in range(w):
        b = bin_start + j
        if C == 3:  # the three channels' sums side by side, each in (column, entry) order as below
            t0 = t1 = t2 = 0.0
            for col in range(start, start + w):
                for e in range(bin_ptr[b], bin_ptr[b + 1]):
                    wt = bin_wt[e]
                    u = bin_u[e]
                    t0 += wt * xc[0, u, col]
                    t1 += wt * xc[1, u, col]
                    t2 += wt * xc[2, u, col]
            out[start + j, 0] = t0 * inv_u + ref[0]
            out[start + j, 1] = t1 * inv_u + ref[1]
            out[start + j, 2] = t2 * inv_u + ref[2]
            continue
        for c in range(C):
            total = 0.0
            for col in range(start, start + w):
                for e in range(bin_ptr[b], bin_ptr[b + 1]):
                    total += bin_wt[e] * xc[c, bin_u[e], col]
            out[start + j, c] = total * inv_u + ref[c]
