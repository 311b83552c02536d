"""optics/lens_trace: bundles through a lens land where Snell's law puts them; views are mirrored under it."""

from __future__ import annotations

import numpy as np
import pytest

from lenticad.optics.lens_trace import pixel_targets_mm, trace_lens, view_angles_deg
from lenticad.optics.raytrace import OK
from lenticad.optics.surfaces import Plane
from lenticad.solver.lens_types import ImageSurface


def test_view_angles_and_their_pixels_are_mirrored():
    np.testing.assert_allclose(view_angles_deg(30.0, 3), [-10.0, 0.0, 10.0])
    np.testing.assert_allclose(pixel_targets_mm(3.0, 3), [1.0, 0.0, -1.0])  # view 0 (from the left) lands right


@pytest.mark.parametrize("angle_deg", [0.0, 5.0, -12.0])
def test_a_flat_window_refracts_each_bundle_by_snell(angle_deg):
    depth, index, half = 0.5, 1.5, 1.0  # shallow: every ray stays inside its column
    tr = trace_lens(Plane(), ImageSurface("planar", (depth,)), half, index, np.array([angle_deg]), 9)
    assert np.all(tr.status == OK)
    phi = np.arcsin(np.sin(np.radians(angle_deg)) / index)
    np.testing.assert_allclose(tr.x_image[0], tr.x_surface[0] - depth * np.tan(phi), atol=1e-12)
    np.testing.assert_allclose(tr.z_image, -depth, atol=1e-12)
    np.testing.assert_allclose(tr.x_surface[0], -half + (np.arange(9) + 0.5) * 2 * half / 9, atol=1e-12)


def test_a_ray_landing_past_its_column_is_a_miss_unless_the_column_is_open():
    tr = trace_lens(Plane(), ImageSurface("planar", (20.0,)), 1.0, 1.5, np.array([10.0]), 9)
    assert np.any(tr.status != OK)  # 20 mm down at 6.6 deg: past the column's edge
    open_ = trace_lens(Plane(), ImageSurface("planar", (20.0,)), 1.0, 1.5, np.array([10.0]), 9, column_only=False)
    assert np.all(open_.status == OK)
