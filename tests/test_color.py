"""lenticad.color: sRGB encoding, luminance and CIELAB, against their definitions."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lenticad.color import (
    from_linear,
    lightness_to_gray,
    linear_to_srgb,
    luminance,
    rgb_to_lab,
    srgb_to_linear,
    to_linear,
)

unit = arrays(np.float64, (7, 3), elements=st.floats(0.0, 1.0))


@given(unit)
def test_srgb_decoding_and_encoding_invert_each_other(rgb):
    assert np.allclose(linear_to_srgb(srgb_to_linear(rgb)), rgb, atol=1e-12)
    assert np.allclose(srgb_to_linear(linear_to_srgb(rgb)), rgb, atol=1e-12)


def test_srgb_matches_iec_61966_2_1_at_its_knots():
    # the linear segment below 0.04045, the power law above: 0.5 encodes 0.21404 (IEC 61966-2-1)
    assert srgb_to_linear(0.04045) == 0.04045 / 12.92
    assert abs(srgb_to_linear(0.5) - 0.214041140) < 1e-9
    assert abs(linear_to_srgb(2.0) - 1.0) < 1e-15 and linear_to_srgb(-1.0) == 0.0  # encoding clips to [0, 1]


@given(unit)
def test_luminance_keeps_grays_and_weighs_rec709(rgb):
    gray = np.repeat(rgb[:, :1], 3, axis=1)
    assert np.allclose(luminance(gray, "srgb"), rgb[:, 0], atol=1e-12)  # a gray pixel keeps its value
    lin = luminance(rgb, "linear")
    assert np.allclose(lin, rgb @ np.array([0.2126, 0.7152, 0.0722]), atol=1e-15)
    assert np.array_equal(luminance(rgb[:, :1]), rgb[:, 0])  # one channel: as it is


def test_lab_of_white_black_and_a_primary():
    lab = rgb_to_lab(np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    assert np.allclose(lab[0], [100.0, 0.0, 0.0], atol=1e-6) and np.allclose(lab[1], 0.0, atol=1e-9)
    assert abs(lab[2, 0] - 53.24) < 0.01 and lab[2, 1] > 70  # sRGB red: L* 53.24, strongly positive a*


@given(arrays(np.float64, 9, elements=st.floats(0.0, 1.0)))
def test_lightness_to_gray_inverts_the_lightness_of_grays(values):
    gray = np.repeat(values[:, None], 3, axis=1)
    for encoding in ("srgb", "linear"):
        back = lightness_to_gray(rgb_to_lab(gray, encoding)[:, 0], encoding)
        assert np.allclose(back, values, atol=1e-9)


def test_to_and_from_linear_follow_the_encoding():
    x = np.array([0.0, 0.2, 0.7, 1.0])
    assert np.array_equal(to_linear(x, "linear"), x) and np.array_equal(from_linear(x, "linear"), x)
    assert np.allclose(to_linear(x, "srgb"), srgb_to_linear(x)) and np.allclose(
        from_linear(x, "srgb"), linear_to_srgb(x)
    )
