"""Ray tracing against closed forms."""

from __future__ import annotations

from decimal import Decimal, getcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.optics import MISS, OK, TIR, Conic, EvenAsphere, EvenPolynomial, Placed, Polyline, intersect, refract


def down(n):
    return np.zeros(n), -np.ones(n)


@pytest.mark.parametrize("n", [1.3, 1.47, 1.8])
def test_ellipse_focuses_axial_light_perfectly(n):
    R = 2.0
    lens = Placed(Conic(1 / R, -1 / n**2), half_width=1.5)
    x0 = np.linspace(-1.49, 1.49, 301)
    _, x, z, st_ = intersect(lens, x0, np.full_like(x0, 10.0), *down(x0.size))
    assert np.all(st_ == OK)
    nx, nz = lens.normal(x)
    rx, rz, st2 = refract(*down(x0.size), nx, nz, 1.0, n)
    assert np.all(st2 == OK)
    depth = n * R / (n - 1)
    t = (-depth - z) / rz
    rms = np.sqrt(np.mean((x + t * rx) ** 2))
    assert rms < 1e-9


@pytest.mark.smoke
@pytest.mark.parametrize("n", [1.3, 1.47, 1.8])
def test_sphere_paraxial_focus(n):
    R = 3.0
    lens = Placed(Conic(1 / R), half_width=2.0)
    h = 1e-5 * R
    _, x, z, _ = intersect(lens, np.array([h]), np.array([5.0]), *down(1))
    nx, nz = lens.normal(x)
    rx, rz, _ = refract(*down(1), nx, nz, 1.0, n)
    t = -x / rx  # where the ray crosses the axis
    depth = -(z + t * rz)
    assert depth[0] == pytest.approx(n * R / (n - 1), rel=1e-8)


@settings(max_examples=200, deadline=None)
@given(st.floats(-89.0, 89.0), st.floats(1.0, 2.0), st.floats(1.0, 2.0))
def test_snell_invariant_at_flat_interface(theta_deg, n1, n2):
    th = np.deg2rad(theta_deg)
    dx, dz = np.array([np.sin(th)]), np.array([-np.cos(th)])
    rx, rz, status = refract(dx, dz, np.array([0.0]), np.array([1.0]), n1, n2)
    assert np.isfinite(rx).all() and np.isfinite(rz).all()
    if n1 * abs(np.sin(th)) < n2 * (1 - 1e-12):
        assert status[0] == OK
        assert n1 * np.sin(th) == pytest.approx(n2 * rx[0], rel=1e-12, abs=1e-14)
        assert rx[0] ** 2 + rz[0] ** 2 == pytest.approx(1.0, rel=1e-14)
    elif n1 * abs(np.sin(th)) > n2 * (1 + 1e-12):
        assert status[0] == TIR


def test_total_internal_reflection_is_a_status_not_nan():
    th = np.deg2rad(np.array([10.0, 42.0, 43.0, 60.0, 89.9]))  # critical angle of 1.47 -> 1 is 42.86 deg
    rx, rz, status = refract(np.sin(th), np.cos(th), np.zeros(5), np.ones(5), 1.47, 1.0)
    assert status.tolist() == [OK, OK, TIR, TIR, TIR]
    assert np.isfinite(rx).all() and np.isfinite(rz).all()


def test_misses_are_a_status_not_nan():
    lens = Placed(Conic(0.5), half_width=1.0)
    ox = np.array([5.0, 0.0, 0.0, -3.0])
    oz = np.array([1.0, 1.0, -5.0, 0.5])
    dx = np.array([0.0, 1.0, 0.0, 0.0])  # straight down outside, sideways above, up from below, parallel
    dz = np.array([-1.0, 0.0, 1.0, -1.0])
    dz[3] = -1.0
    ox[3] = -1.0000001
    t, x, z, status = intersect(lens, ox, oz, dx, dz)
    assert status.tolist() == [MISS, MISS, OK, MISS]
    assert np.isfinite(x).all() and np.isfinite(z).all()


def test_intersection_keeps_its_digits_on_steep_rims():
    getcontext().prec = 60
    R = 1.0
    r = 0.999999 * R  # nearly hemispherical
    lens = Placed(Conic(1 / R), half_width=r)
    ang = np.deg2rad(np.array([0.0, 20.0, -35.0]))
    xs = np.array([0.9999985, 0.99, -0.999])
    ox = xs + 3 * np.sin(ang)
    oz = np.full(3, 3.0 * 1.0) * np.cos(ang)
    dx, dz = -np.sin(ang), -np.cos(ang)
    _, x, z, status = intersect(lens, ox, oz, dx, dz)
    assert np.all(status == OK)
    for i in range(3):  # exact circle (x, z) with x² + (z + R)² = R², in 60 digits
        Ox, Oz, Dx, Dz = (Decimal(float(v)) for v in (ox[i], oz[i], dx[i], dz[i]))
        Cz = Decimal(-R)
        b = Ox * Dx + (Oz - Cz) * Dz
        c = Ox * Ox + (Oz - Cz) ** 2 - Decimal(R) ** 2
        t = -b - (b * b - c).sqrt()
        assert abs(float(Ox + t * Dx) - x[i]) < 1e-12
        assert abs(float(Oz + t * Dz) - z[i]) < 1e-12


def fd(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize(
    "surface",
    [
        Conic(0.8, -0.3),
        EvenAsphere(0.6, -1.2, (0.05, -0.01, 0.002)),
        EvenPolynomial((0.3, 0.2, -0.05)),
        Polyline((-1.0, 0.0, 1.0), (0.2, 0.0, 0.4)),
    ],
    ids=["conic", "asphere", "polynomial", "polyline"],
)
def test_derivatives_match_finite_differences(surface):
    x = np.linspace(-0.9, 0.9, 37) + 1e-3
    np.testing.assert_allclose(surface.slope(x), fd(surface.sag, x), rtol=1e-6, atol=1e-8)
    if not isinstance(surface, Polyline):
        np.testing.assert_allclose(surface.sag_dd(x), fd(surface.slope, x), rtol=1e-5, atol=1e-7)
    assert np.all(np.isfinite(surface.curvature(x)))


def test_sphere_sag_matches_textbook_and_graph_test():
    R = 5.0
    x = np.linspace(-4.9, 4.9, 99)
    np.testing.assert_allclose(Conic(1 / R).sag(x), R - np.sqrt(R * R - x * x), rtol=1e-12, atol=1e-14)
    assert Conic(1 / R).is_graph_over(4.99) and not Conic(1 / R).is_graph_over(5.0)
    assert Conic(1 / R, -1.0).is_graph_over(100.0)  # a parabola is a graph everywhere
