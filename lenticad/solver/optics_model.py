"""The optics-aware error of a lens: what a viewer sees through the lens that will be built.

The paper's (pinhole) model lets bin ``j`` of a lens show exactly the mean of its rays. A real lens
blurs: a viewer in angular sample ``u`` receives from the lens the blend ``(M p)[u]`` of its pixel
values ``p`` (bin order), with ``M`` the lens's transfer matrix (U × w) traced by
:func:`lenticad.solver.landing.transfer_matrix` (aberrations, crosstalk between the views inside the
lens, light lost at the rim, and with a printer model the printed surface). The error of a lens
over columns ``[s, s+w)`` of an EPI ``x`` (U × n × C) is that of the pixels that will be printed:

    err(s, w) = sum_col sum_u sum_c (x[u, col, c] - (M p_c)[u])**2
              = spatial(s, w) + w * sum_u sum_c (xbar[u, c] - (M p_c)[u])**2

with ``xbar`` the mean over the lens's columns and ``spatial`` the spread of the rays about it (the
part no pixel value can remove). The pixels ``p`` minimise

    ||xbar_c - M p_c||**2 + lam * ||p_c - m_c||**2     subject to 0 <= p <= 1

(``m`` the pinhole bin means, ``lam = regularisation * trace(MᵀM) / w``): a small pull towards the
pinhole values keeps the solve well posed where two views land almost identically, and the bound
is the printable range. Where the unconstrained minimiser ``A xbar`` (``A`` precomputed per width)
lies inside the box it is the answer; otherwise a projected Gauss–Seidel solve of the box QP finds
the bounded minimiser. The DP cost is the error (without the regulariser) of exactly these pixels,
so the layout's reported error equals the sum of the DP's costs and the DP stays exactly optimal
for the printed pixels.

With a perfect lens and bins aligned to the samples (``U`` a multiple of ``w``) ``M`` is the bin
indicator, ``p = m`` and the error equals the pinhole error. With fractional bins the pinhole model
charges each sample by its overlap with each bin, while here a sample straddling two pixels sees
their blend: the errors differ by design.

A bare ("no lens") pixel has ``M = 1``: it shows its value at every angle, as in the pinhole model.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .errors import angular_bins

#: Default pull of the pixel solve towards the pinhole bin means (relative to the lens's light).
REGULARISATION = 1e-3
#: Projected Gauss–Seidel: sweeps at most, and the step below which a solve has converged.
MAX_SWEEPS = 500
SWEEP_TOL = 1e-13


class TransferTables(NamedTuple):
    """Per-width matrices of the optics model, flattened row-major (width index ``k`` as in the DP).

    ``M[mat_ptr[k]:mat_ptr[k+1]]`` is M_kᵀ (w, U); ``A`` holds Aᵀ (U, w) at the same offsets
    (unconstrained solve ``p = A xbar``) and ``G`` the (w, U) gradient matrix (``g = G xbar``); the
    transposes make the compiled loops run along contiguous memory (axpy form, which vectorises).
    ``H[sq_ptr[k]:sq_ptr[k+1]]`` is the (w, w) Hessian ``MᵀM + lam I``. ``SL`` and ``SR`` hold the
    (w, U) transposes of the parts of M landing on the left / right neighbour (zero without spill
    information); ``steps`` is 1 when some lens spills, so the DP charges width steps.
    """

    mat_ptr: np.ndarray
    M: np.ndarray
    A: np.ndarray
    G: np.ndarray
    sq_ptr: np.ndarray
    H: np.ndarray
    SL: np.ndarray
    SR: np.ndarray
    steps: np.ndarray  # (1,) int64


def ideal_transfer(angular_samples: int, width: int) -> np.ndarray:
    """(U, w) transfer of a perfect lens: sample ``u`` sees bin ``j`` in proportion to their overlap."""
    _, bin_ptr, bin_u, bin_wt = angular_bins(angular_samples, np.asarray([width]))
    M = np.zeros((angular_samples, width))
    for j in range(width):
        for e in range(bin_ptr[j], bin_ptr[j + 1]):
            M[bin_u[e], j] = bin_wt[e]  # overlap in samples, already a fraction of one sample
    return M


def _bin_means(angular_samples: int, width: int) -> np.ndarray:
    """(w, U) matrix of the pinhole bin means: ``m = B xbar``."""
    return ideal_transfer(angular_samples, width).T * (width / angular_samples)


def build_tables(widths: np.ndarray, angular_samples: int, transfer: dict[int, np.ndarray] | None,
                 regularisation: float = REGULARISATION) -> TransferTables:
    """Tables for every width of ``widths``: ``transfer[w]`` (U, w), the ideal lens where absent
    (and ``ones((U, 1))`` for the bare pixel, width 1)."""
    from scipy.linalg import cho_factor, cho_solve

    U = int(angular_samples)
    mats, As, Gs, Hs, SLs, SRs = [], [], [], [], [], []
    mat_ptr, sq_ptr = [0], [0]
    for w in (int(v) for v in widths):
        SL = SR = np.zeros((U, w))
        if transfer is not None and w in transfer:
            t = transfer[w]
            if hasattr(t, "periodic"):  # a LensTransfer: the spill onto the neighbours too
                M, SL, SR = (np.asarray(a, dtype=np.float64) for a in (t.periodic, t.left, t.right))
            else:
                M = np.asarray(t, dtype=np.float64)
        elif w == 1:
            M = np.ones((U, 1))
        else:
            M = ideal_transfer(U, w)
        for name, a in (("transfer", M), ("left spill", SL), ("right spill", SR)):
            if a.shape != (U, w) or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name} matrix of width {w}: expected finite non-negative ({U}, {w}), got {a.shape}")
        MtM = M.T @ M
        lam = regularisation * max(float(np.trace(MtM)) / w, 1e-12)
        H = MtM + lam * np.eye(w)
        G = M.T + lam * _bin_means(U, w)
        A = cho_solve(cho_factor(H), G)
        mats.append(np.ascontiguousarray(M.T).ravel())
        SLs.append(np.ascontiguousarray(SL.T).ravel())
        SRs.append(np.ascontiguousarray(SR.T).ravel())
        As.append(np.ascontiguousarray(A.T).ravel())
        Gs.append(G.ravel())
        Hs.append(H.ravel())
        mat_ptr.append(mat_ptr[-1] + U * w)
        sq_ptr.append(sq_ptr[-1] + w * w)
    cat = lambda xs: np.ascontiguousarray(np.concatenate(xs)) if xs else np.zeros(0)  # noqa: E731
    steps = int(any(np.any(a > 0) for a in SLs + SRs))
    return TransferTables(np.asarray(mat_ptr, np.int64), cat(mats), cat(As), cat(Gs), np.asarray(sq_ptr, np.int64),
                          cat(Hs), cat(SLs), cat(SRs), np.asarray([steps], np.int64))


def empty_tables() -> TransferTables:
    """Placeholder tables for the pinhole model (the compiled solver takes the arguments either way)."""
    z = np.zeros(1)
    return TransferTables(np.zeros(1, np.int64), z, z, z, np.zeros(1, np.int64), z, z, z, np.zeros(1, np.int64))


@numba.njit(cache=True, nogil=True)
def lens_solve(xbar, k, w, tt_mat_ptr, tt_M, tt_A, tt_G, tt_sq_ptr, tt_H, tt_SL, tt_SR, tt_steps, p, g):  # pragma: no cover
    """Bounded pixel values ``p`` (C, >= w) of one lens from its column mean ``xbar`` (C, U).

    Returns ``(residual, left, right)``: ``sum_c sum_u (xbar - M p)**2`` (the angular residual of one
    column) and, with spill tables, how much it grows when the light landing on the left / right
    neighbour is the backlight (1) instead of a same-width neighbour's copy of these pixels.
    ``g`` (>= w + 3U,) is scratch.
    """
    C, U = xbar.shape
    m0 = tt_mat_ptr[k]
    h0 = tt_sq_ptr[k]
    total = 0.0
    left = 0.0
    right = 0.0
    r0 = w
    l0 = w + U
    q0 = w + 2 * U
    for c in range(C):
        for j in range(w):
            p[c, j] = 0.0
        for u in range(U):  # p += Aᵀ[u] * xbar[u]  (axpy along contiguous rows of Aᵀ)
            x = xbar[c, u]
            row = m0 + u * w
            for j in range(w):
                p[c, j] += tt_A[row + j] * x
        inside = True
        for j in range(w):
            if not (0.0 <= p[c, j] <= 1.0):
                inside = False
        if not inside:
            # projected Gauss-Seidel on 1/2 pᵀHp - gᵀp over the box [0, 1]^w, from the clipped solution
            for j in range(w):
                acc = 0.0
                row = m0 + j * U
                for u in range(U):
                    acc += tt_G[row + u] * xbar[c, u]
                g[j] = acc
                v = p[c, j]
                p[c, j] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else (v if v == v else 0.5))
            for _ in range(MAX_SWEEPS):
                change = 0.0
                for j in range(w):
                    hj = h0 + j * w
                    r = g[j]
                    for i in range(w):
                        if i != j:
                            r -= tt_H[hj + i] * p[c, i]
                    v = r / tt_H[hj + j]
                    v = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
                    d = abs(v - p[c, j])
                    if d > change:
                        change = d
                    p[c, j] = v
                if change <= SWEEP_TOL:
                    break
        for u in range(U):
            g[r0 + u] = xbar[c, u]
        for j in range(w):  # r -= Mᵀ[j] * p[j]  (axpy along contiguous rows of Mᵀ)
            pj = p[c, j]
            row = m0 + j * U
            for u in range(U):
                g[r0 + u] -= tt_M[row + u] * pj
        for u in range(U):
            total += g[r0 + u] * g[r0 + u]
        if tt_steps[0]:
            for u in range(U):
                g[l0 + u] = 0.0
                g[q0 + u] = 0.0
            for j in range(w):  # the periodic copies' light on each side: SL p, SR p
                pj = p[c, j]
                row = m0 + j * U
                for u in range(U):
                    g[l0 + u] += tt_SL[row + u] * (pj - 1.0)
                    g[q0 + u] += tt_SR[row + u] * (pj - 1.0)
            for u in range(U):
                # the backlight replaces the copy: seen - S p + S 1, residual r + S (p - 1)
                a = g[r0 + u] + g[l0 + u]
                b = g[r0 + u] + g[q0 + u]
                left += a * a - g[r0 + u] * g[r0 + u]
                right += b * b - g[r0 + u] * g[r0 + u]
    return total, left, right


@numba.njit(cache=True, nogil=True)
def optics_error_table(xc, ref, widths, tt_mat_ptr, tt_M, tt_A, tt_G, tt_sq_ptr, tt_H, tt_SL, tt_SR, tt_steps,
                       pe, pu, xbar, p, g, out, weighted, spatial_weight, wout, lout, rout):  # pragma: no cover
    """Optics-model error of every lens (width index ``k``, start ``s``) into ``out`` (K, n).

    ``xc`` (C, U, n) is the centred scanline and ``ref`` (C,) its centring values; ``pe`` its
    :func:`~lenticad.solver.errors.energy_prefix`. Scratch: ``pu`` (C, U, n+1), ``xbar`` (C, U),
    ``p`` (C, max w), ``g`` (max w + 3U,). With ``weighted`` also ``wout`` (K, n) =
    ``2a * spatial + 2(1 - a) * angular`` (``a = 0.5`` is the plain error). With spill tables ``lout`` /
    ``rout`` (K, n) receive what the lens's error grows by when its left / right neighbour has another
    width or is the print's edge (:func:`lens_solve`; zero for bare pixels).
    """
    C, U, n = xc.shape
    column_prefix(xc, pu)
    for k in range(widths.shape[0]):
        w = widths[k]
        row = out[k]
        for s in range(n):
            row[s] = np.inf
            if weighted:
                wout[k, s] = np.inf
            if tt_steps[0]:
                lout[k, s] = 0.0
                rout[k, s] = 0.0
        if w > n:
            continue
        inv_w = 1.0 / w
        for s in range(n - w + 1):
            spatial = pe[s + w] - pe[s]
            for c in range(C):
                for u in range(U):
                    S = pu[c, u, s + w] - pu[c, u, s]
                    spatial -= S * S * inv_w
                    xbar[c, u] = S * inv_w + ref[c]
            if spatial < 0.0:
                spatial = 0.0
            res, dl, dr = lens_solve(xbar, k, w, tt_mat_ptr, tt_M, tt_A, tt_G, tt_sq_ptr, tt_H, tt_SL, tt_SR, tt_steps,
                                     p, g)
            angular = w * res
            row[s] = spatial + angular
            if tt_steps[0]:
                lout[k, s] = w * dl
                rout[k, s] = w * dr
            if weighted:
                wout[k, s] = 2.0 * spatial_weight * spatial + 2.0 * (1.0 - spatial_weight) * angular


@numba.njit(cache=True, nogil=True)
def column_prefix(xc, pu):  # pragma: no cover - compiled
    """``pu[c, u, i]`` (C, U, n+1) = sum of ``xc[c, u, :i]`` (the centred scanline (C, U, n))."""
    C, U, n = xc.shape
    for c in range(C):
        for u in range(U):
            run = 0.0
            pu[c, u, 0] = 0.0
            for col in range(n):
                run += xc[c, u, col]
                pu[c, u, col + 1] = run


@numba.njit(cache=True, nogil=True)
def optics_lens_pixels(
    pu, ref, start, w, k, tt_mat_ptr, tt_M, tt_A, tt_G, tt_sq_ptr, tt_H, tt_SL, tt_SR, tt_steps, xbar, p, g, out
):  # pragma: no cover - compiled
    """Bounded pixel values of the lens ``[start, start+w)`` into ``out[start + j, c]`` (bin order),
    from the column prefix ``pu`` (:func:`column_prefix`): the same arithmetic as the error table."""
    C, U = xbar.shape
    inv_w = 1.0 / w
    for c in range(C):
        for u in range(U):
            xbar[c, u] = (pu[c, u, start + w] - pu[c, u, start]) * inv_w + ref[c]
    lens_solve(xbar, k, w, tt_mat_ptr, tt_M, tt_A, tt_G, tt_sq_ptr, tt_H, tt_SL, tt_SR, tt_steps, p, g)
    for j in range(w):
        for c in range(C):
            out[start + j, c] = p[c, j]
