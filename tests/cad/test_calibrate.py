"""cad/calibrate: the calibration print's layout (a gray wedge, then one row per lens width) and its guide."""

from __future__ import annotations

import math

import numpy as np

from lenticad.cad.calibrate import calibration_guide, calibration_layout
from lenticad.color import srgb_to_linear


def test_the_wedge_steps_through_the_printable_black_evenly(profile):
    layout = calibration_layout(profile, steps=11, columns=110, wedge_rows=2)
    assert layout.rows == 2 + len(profile.lens_widths_px) and layout.sampling.columns == 110
    wedge = srgb_to_linear(layout.pixels[0, ::10, 0])  # one column per step
    thickness = -np.log(wedge) / profile.black_attenuation_per_mm
    levels = math.floor(profile.black_max_thickness_mm / profile.layer_mm + 1e-9)
    np.testing.assert_allclose(thickness, np.linspace(0, levels * profile.layer_mm, 11), atol=1e-9)
    assert np.array_equal(layout.scanline_widths(0), np.ones(110))


def test_every_lens_width_has_its_row_of_lenses(profile):
    layout = calibration_layout(profile)
    for i, w in enumerate(profile.lens_widths_px):
        widths = layout.scanline_widths(2 + i)
        assert widths.sum() == layout.sampling.columns and int(np.sum(widths == w)) == layout.sampling.columns // w
    guide, lines = calibration_guide(profile, layout)
    assert isinstance(guide, dict) and lines and all(isinstance(s, str) for s in lines)
