"""Colour pixels from a palette of resins: the mix each target colour needs, and its halftone at the voxel pitch.

A colour PolyJet printer places one material per voxel (cyan, magenta, yellow, black, white, ...; 600 dpi in x and
y). A pixel of the print is a footprint of ``h × w`` voxels; its colour is the area average of the voxels' colours
(the Neugebauer model with one primary per material and no overprint, Yule–Nielsen ``n = 1``: light scattered
sideways between voxels is not modelled — an assumption to calibrate).

* :func:`mix_for` — the palette weights (area fractions, summing to 1) whose average is nearest each target colour
  in linear RGB (non-negative least squares with the sum held at 1); a target outside the palette's gamut gets the
  nearest in-gamut mix and is flagged.
* :func:`halftone` — every pixel's footprint filled with materials by ordered dithering over a low-discrepancy
  mask (:func:`dither_thresholds`), seeded: each material's voxel count is its weight times the footprint within
  one voxel, and every run of columns a lens images holds close to the same mix (checked in
  ``tests/fabricate/test_halftone.py``).

Nothing here knows lenses: the solve and the trace ask for the colours, this module for the voxels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Weight of the sum-to-one row in the mix's least squares (against colour residuals of order 1)
_SUM_WEIGHT = 1e3
#: A mix whose colour misses its target by more than this (linear RGB, Euclidean) is out of gamut
GAMUT_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Palette:
    """The printer's materials: ``names`` (P,) and ``linear_rgb`` (P, 3), each material's colour as a full-coverage
    patch (linear RGB reflectance front-lit over the white base, in [0, 1])."""

    names: tuple[str, ...]
    linear_rgb: np.ndarray

    def __post_init__(self) -> None:
        rgb = np.asarray(self.linear_rgb, dtype=np.float64)
        if rgb.ndim != 2 or rgb.shape != (len(self.names), 3):
            raise ValueError(f"palette: linear_rgb shaped {rgb.shape}, expected ({len(self.names)}, 3)")
        if not (np.all(np.isfinite(rgb)) and np.all((rgb >= 0) & (rgb <= 1))):
            raise ValueError("palette: linear_rgb must hold colours in [0, 1]")
        object.__setattr__(self, "linear_rgb", rgb)


def mix_for(target_linear: np.ndarray, palette: Palette) -> tuple[np.ndarray, np.ndarray]:
    """(weights (..., P) summing to 1, out_of_gamut (...) bool) for targets (..., 3) in linear RGB: the area
    fractions of the palette's materials whose average colour is nearest each target."""
    from scipy.optimize import nnls

    t = np.asarray(target_linear, dtype=np.float64)
    flat = t.reshape(-1, 3)
    A = np.vstack([palette.linear_rgb.T, np.full((1, len(palette.names)), _SUM_WEIGHT)])
    weights = np.empty((flat.shape[0], len(palette.names)))
    for i, colour in enumerate(flat):
        w, _ = nnls(A, np.concatenate([colour, [_SUM_WEIGHT]]))
        weights[i] = w / w.sum()
    miss = np.linalg.norm(weights @ palette.linear_rgb - flat, axis=1) > GAMUT_TOLERANCE
    return weights.reshape(t.shape[:-1] + (len(palette.names),)), miss.reshape(t.shape[:-1])


def dither_thresholds(shape: tuple[int, int]) -> np.ndarray:
    """(h, w) thresholds ``(rank + 1/2) / (h w)`` of an ordered-dither mask over a pixel's footprint: the voxels
    ranked by the R2 low-discrepancy sequence ``frac(x / g + y / g²)`` (``g`` the plastic number), so that the
    thresholds are exactly evenly spaced and every run of rows or columns holds a well-spread share of them."""
    h, w = shape
    g = 1.32471795724474602596
    y, x = np.mgrid[0:h, 0:w]
    tau = np.mod(x / g + y / (g * g), 1.0)
    ranks = np.empty(h * w)
    ranks[np.argsort(tau, axis=None, kind="stable")] = np.arange(h * w)
    return ((ranks + 0.5) / (h * w)).reshape(h, w)


def halftone_pixel(
    weights: np.ndarray, shape: tuple[int, int], rng: np.random.Generator, mask: np.ndarray | None = None
) -> np.ndarray:
    """(h, w) material index of every voxel of one pixel's footprint for the mix ``weights`` (P,): ordered
    dithering over ``mask`` (:func:`dither_thresholds` of ``shape``, made here when not given), each material a
    run of thresholds as long as its weight, the mask shifted by a seeded random offset (mod 1) so that equal mixes
    side by side do not halftone alike. Each material's voxel count is its weight times the footprint within one
    voxel."""
    mask = dither_thresholds(shape) if mask is None else mask
    return _dithered(weights, np.mod(mask + rng.random(), 1.0))


def _dithered(weights: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(..., h, w) the material of each threshold ``tau`` (..., h, w) under the mixes ``weights`` (..., P): the
    number of cumulative weights (the last one excepted: rounding gives it every threshold past the others) at or
    below it."""
    edges = np.cumsum(weights, axis=-1)[..., :-1]
    return np.sum(tau[..., None] >= edges[..., None, None, :], axis=-1).astype(np.int64)


def halftone(weights: np.ndarray, shape: tuple[int, int], seed: int = 0) -> np.ndarray:
    """(rows * h, n * w) material index of every voxel for the mixes ``weights`` (rows, n, P), each pixel a
    footprint of ``shape`` = (h, w) voxels (rows along the print's y, columns along x), reproducible from ``seed``:
    every pixel's mask shifted by its own offset (drawn in row-major order, as :func:`halftone_pixel` draws them)."""
    rows, n, _ = weights.shape
    h, w = shape
    if h < 1 or w < 1:
        raise ValueError(f"halftone: a pixel's footprint must hold at least one voxel, got {shape}")
    shift = np.random.default_rng(seed).random((rows, n))
    tau = np.mod(dither_thresholds(shape)[None, None] + shift[:, :, None, None], 1.0)
    return _dithered(weights, tau).transpose(0, 2, 1, 3).reshape(rows * h, n * w)
