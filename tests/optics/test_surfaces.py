"""lenticad.optics.surfaces: each surface's slope and second derivative are the derivatives of its sag (central
differences, hypothesis-drawn shapes), a sphere is a circle, and a decentred surface is the same one moved."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from lenticad.optics.surfaces import Conic, Decentred, EvenAsphere, EvenPolynomial, Plane, Polyline

HALF = 0.5  # mm: a 1 mm lens, the size designs are made at


def _derivatives_agree(surface, x: np.ndarray, h: float = 1e-5) -> None:
    fd1 = (surface.sag(x + h) - surface.sag(x - h)) / (2 * h)
    fd2 = (surface.sag(x + h) - 2 * surface.sag(x) + surface.sag(x - h)) / (h * h)
    assert np.allclose(surface.slope(x), fd1, rtol=1e-6, atol=1e-7)
    assert np.allclose(surface.sag_dd(x), fd2, rtol=1e-3, atol=1e-3)


conics = st.builds(Conic, st.floats(-1.5, 1.5), st.floats(-3.0, 2.0)).filter(lambda s: s.is_graph_over(HALF * 1.05))
aspheres = st.builds(
    EvenAsphere,
    st.floats(-1.5, 1.5),
    st.floats(-3.0, 2.0),
    st.lists(st.floats(-2.0, 2.0), max_size=5).map(tuple),
).filter(lambda s: Conic(s.c, s.k).is_graph_over(HALF * 1.05))
polynomials = st.builds(EvenPolynomial, st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=4).map(tuple))
xs = np.linspace(-HALF, HALF, 41)


@given(conics)
def test_conic_derivatives(surface):
    _derivatives_agree(surface, xs)


@given(aspheres)
def test_asphere_derivatives_and_its_conic_base(surface):
    _derivatives_agree(surface, xs)
    if not any(surface.coeffs):
        assert np.allclose(surface.sag(xs), surface.conic.sag(xs), rtol=0, atol=1e-15)


@given(polynomials)
def test_even_polynomial_derivatives(surface):
    _derivatives_agree(surface, xs)
    assert np.allclose(surface.sag(xs), surface.sag(-xs))  # even


def test_a_sphere_is_a_circle_and_its_curvature_is_constant():
    radius = 2.0
    sphere = Conic(1.0 / radius)
    x = np.linspace(-1.5, 1.5, 31)
    # the circle through the vertex with its centre at depth R: sag = R - sqrt(R² - x²)
    assert np.allclose(sphere.sag(x), radius - np.sqrt(radius**2 - x**2), rtol=0, atol=1e-14)
    assert np.allclose(sphere.curvature(x), 1.0 / radius, rtol=1e-12)
    assert not Conic(1.0 / radius).is_graph_over(radius * 1.01) and sphere.is_graph_over(radius * 0.99)


@given(conics, st.floats(-0.2, 0.2))
def test_a_decentred_surface_is_the_same_surface_moved(surface, shift):
    moved = Decentred(surface, shift)
    x = np.linspace(-0.3, 0.3, 13)
    assert np.allclose(moved.sag(x + shift), surface.sag(x), rtol=0, atol=1e-14)  # (x + s) - s rounds
    assert np.allclose(moved.slope(x + shift), surface.slope(x), rtol=0, atol=1e-12)


def test_plane_and_polyline():
    plane = Plane()
    assert np.array_equal(plane.sag(xs), np.zeros_like(xs)) and np.array_equal(plane.slope(xs), np.zeros_like(xs))
    line = Polyline((-1.0, 0.0, 1.0), (0.0, 1.0, 3.0))
    assert np.allclose(line.sag(np.array([-0.5, 0.5])), [0.5, 2.0])  # linear between its knots
    assert np.allclose(line.slope(np.array([-0.5, 0.5])), [1.0, 2.0])
