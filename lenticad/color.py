"""Colour conversions: sRGB encoding (IEC 61966-2-1), Rec. 709 luminance, CIELAB (D65).

Arrays hold values in [0, 1] with the colour channels last: (..., 3) RGB or (..., 1) gray. ``encoding`` is
``"srgb"`` (the signal as 8/16-bit images store it) or ``"linear"`` (light).
"""

from __future__ import annotations

import numpy as np


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """sRGB decoding (IEC 61966-2-1) of values in [0, 1]."""
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """sRGB encoding of linear values, clipped to [0, 1]."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1 / 2.4) - 0.055)


_REC709 = np.array([0.2126, 0.7152, 0.0722])
_XYZ = np.array(
    [[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750], [0.0193339, 0.1191920, 0.9503041]]
)
_WHITE = _XYZ.sum(axis=1)


def to_linear(rgb: np.ndarray, encoding: str) -> np.ndarray:
    """Values in ``encoding`` as linear light (sRGB decoded after clipping to [0, 1]; linear clipped at 0)."""
    return (
        srgb_to_linear(np.clip(rgb, 0, 1))
        if encoding == "srgb"
        else np.clip(np.asarray(rgb, dtype=np.float64), 0, None)
    )


def from_linear(y: np.ndarray, encoding: str) -> np.ndarray:
    """Linear light in ``encoding`` (sRGB encoded, or as it is)."""
    return linear_to_srgb(y) if encoding == "srgb" else y


def luminance(rgb: np.ndarray, encoding: str = "srgb") -> np.ndarray:
    """(..., 3) or (..., 1) -> (...) gray in the same encoding (Rec. 709 luminance of linear light)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape[-1] == 1:
        return rgb[..., 0].copy()
    return from_linear(to_linear(rgb, encoding) @ _REC709, encoding)


def rgb_to_lab(rgb: np.ndarray, encoding: str = "srgb") -> np.ndarray:
    """(..., 3) RGB -> (..., 3) CIELAB (D65)."""
    xyz = to_linear(rgb, encoding) @ _XYZ.T / _WHITE
    eps = (6 / 29) ** 3
    f = np.where(xyz > eps, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def lightness_to_gray(L: np.ndarray, encoding: str = "srgb") -> np.ndarray:
    """CIELAB lightness (0..100) -> gray value in ``encoding``."""
    f = (np.clip(L, 0, 100) + 16) / 116
    y = np.where(f > 6 / 29, f**3, 3 * (6 / 29) ** 2 * (f - 4 / 29))
    return from_linear(y, encoding)
