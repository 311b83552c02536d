"""Calibrating a colour printer's resin model from a printed colour chart.

The chart (``lenticad calibrate --profile polyjet_colour`` writes ``colour_chart.csv``) has one full-coverage patch
of every stack of the colour layer (:meth:`~lenticad.colour_printer.ColourPrinter.stacks`: how many of its layers
each resin fills), under flat clear, lit as the profile says. A measured patch colour then follows
``base * exp(-passes * t/L * sum_k n_k a_k)`` per linear-RGB channel (``base`` the white's reflectance front-lit or
transmittance backlit, ``n_k`` the patch's layers of resin ``k``, ``a_k`` its absorption, ``t/L`` one layer):
its logarithm is linear in ``log(base)`` and the absorptions: a bounded linear least squares per channel on the
logarithms (each patch weighted by its value) starts the fit, which is then made in linear light (where a meter's
error is) by bounded nonlinear least squares (absorptions >= 0; the white resin absorbs nothing by definition);
exact for exact measurements.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Measured values below this (linear) are taken as this before the logarithm (a patch darker than the meter reads)
FLOOR = 1e-4


def chart_stacks(colour, layer_mm: float) -> np.ndarray:
    """(K, P) the layer counts of every patch of the colour chart: one per stack of the colour layer, in
    :meth:`~lenticad.colour_printer.ColourPrinter.stacks` order (patch ``k`` is row ``k``)."""
    return colour.stacks(colour.colour_layers(layer_mm))


def chart_csv(colour, layer_mm: float) -> str:
    """``colour_chart.csv``: a header, then per patch its number and the layers of each halftone resin."""
    names = [m.name for m in colour.halftone_materials]
    rows = ["patch," + ",".join(f"layers_{n}" for n in names)]
    rows += [f"{k}," + ",".join(str(int(c)) for c in row) for k, row in enumerate(chart_stacks(colour, layer_mm))]
    return "\n".join(rows) + "\n"


@dataclass(frozen=True)
class ColourFit:
    """The fitted resin model: ``absorption_per_mm`` (P, 3) per halftone resin and channel, the white's ``base``
    (3,) (reflectance front-lit, transmittance backlit), and the fit's rms residual in linear RGB over ``patches``."""

    absorption_per_mm: np.ndarray
    base: np.ndarray
    rms_linear: float
    patches: int


def fit_colour_model(counts: np.ndarray, measured_linear: np.ndarray, colour, layer_mm: float) -> ColourFit:
    """Fit the absorptions and the white's base of ``colour``'s resins to ``measured_linear`` (K, 3) patch colours
    of chart patches with layer ``counts`` (K, P); raises ValueError when the patches cannot determine them."""
    from scipy.optimize import least_squares, lsq_linear

    counts = np.asarray(counts, dtype=np.float64)
    y = np.log(np.maximum(np.asarray(measured_linear, dtype=np.float64), FLOOR))
    roles = [m.role for m in colour.halftone_materials]
    free = [k for k, r in enumerate(roles) if r != "white"]  # the white absorbs nothing by definition
    layers = colour.colour_layers(layer_mm)
    passes = 2.0 if colour.lighting == "front" else 1.0
    step = passes * colour.colour_layer_mm / layers
    A = np.hstack([np.ones((counts.shape[0], 1)), -step * counts[:, free]])  # [log base, a_k ...]
    if np.linalg.matrix_rank(A) < A.shape[1]:
        raise ValueError(
            f"the {counts.shape[0]} patches do not determine the {len(free)} resins' absorptions and the white "
            "(every resin must vary independently across the chart)"
        )
    lo, hi = np.r_[-np.inf, np.zeros(len(free))], np.full(A.shape[1], np.inf)
    absorption = np.zeros((len(roles), 3))
    base = np.empty(3)
    measured = np.asarray(measured_linear, dtype=np.float64)
    for c in range(3):
        # a start from the logarithms, each patch weighted by its value (d log y = dy / y: a dark patch's log is
        # mostly noise), then the fit itself in linear light, where a meter's error is
        w = np.maximum(measured[:, c], FLOOR)[:, None]
        start = lsq_linear(A * w, y[:, c] * w[:, 0], bounds=(lo, hi), method="bvls", tol=1e-12).x
        res = least_squares(
            lambda x, c=c: np.exp(A @ x) - measured[:, c], start, bounds=(lo, hi), method="trf", xtol=1e-14
        )
        base[c] = min(1.0, float(np.exp(res.x[0])))
        absorption[free, c] = res.x[1:]
    model = base[None, :] * np.exp(-step * counts @ absorption)
    rms = float(np.sqrt(np.mean((model - np.asarray(measured_linear)) ** 2)))
    return ColourFit(absorption, base, rms, int(counts.shape[0]))


def fit_toml(fit: ColourFit, colour) -> str:
    """The fitted numbers as the ``[colour]`` lines and ``[[colour.materials]]`` absorptions to put in a profile."""
    key = "white_reflectance" if colour.lighting == "front" else "white_transmittance"
    lines = [f"{key} = [{', '.join(f'{v:.4f}' for v in fit.base)}]"]
    for m, a in zip(colour.halftone_materials, fit.absorption_per_mm):
        lines.append(f"# {m.name}\nabsorption_per_mm = [{', '.join(f'{v:.4f}' for v in a)}]")
    return "\n".join(lines)
