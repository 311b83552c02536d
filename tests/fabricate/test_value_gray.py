"""``--gray value``: each pixel's largest channel, the complement of the colour backlight (hue and saturation
scaled to a largest channel of 1): over it the print shows the colour again."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from helpers import make_layout
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.fabricate.backlight import backlight_image
from lenticad.fabricate.gray import print_gray
from lenticad.lightfield import linear_to_srgb, srgb_to_linear


def test_value_is_the_largest_channel_in_either_encoding():
    px = np.array([[[0.2, 0.7, 0.1], [0.9, 0.9, 0.95]], [[0.0, 0.0, 0.0], [0.3, 0.05, 0.3]]])
    assert np.array_equal(print_gray(px, "srgb", "value"), px.max(axis=2))
    assert np.array_equal(print_gray(px, "linear", "value"), px.max(axis=2))
    gray = px[..., :1]
    assert np.array_equal(print_gray(gray, "srgb", "value"), gray[..., 0])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_over_the_colour_backlight_the_value_print_is_the_colour(seed):
    """Where a lens's pixels share one chromaticity (each a multiple of one colour), the value gray in linear
    light times the backlight under it is the pixel's linear colour."""
    rng = np.random.default_rng(seed)
    layout = make_layout([[2, 3, 5], [1, 4, 5]])
    lin = np.empty_like(layout.pixels)
    for r in range(layout.rows):
        start = 0
        for w in layout.scanline_widths(r):
            colour = rng.uniform(0.05, 1.0, 3)
            lin[r, start : start + w] = rng.uniform(0.1, 1.0, (w, 1)) * colour / colour.max()
            start += w
    layout = replace(layout, pixels=linear_to_srgb(lin), values="srgb")
    T = srgb_to_linear(print_gray(layout.pixels, "srgb", "value"))
    np.testing.assert_allclose(T[..., None] * backlight_image(layout), lin, rtol=1e-9, atol=1e-12)
    # luminance darkens every saturated colour there
    L = srgb_to_linear(print_gray(layout.pixels, "srgb", "luminance"))
    assert np.all(L[..., None] * backlight_image(layout) <= lin + 1e-9)
