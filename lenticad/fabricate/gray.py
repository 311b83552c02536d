"""Colour to gray, and gray to black-resin thickness (paper Section 5).

* :func:`luminance` — Rec. 709 luminance of linear RGB, returned in the input's encoding.
* :func:`color2gray` — Gooch et al. 2005, "Color2Gray: Salience-Preserving Color Removal":
  target signed differences between neighbouring pixels from CIELAB luminance and crunched
  chrominance, solved in the least-squares sense. Formulation: for pixels ``i`` and ``j`` within a
  (2μ+1)² window,

      δ_ij = ΔL                          if |ΔL| > crunch(|ΔC|)
           = sign(ΔC · v_θ) crunch(|ΔC|)  otherwise,     crunch(x) = α tanh(x / α),

  and the gray image ``g`` minimises Σ (g_i - g_j - δ_ij)². Its normal equations are the window
  graph's Laplacian ``L g = b`` with ``b_i = Σ_j δ_ij``: ``b`` is one parallel pass (numba), ``L`` is
  a box filter, and conjugate gradients started from the luminance solve it in a few dozen
  iterations, so a 1916 x 1272 image takes seconds (``benchmarks/bench_gray.py``). ``g`` is shifted
  to the mean luminance, as in the paper.
* :func:`thickness_mm` — Beer–Lambert: transmittance ``T = exp(-a t)`` with the profile's
  attenuation ``a``; a pixel of linear gray ``T`` gets ``t = -ln(T) / a``, clipped to the profile's
  maximum (with a warning that says how many pixels were darker than the printer can make),
  quantised to whole layers.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numba
import numpy as np
from numba import prange
from scipy import fft as sfft
from scipy import ndimage
from scipy.sparse.linalg import LinearOperator, cg

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)
from ..color import from_linear as _from_linear
from ..color import lightness_to_gray, luminance, rgb_to_lab  # noqa: F401  (lenticad.fabricate.luminance)
from ..color import to_linear as _to_linear
from ..exceptions import ParameterError
from ..kinds import GrayMethod, names


@numba.njit(parallel=True, cache=True)
def _target_divergence(lab, radius, alpha, vx, vy):  # pragma: no cover - compiled
    h, w, _ = lab.shape
    b = np.zeros((h, w))
    for y in prange(h):
        for x in range(w):
            acc = 0.0
            for dy in range(-radius, radius + 1):
                yy = y + dy
                if yy < 0 or yy >= h:
                    continue
                for dx in range(-radius, radius + 1):
                    xx = x + dx
                    if xx < 0 or xx >= w or (dx == 0 and dy == 0):
                        continue
                    dl = lab[y, x, 0] - lab[yy, xx, 0]
                    if abs(dl) > alpha:  # crunch(.) < alpha: luminance wins without evaluating it
                        acc += dl
                        continue
                    da = lab[y, x, 1] - lab[yy, xx, 1]
                    db = lab[y, x, 2] - lab[yy, xx, 2]
                    crunch = alpha * math.tanh(math.sqrt(da * da + db * db) / alpha)
                    if abs(dl) > crunch:
                        acc += dl
                    elif da * vx + db * vy >= 0.0:
                        acc += crunch
                    else:
                        acc -= crunch
            b[y, x] = acc
    return b


def color2gray(
    rgb: np.ndarray,
    *,
    theta_deg: float = 45.0,
    alpha: float = 10.0,
    mu: int = 4,
    encoding: str = "srgb",
    tol: float = 1e-4,
    max_iter: int = 300,
) -> np.ndarray:
    """Color2Gray of an (H, W, 3) image; returns (H, W) gray in ``encoding``.

    ``theta_deg`` picks which chromatic axis maps to brighter, ``alpha`` caps the chromatic
    contrast (crunch), ``mu`` is the neighbourhood radius in pixels.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ParameterError(f"color2gray: expected an (H, W, 3) image, got shape {rgb.shape}")
    if not alpha > 0 or int(mu) != mu or mu < 1:
        raise ParameterError(f"color2gray: expected alpha > 0 and a whole mu >= 1, got alpha={alpha}, mu={mu}")
    lab = np.ascontiguousarray(rgb_to_lab(rgb, encoding))
    th = math.radians(theta_deg)
    b = _target_divergence(lab, int(mu), float(alpha), math.cos(th), math.sin(th))
    h, w = b.shape
    size = 2 * int(mu) + 1
    ones = np.ones((h, w))

    def box(a):
        return ndimage.uniform_filter(a, size=size, mode="constant", cval=0.0) * size * size

    degree = box(ones) - 1.0

    def laplacian(v):
        g = v.reshape(h, w)
        return (degree * g - (box(g) - g)).ravel()

    # preconditioner: the same operator with periodic boundaries is diagonal in Fourier space
    ky = np.fft.fftfreq(h)[:, None] * 2 * np.pi
    kx = np.fft.rfftfreq(w)[None, :] * 2 * np.pi
    offsets = np.arange(-int(mu), int(mu) + 1)
    box_y = np.cos(ky * offsets[None, :]).sum(axis=1, keepdims=True)
    box_x = np.cos(kx.T * offsets[None, :]).sum(axis=1)[None, :]
    eig = size * size - box_y * box_x
    eig[0, 0] = np.inf  # the constant mode is the Laplacian's null space

    def precondition(v):
        return sfft.irfft2(sfft.rfft2(v.reshape(h, w), workers=-1) / eig, s=(h, w), workers=-1).ravel()

    op = LinearOperator((h * w, h * w), matvec=laplacian, dtype=np.float64)
    pre = LinearOperator((h * w, h * w), matvec=precondition, dtype=np.float64)
    L0 = lab[..., 0]
    g, info = cg(op, b.ravel(), x0=L0.ravel(), rtol=tol, maxiter=max_iter, M=pre)
    if not np.all(np.isfinite(g)):  # pragma: no cover - CG on a consistent Laplacian system stays finite
        g = L0.ravel().copy()
    g = g.reshape(h, w)
    g += L0.mean() - g.mean()
    return lightness_to_gray(g, encoding)


@dataclass(frozen=True)
class ThicknessReport:
    """What the printer can show: transmittance range, layers, and how much was clipped."""

    max_thickness_mm: float
    layer_mm: float
    levels: int
    min_transmittance: float
    min_gray: float
    clipped_fraction: float


def thickness_mm(
    gray: np.ndarray,
    *,
    attenuation_per_mm: float,
    max_thickness_mm: float,
    layer_mm: float,
    encoding: str = "srgb",
) -> tuple[np.ndarray, ThicknessReport]:
    """Black-resin thickness of each pixel by Beer–Lambert, quantised to layers.

    Parameters
    ----------
    gray : (...) gray values in ``encoding`` (1 = white = no black)

    Returns
    -------
    thickness : (...) float64 mm, whole layers in [0, max]
    report : ThicknessReport
    """
    levels = int(math.floor(max_thickness_mm / layer_mm + 1e-9))
    t_max = levels * layer_mm
    T = _to_linear(np.asarray(gray, dtype=np.float64), encoding)
    T = np.clip(T, 0.0, 1.0)
    t_min_T = math.exp(-attenuation_per_mm * t_max)
    with np.errstate(divide="ignore"):
        t = -np.log(T) / attenuation_per_mm
    clipped = t > t_max + 0.5 * layer_mm
    fraction = float(np.mean(clipped)) if clipped.size else 0.0
    if fraction > 0:
        warnings.warn(
            f"{fraction:.1%} of the pixels are darker than the printer's darkest gray "
            f"(transmittance {t_min_T:.4f} at {t_max:g} mm); they are clipped to it",
            stacklevel=2,
        )
    t = np.clip(t, 0.0, t_max)
    t = np.rint(t / layer_mm) * layer_mm
    report = ThicknessReport(
        max_thickness_mm=t_max,
        layer_mm=layer_mm,
        levels=levels,
        min_transmittance=t_min_T,
        min_gray=float(_from_linear(np.array(t_min_T), encoding)),
        clipped_fraction=fraction,
    )
    return t, report


#: How colour pixels become one gray: Color2Gray (the export's default), plain luminance, or ``value`` (each
#: pixel's largest channel: for a print over the colour backlight, which supplies hue and saturation scaled to a
#: largest channel of 1 (:func:`lenticad.fabricate.backlight.backlight_image`), so the two multiply back to the
#: colour where a lens's pixels share one chromaticity).
GRAY_METHODS = names(GrayMethod)


def print_gray(pixels: np.ndarray, encoding: str, method: str = "color2gray") -> np.ndarray:
    """(rows, n) gray of the layout's pixels (rows, n, C) as the print makes it (one function for the
    export and the simulator, so the simulated print is the exported one)."""
    if method not in GRAY_METHODS:
        raise ParameterError(f"`gray`: expected one of {', '.join(GRAY_METHODS)}, got {method!r}")
    if pixels.shape[2] == 3:
        if method == "value":  # the largest channel: the same in linear light and encoded (both monotone)
            return np.max(np.asarray(pixels, dtype=np.float64), axis=2)
        return color2gray(pixels, encoding=encoding) if method == "color2gray" else luminance(pixels, encoding)
    return np.asarray(pixels[..., 0], dtype=np.float64)


def print_thickness_mm(
    pixels: np.ndarray, encoding: str, profile, *, method: str = "color2gray", max_thickness_mm: float | None = None
) -> tuple[np.ndarray, np.ndarray, ThicknessReport]:
    """Gray (rows, n), whole-layer black thickness in mm (rows, n) and its report, for the profile."""
    g = print_gray(pixels, encoding, method)
    black_max = profile.black_max_thickness_mm if max_thickness_mm is None else float(max_thickness_mm)
    t, report = thickness_mm(
        g,
        attenuation_per_mm=profile.black_attenuation_per_mm,
        max_thickness_mm=black_max,
        layer_mm=profile.layer_mm,
        encoding=encoding,
    )
    return g, t, report
