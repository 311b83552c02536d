"""simulation/effects: the print's elements as flat arrays, their angles to the viewer, and the pixels they show."""

from __future__ import annotations

import dataclasses

import numpy as np
from helpers import make_layout

from lenticad.simulation.effects import element_angles, elements_of, gather


def test_elements_are_placed_about_the_print_centre():
    layout = make_layout([[2, 1, 3], [3, 3]])
    el = elements_of(layout, {}, 0.5, 2.0, 0.1)
    assert el.row.tolist() == [0, 0, 0, 1, 1] and el.start.tolist() == [0, 2, 3, 0, 3]
    np.testing.assert_allclose(el.x_centre_mm, [-1.0, -0.25, 0.75, -0.75, 0.75])
    np.testing.assert_allclose(el.y_centre_mm, [-1.0, -1.0, -1.0, 1.0, 1.0])
    assert el.depth_mm[1] == 0.1 and np.isnan(el.depth_mm[0])  # a bare pixel's skin; a lens without a design: NaN


def test_angles_are_from_each_element_to_the_viewer_about_its_axis():
    layout = make_layout([[2, 2]])
    el = elements_of(layout, {}, 0.5, 2.0, 0.1)
    a = element_angles(el, 0.0, 100.0)
    np.testing.assert_allclose(a, np.degrees(np.arctan2([0.5, -0.5], 100.0)))
    np.testing.assert_allclose(element_angles(el, 0.0, 100.0, np.array([1.0, -1.0])), a - [1.0, -1.0])


def test_light_past_a_lens_reads_a_same_width_neighbour_else_the_backlight():
    layout = make_layout([[2, 2, 3, 1]])
    layout = dataclasses.replace(layout, pixels=np.arange(8, dtype=np.float64).reshape(1, 8, 1))
    el = elements_of(layout, {}, 0.5, 2.0, 0.1)
    owner = np.array([[2, 2, 2, 2, 3, 3, 3, 1]])
    offsets = np.array([[2, -1]] * 4)  # one past the right edge, one past the left
    clamped = gather(layout.pixels, el, offsets, False, 9.0)
    assert clamped[:, :, 0].tolist() == [[1, 0], [3, 2], [6, 4], [7, 7]]
    over = gather(layout.pixels, el, offsets, True, 9.0, owner)
    assert over[:, :, 0].tolist() == [[2, 9], [9, 1], [6, 9], [9, 9]]  # the 3 px lens: offset 2 is its own
