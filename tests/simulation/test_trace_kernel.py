"""simulation/trace_kernel: the ray walk's outcomes on a cross-section whose answers are known: a bare print
(clear resin over the backlight), Beer–Lambert in the black, and rays that miss the print."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import make_layout

from lenticad import load_profile
from lenticad.fabricate.gray import print_thickness_mm
from lenticad.simulation.cross_section import cross_section
from lenticad.simulation.trace import printed_geometry, trace_section
from lenticad.simulation.trace_kernel import BACKLIGHT, LOST


@pytest.fixture(scope="module")
def bare():
    """One scanline of 12 bare pixels (no lenses: flat clear), the first six the darkest gray, the rest white."""
    layout = make_layout([[1] * 12], seed=1)
    layout.pixels[0, :6] = 0.01
    layout.pixels[0, 6:] = 1.0
    profile = load_profile()
    with pytest.warns(UserWarning, match="darker than the printer's darkest gray"):
        _, _, report = print_thickness_mm(layout.pixels, layout.values, profile, method="luminance")
        geom = printed_geometry(layout, profile, {}, gray="luminance", printed=True)
    section = cross_section(geom, 0, tolerance_mm=1e-3, exact=True, image_plane=False)
    return profile, section, report.max_thickness_mm


def test_straight_down_through_white_reaches_the_backlight_unabsorbed(bare):
    profile, cs, _ = bare
    pitch = profile.pixel_pitch_mm
    x = profile.margin_mm + (6.5 + np.arange(5)) * pitch  # over the white pixels
    origin = np.stack([x, np.full(x.size, cs.z_top_mm + 1.0)], axis=1)
    out = trace_section(cs, origin, np.tile([0.0, -1.0], (x.size, 1)), 1.47, profile.black_attenuation_per_mm)
    assert np.all(out[:, 0] == BACKLIGHT)
    np.testing.assert_allclose(out[:, 1], 1.0, atol=1e-12)
    np.testing.assert_allclose(out[:, 2], x, atol=1e-9)  # no refraction at normal incidence


def test_the_black_absorbs_by_beer_lambert_along_the_path(bare):
    profile, cs, black_mm = bare
    a = profile.black_attenuation_per_mm
    x0 = profile.margin_mm + 2.5 * profile.pixel_pitch_mm  # the centre of a black column
    origin = np.array([[x0, cs.z_top_mm + 1.0], [x0, cs.z_top_mm + 1.0]])
    s = math.sin(math.radians(2.0))  # 2 deg in air: 1.4 deg in the resin, 0.05 mm sideways over the column
    direction = np.array([[0.0, -1.0], [s, -math.cos(math.radians(2.0))]])
    out = trace_section(cs, origin, direction, 1.47, a)
    assert np.all(out[:, 0] == BACKLIGHT)
    inside = math.asin(s / 1.47)
    np.testing.assert_allclose(out[:, 1], [math.exp(-a * black_mm), math.exp(-a * black_mm / math.cos(inside))])


def test_rays_that_miss_the_print_are_lost(bare):
    profile, cs, _ = bare
    origin = np.array([[-5.0, cs.z_top_mm + 1.0], [cs.width_mm / 2, cs.z_top_mm + 1.0]])
    direction = np.array([[0.0, -1.0], [0.0, 1.0]])  # beside the print; upwards, away from it
    out = trace_section(cs, origin, direction, 1.47, profile.black_attenuation_per_mm)
    assert np.all(out[:, 0] == LOST)
