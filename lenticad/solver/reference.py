"""The plainest correct implementation of the error and the dynamic program.

Used to check the fast solver (tests) and to measure what its speed buys (benchmarks). Every lens
error is computed from scratch with the two-pass formula (mean first, then squared deviations),
so it shares no code and no cancellation with :mod:`lenticad.solver.errors`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def bin_overlaps(angular_samples: int, width: int) -> np.ndarray:
    """(width, U) overlap of angular bin ``j`` = [j·U/w, (j+1)·U/w) with sample ``u`` = [u, u+1)."""
    U = angular_samples
    edges = np.arange(width + 1) * (U / width)
    lo = np.maximum(edges[:-1, None], np.arange(U)[None, :])
    hi = np.minimum(edges[1:, None], np.arange(U)[None, :] + 1)
    return np.clip(hi - lo, 0.0, None)


def lens_error(epi: np.ndarray, start: int, width: int) -> tuple[float, np.ndarray]:
    """Exact error and bin means of one lens, computed from scratch.

    Parameters
    ----------
    epi : (U, n, C) array
    start, width : int
        The lens covers columns [start, start+width).

    Returns
    -------
    error : float
    means : (width, C) float64
    """
    x = np.asarray(epi, dtype=np.float64)[:, start : start + width]  # (U, w, C)
    o = bin_overlaps(x.shape[0], width)  # (w_bins, U)
    weights = o.sum(axis=1) * width  # total weight per bin (= U)
    means = np.einsum("ju,uxc->jc", o, x) / weights[:, None]
    dev = x[None, :, :, :] - means[:, None, None, :]  # (j, U, w, C)
    err = float(np.einsum("ju,juxc->", o, dev * dev))
    return err, means


def layout_error(epi: np.ndarray, widths: Sequence[int]) -> float:
    """Total exact error of a scanline layout, from scratch. ``epi`` (U, n, C)."""
    start = 0
    total = 0.0
    for w in widths:
        total += lens_error(epi, start, int(w))[0]
        start += int(w)
    if start != np.asarray(epi).shape[1]:
        raise ValueError(f"widths sum to {start}, the EPI has {np.asarray(epi).shape[1]} columns")
    return total


def naive_distribute_scanline(epi: np.ndarray, widths: Sequence[int]) -> tuple[list[int], float]:
    """Algorithm 1 in plain Python: every lens error from scratch, memoised DP, narrowest-first ties.

    ``epi`` (U, n, C). Returns the widths left to right and the minimum error.
    """
    epi = np.asarray(epi, dtype=np.float64)
    if epi.ndim == 2:
        epi = epi[:, :, None]
    n = epi.shape[1]
    cands = sorted(set(int(w) for w in widths))
    cost = [0.0] + [np.inf] * n
    choice = [0] * (n + 1)
    for e in range(1, n + 1):
        for w in cands:
            if w <= e and np.isfinite(cost[e - w]):
                c = cost[e - w] + lens_error(epi, e - w, w)[0]
                if c < cost[e]:
                    cost[e] = c
                    choice[e] = w
    out = []
    e = n
    while e > 0:
        out.append(choice[e])
        e -= choice[e]
    return out[::-1], cost[n]
