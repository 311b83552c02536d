"""Colour to gray and gray to black thickness."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lenticad.fabricate import color2gray, luminance, thickness_mm
from lenticad.fabricate.gray import rgb_to_lab


@pytest.mark.smoke
def test_thickness_follows_beer_lambert_and_layers():
    a, t_max, layer = 2.19, 2.1, 0.016
    T = np.linspace(0.02, 1.0, 50)
    t, rep = thickness_mm(T, attenuation_per_mm=a, max_thickness_mm=t_max, layer_mm=layer, encoding="linear")
    assert t[-1] == 0.0 and np.all(np.diff(t) <= 0)
    np.testing.assert_allclose(t / layer, np.rint(t / layer), atol=1e-9)  # whole layers
    np.testing.assert_allclose(np.exp(-a * t), T, rtol=a * layer)  # within half a layer of exact
    assert rep.levels == 131 and rep.max_thickness_mm == pytest.approx(131 * layer)
    assert rep.min_transmittance == pytest.approx(math.exp(-a * 131 * layer))


def test_too_dark_is_clipped_with_a_warning():
    with pytest.warns(UserWarning, match="darker than the printer's darkest gray"):
        t, rep = thickness_mm(np.array([0.0, 1e-6, 0.5]), attenuation_per_mm=2.19, max_thickness_mm=2.1, layer_mm=0.016)
    assert t[0] == t[1] == rep.max_thickness_mm and rep.clipped_fraction == pytest.approx(2 / 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        thickness_mm(np.array([0.5, 1.0]), attenuation_per_mm=2.19, max_thickness_mm=2.1, layer_mm=0.016)


@pytest.mark.smoke
def test_color2gray_separates_isoluminant_colours():
    img = np.zeros((16, 32, 3))
    img[:, :16] = [0.8, 0.2, 0.2]
    target = rgb_to_lab(img[:1, :1])[0, 0, 0]
    greens = np.linspace(0, 1, 4001)
    L = rgb_to_lab(np.stack([np.full_like(greens, 0.1), greens, np.full_like(greens, 0.1)], axis=-1)[None])[0, :, 0]
    img[:, 16:] = [0.1, greens[np.argmin(np.abs(L - target))], 0.1]
    lum = luminance(img)
    assert abs(lum[8, 4] - lum[8, 28]) < 2e-3  # plain luminance cannot tell them apart
    g = color2gray(img)
    assert abs(g[8, 4] - g[8, 28]) > 0.05
    assert np.all(np.isfinite(g)) and g.min() >= 0 and g.max() <= 1


def test_color2gray_keeps_gray_images():
    rng = np.random.default_rng(0)
    gray = rng.random((20, 30))
    img = np.repeat(gray[..., None], 3, axis=2)
    np.testing.assert_allclose(color2gray(img), luminance(img), atol=2e-3)
