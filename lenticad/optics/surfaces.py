"""1-D surface profiles in the scanline plane (x across the print, z up), float64.

Every surface is a graph over its aperture: ``z(x) = z_vertex - sag(x)``. A convex lens has
``sag >= 0`` growing away from its vertex. Sag, slope (d sag / dx) and the second derivative are
exact closed forms; nothing here is sampled.

* :class:`Plane`:        sag = 0
* :class:`Conic`:        sag = c x² / (1 + sqrt(1 - (1+k) c² x²))   (sphere: k = 0)
* :class:`EvenAsphere`:  conic + a4 x⁴ + a6 x⁶ + ... + a12 x¹²
* :class:`EvenPolynomial`: b0 + b2 x² + b4 x⁴ + ... (a parametric image curve)
* :class:`Polyline`:     piecewise linear through vertices (tilted facets)
* :class:`Decentred`:    another surface with its vertex moved to ``x = shift`` (a steered lens)

Numerics: the conic sag is written in the form above, which has no cancellation anywhere (the
textbook ``R - sqrt(R² - x²)`` loses all digits when x << R).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class Surface:
    """A graph surface: ``sag``, ``slope`` = d sag/dx, ``sag_dd`` = d² sag/dx², ``curvature``."""

    def sag(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        raise NotImplementedError

    def slope(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        raise NotImplementedError

    def sag_dd(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        raise NotImplementedError

    def curvature(self, x: np.ndarray) -> np.ndarray:
        """Signed curvature of the profile ``sag(x)``: sag'' / (1 + sag'²)^(3/2)."""
        s = self.slope(x)
        return self.sag_dd(x) / (1.0 + s * s) ** 1.5

    def is_graph_over(self, half_width: float) -> bool:
        """True when the surface is a finite graph with no vertical tangent on [-h, h]."""
        return True


@dataclass(frozen=True)
class Plane(Surface):
    """The flat surface z = 0."""

    def sag(self, x):
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        return np.zeros_like(np.asarray(x, dtype=np.float64))

    def slope(self, x):
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        return np.zeros_like(np.asarray(x, dtype=np.float64))

    def sag_dd(self, x):
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        return np.zeros_like(np.asarray(x, dtype=np.float64))


@dataclass(frozen=True)
class Conic(Surface):
    """Conic of vertex curvature ``c`` (1/mm) and conic constant ``k`` (0 sphere, -1 parabola)."""

    c: float
    k: float = 0.0

    def _q(self, x):
        x = np.asarray(x, dtype=np.float64)
        return (1.0 + self.k) * self.c * self.c * x * x

    def _root(self, x):
        # clamp only against rounding at the exact rim; callers check is_graph_over
        return np.sqrt(np.maximum(1.0 - self._q(x), 0.0))

    def sag(self, x):
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        return self.c * x * x / (1.0 + self._root(x))

    def slope(self, x):
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        root = self._root(x)
        return np.divide(self.c * x, root, out=np.full_like(x, np.inf), where=root > 0)

    def sag_dd(self, x):
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        root = self._root(x)
        return np.divide(self.c, root**3, out=np.full_like(x, np.inf), where=root > 0)

    def is_graph_over(self, half_width: float) -> bool:
        """Whether the surface is a single-valued graph over ``|x| <= half_width`` (mm)."""
        return bool((1.0 + self.k) * self.c * self.c * half_width * half_width < 1.0)


@dataclass(frozen=True)
class EvenAsphere(Surface):
    """Conic plus even polynomial terms ``coeffs = (a4, a6, ..., a12)`` (mm^(1-2i))."""

    c: float
    k: float = 0.0
    coeffs: tuple[float, ...] = field(default_factory=tuple)

    def __post_init__(self):
        if len(self.coeffs) > 5:
            raise ValueError("EvenAsphere: at most a4 .. a12 (5 coefficients)")

    @property
    def conic(self) -> Conic:
        """The asphere's conic base (its terms beyond the conic dropped)."""
        return Conic(self.c, self.k)

    def sag(self, x):
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        x2 = x * x
        out = self.conic.sag(x)
        power = x2 * x2
        for a in self.coeffs:
            out = out + a * power
            power = power * x2
        return out

    def slope(self, x):
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        x2 = x * x
        out = self.conic.slope(x)
        power = x2 * x  # x^3
        for i, a in enumerate(self.coeffs):
            out = out + (4 + 2 * i) * a * power
            power = power * x2
        return out

    def sag_dd(self, x):
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        x2 = x * x
        out = self.conic.sag_dd(x)
        power = x2  # x^2
        for i, a in enumerate(self.coeffs):
            e = 4 + 2 * i
            out = out + e * (e - 1) * a * power
            power = power * x2
        return out

    def is_graph_over(self, half_width: float) -> bool:
        """Whether the surface is a single-valued graph over ``|x| <= half_width`` (mm)."""
        return self.conic.is_graph_over(half_width)


@dataclass(frozen=True)
class EvenPolynomial(Surface):
    """sag = b0 + b2 x² + b4 x⁴ + ...; ``coeffs = (b0, b2, b4, ...)``."""

    coeffs: tuple[float, ...]

    def sag(self, x):
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        x2 = x * x
        out = np.zeros_like(x)
        power = np.ones_like(x)
        for b in self.coeffs:
            out = out + b * power
            power = power * x2
        return out

    def slope(self, x):
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        x2 = x * x
        out = np.zeros_like(x)
        power = x.copy()  # x^1
        for i, b in enumerate(self.coeffs[1:], start=1):
            out = out + 2 * i * b * power
            power = power * x2
        return out

    def sag_dd(self, x):
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        x2 = x * x
        out = np.zeros_like(x)
        power = np.ones_like(x)
        for i, b in enumerate(self.coeffs[1:], start=1):
            out = out + 2 * i * (2 * i - 1) * b * power
            power = power * x2
        return out


@dataclass(frozen=True)
class Polyline(Surface):
    """Piecewise-linear sag through ``(xs[i], sags[i])``, xs increasing; constant beyond the ends."""

    xs: tuple[float, ...]
    sags: tuple[float, ...]

    def sag(self, x):
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        return np.interp(np.asarray(x, dtype=np.float64), self.xs, self.sags)

    def slope(self, x):
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        x = np.asarray(x, dtype=np.float64)
        xs, zs = np.asarray(self.xs), np.asarray(self.sags)
        seg = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
        s = (zs[seg + 1] - zs[seg]) / (xs[seg + 1] - xs[seg])
        return np.where((x < xs[0]) | (x > xs[-1]), 0.0, s)

    def sag_dd(self, x):
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        return np.zeros_like(np.asarray(x, dtype=np.float64))


@dataclass(frozen=True)
class Decentred(Surface):
    """``base`` with its vertex at ``x = shift``: sag(x) = base.sag(x - shift).

    A lens decentred over its aperture steers its field of view; for a sphere this is exactly the
    sphere turned about its centre, so it is how a lens "rotated towards the viewer" is printed
    without moving its pixels out of their column.
    """

    base: Surface
    shift: float

    def sag(self, x):
        """Sag (mm, positive downwards from the vertex) at ``x`` (mm); same shape as ``x``."""
        return self.base.sag(np.asarray(x, dtype=np.float64) - self.shift)

    def slope(self, x):
        """d sag / dx at ``x`` (mm); same shape as ``x``."""
        return self.base.slope(np.asarray(x, dtype=np.float64) - self.shift)

    def sag_dd(self, x):
        """d² sag / dx² (1/mm) at ``x`` (mm); same shape as ``x``."""
        return self.base.sag_dd(np.asarray(x, dtype=np.float64) - self.shift)

    def is_graph_over(self, half_width: float) -> bool:
        """Whether the surface is a single-valued graph over ``|x| <= half_width`` (mm)."""
        return self.base.is_graph_over(half_width + abs(self.shift))
