"""The printed lens surface: the designed sag as a PolyJet printer builds it.

A PolyJet printer rasterises the lens into voxel columns ``voxel_mm`` wide (its lateral
resolution) and fills each column with a whole number of ``layer_mm`` layers: the raw print is a
staircase, ``h_i = layer * round(sag(x_i) / layer)`` over column ``i`` (``x_i`` its centre).

The jetted droplets are liquid for a moment before the UV lamp cures them, and surface tension
levels them. Thin-film levelling damps a surface ripple of wavenumber ``k`` at a rate that grows
as ``k**4`` (Orchard 1962), so the layer steps (wavelengths of a few voxels) level out long before
the lens shape (wavelengths of millimetres) changes. The model therefore keeps the designed shape
and smooths only the quantisation residual, with a Gaussian of standard deviation
``smoothing_mm`` (the levelling length, set in the print profile as
``[printer] surface_smoothing_mm``):

    printed(x) = sag(x) + (G_smoothing * (staircase - sag))(x)

Beyond the aperture the residual is taken as zero (the neighbours on design on average).
``smoothing_mm = 0`` is the raw staircase; as ``smoothing_mm`` grows the printed surface converges
to the designed one (the residual has zero local mean: it rounds to the nearest layer); the slope
never spikes (a Gaussian-smoothed step of one layer has slope at most
``layer / (smoothing * sqrt(2 pi))``). An optional rms roughness (``surface_roughness_rms_mm``) adds
a deterministic random ripple, correlated over the same length.

The levelling length is not published for the Objet500; the shipped profile's value is an
assumption (one lateral voxel) that ``lenticad calibrate``'s lens test strip lets a shop measure.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .surfaces import Polyline, Surface

#: Nodes per voxel column of the printed polyline (risers of the raw staircase are this fine).
NODES_PER_VOXEL = 8


@dataclass(frozen=True)
class PrintedSurfaceModel:
    """How a printer turns a designed sag into a surface (all lengths in mm)."""

    layer_mm: float
    voxel_mm: float
    smoothing_mm: float = 0.0
    roughness_rms_mm: float = 0.0

    def __post_init__(self):
        for name in ("layer_mm", "voxel_mm"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a finite length > 0 mm, got {v}")
        for name in ("smoothing_mm", "roughness_rms_mm"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite length >= 0 mm, got {v}")

    @classmethod
    def from_profile(cls, profile) -> PrintedSurfaceModel:
        """The model of a :class:`~lenticad.profiles.PrintProfile` (``[printer]`` section)."""
        return cls(
            profile.layer_mm, profile.voxel_xy_mm, profile.surface_smoothing_mm, profile.surface_roughness_rms_mm
        )

    def key(self) -> tuple[float, float, float, float]:
        """A hashable identity (memoised landing tables are keyed by it)."""
        return (self.layer_mm, self.voxel_mm, self.smoothing_mm, self.roughness_rms_mm)


def staircase_mm(
    sag: np.ndarray, x_mm: np.ndarray, half_width_mm: float, model: PrintedSurfaceModel, designed: Surface
) -> np.ndarray:
    """(N,) raw printed height at ``x_mm``: the designed sag at the centre of each point's voxel
    column, rounded to whole layers (columns start at the aperture's left edge ``-half_width_mm``)."""
    v = model.voxel_mm
    columns = max(1, int(math.ceil(2 * half_width_mm / v - 1e-9)))
    col = np.clip(np.floor((x_mm + half_width_mm) / v), 0, columns - 1)
    centre = np.minimum(-half_width_mm + (col + 0.5) * v, half_width_mm)
    return np.round(designed.sag(centre) / model.layer_mm) * model.layer_mm


def _roughness(x_mm: np.ndarray, sigma_nodes: float, rms_mm: float, seed_text: str) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    seed = int.from_bytes(hashlib.sha256(seed_text.encode()).digest()[:8], "little")
    noise = np.random.default_rng(seed).standard_normal(x_mm.size)
    if sigma_nodes > 0:
        noise = gaussian_filter1d(noise, sigma_nodes, mode="nearest")
    noise -= noise.mean()
    rms = float(np.sqrt(np.mean(noise**2)))
    return noise * (rms_mm / rms) if rms > 0 else noise


def printed_surface(designed: Surface, half_width_mm: float, model: PrintedSurfaceModel) -> Polyline:
    """The surface ``model`` prints for ``designed`` over ``|x| <= half_width_mm``, as a polyline.

    Nodes are ``voxel_mm / NODES_PER_VOXEL`` apart, aligned with the voxel columns (a raw riser is one
    node spacing wide). Parameters and result are in mm, sag measured downwards from the vertex.
    """
    from scipy.ndimage import gaussian_filter1d

    r = float(half_width_mm)
    h = model.voxel_mm / NODES_PER_VOXEL
    count = int(math.ceil(2 * r / h)) + 1
    xs = np.linspace(-r, r, count)
    sag = designed.sag(xs)
    raw = staircase_mm(sag, xs, r, model, designed)
    step = xs[1] - xs[0]
    if model.smoothing_mm > 0:
        residual = gaussian_filter1d(raw - sag, model.smoothing_mm / step, mode="constant", cval=0.0, truncate=5.0)
        printed = sag + residual
    else:
        # the raw staircase: flat over each column, risers one node wide at the column edges
        printed = raw
    if model.roughness_rms_mm > 0:
        corr = max(model.smoothing_mm, model.voxel_mm) / step
        printed = printed + _roughness(xs, corr, model.roughness_rms_mm, f"{r!r}:{model.key()!r}")
    return Polyline(tuple(xs.tolist()), tuple(printed.tolist()))


def printed_sag_mm(designed: Surface, half_width_mm: float, model: PrintedSurfaceModel, x_mm: np.ndarray) -> np.ndarray:
    """(N,) the printed surface's sag (mm, downwards from the vertex) at ``x_mm`` (linear between nodes)."""
    return printed_surface(designed, half_width_mm, model).sag(x_mm)


def fit_surface_smoothing(
    x_mm: np.ndarray,
    measured_sag_mm: np.ndarray,
    designed: Surface,
    half_width_mm: float,
    layer_mm: float,
    voxel_mm: float,
    *,
    max_smoothing_mm: float | None = None,
) -> tuple[float, float, float]:
    """The levelling length that best explains a measured lens profile.

    ``x_mm`` (N,) across one printed lens, from its centre (the vertex) and ``measured_sag_mm`` (N,)
    its depth below the vertex (a profilometer trace, any constant offset: it is fitted). Returns
    ``(smoothing_mm, rms residual mm, rms residual of the designed surface mm)``: the
    :class:`PrintedSurfaceModel` smoothing minimising the rms difference (bounded scalar search over
    [0, ``max_smoothing_mm``], default 10 voxels), the residual there, and the designed sag's for
    comparison (a smoothing that explains the trace no better than the design means the trace
    cannot tell the layers apart). Raises ValueError for a trace too short to tell (fewer than 8 distinct x, or
    less than half the lens) and when the best fit is the search limit (then it is not a measurement).
    """
    from scipy.optimize import minimize_scalar

    x = np.asarray(x_mm, dtype=np.float64)
    z = np.asarray(measured_sag_mm, dtype=np.float64)
    if x.ndim != 1 or x.shape != z.shape or x.size < 8:
        raise ValueError(f"expected two columns of the same length >= 8, got {x.shape} and {z.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise ValueError("the measured profile holds NaN or infinite values")
    if np.any(np.abs(x) > half_width_mm + 1e-9):
        raise ValueError(f"x_mm reaches beyond the lens (|x| <= {half_width_mm:g} mm from its centre)")
    distinct = np.unique(np.round(x, 9))
    span = float(distinct[-1] - distinct[0]) if distinct.size else 0.0
    if distinct.size < 8 or span < half_width_mm:
        raise ValueError(
            f"the trace covers {distinct.size} distinct x over {span:g} mm; trace at least half the lens "
            f"({half_width_mm:g} mm of its {2 * half_width_mm:g} mm) at 8 or more points"
        )

    def rms(model_sag: np.ndarray) -> float:
        d = z - model_sag
        return float(np.sqrt(np.mean((d - d.mean()) ** 2)))  # the offset is fitted

    def cost(s: float) -> float:
        return rms(printed_sag_mm(designed, half_width_mm, PrintedSurfaceModel(layer_mm, voxel_mm, s), x))

    hi = max_smoothing_mm if max_smoothing_mm is not None else 10 * voxel_mm
    grid = np.linspace(0.0, hi, 41)  # a coarse scan first: the cost need not be unimodal near 0
    costs = [cost(s) for s in grid]
    i = int(np.argmin(costs))
    lo_b, hi_b = grid[max(0, i - 1)], grid[min(grid.size - 1, i + 1)]
    res = minimize_scalar(cost, bounds=(lo_b, hi_b), method="bounded", options={"xatol": 1e-6})
    best = float(res.x) if res.fun <= costs[i] else float(grid[i])
    if best >= 0.999 * hi:
        raise ValueError(
            f"the fit ran to its search limit ({hi:g} mm of levelling, {hi / voxel_mm:g} voxels): the trace is "
            "smoother than any levelling the model explains (a filtered trace, or the wrong lens width?); no value "
            "to put in the profile"
        )
    return best, cost(best), rms(designed.sag(x))
