"""The registry of lens models: the parameters of each lens surface the design can fit, in one place.

A lens design's parameter vector starts with the lens surface's parameters, then (a rotated lens) the
decentre ``s`` of its vertex, then the image surface's. Each model says how many lens parameters it has,
their bounds (which keep the surface a graph over the whole reach ``r + |s|`` from its vertex), how they
become the surface's curvature, conic and asphere coefficients, and where a rotated design starts:

* ``spherical``: ``c`` upright; ``u = c (r + |s|) < 1`` rotated;
* ``aspheric``: ``c, q, a4, a6, ...`` with ``q = (1 + k) c² (r + |s|)² < 1``.

Callers look a model up with :func:`lens_model` and ask it; nothing outside this module tests its name.
"""

from __future__ import annotations

import numpy as np

#: (1 + k) c² r² stays below 1 - margin: no vertical tangent inside the aperture
GRAPH_MARGIN = 1e-6


class LensModelType:
    """One lens model (see the module docstring).

    Attributes
    ----------
    name : str
        The model's name, as layouts, designs and ``--model`` spell it.
    conic : bool
        Whether the surface has a conic constant and asphere terms (designed in two starts: from the
        fitted sphere and from the ideal ellipse).
    """

    name = ""
    conic = False

    def count(self, asphere_terms: int) -> int:  # pragma: no cover - interface
        """Number of lens-surface parameters (the decentre of a rotated lens not included)."""
        raise NotImplementedError

    def bounds(self, half_width: float, asphere_terms: int, steered: bool) -> tuple[list[float], list[float]]:
        """(lower, upper) bounds of the lens-surface parameters at ``half_width`` (mm)."""
        raise NotImplementedError  # pragma: no cover - interface

    def surface(
        self, params: np.ndarray, asphere_terms: int, steered: bool, reach: float
    ) -> tuple[float, float, tuple[float, ...]]:
        """(c, k, coefficients) of the lens surface about its vertex from the leading ``params``."""
        raise NotImplementedError  # pragma: no cover - interface

    def rotated_start(self, c: float, k: float, coeffs: tuple[float, ...], reach: float) -> list[float]:
        """The lens parameters of an upright design (c, k, coeffs) turned so its reach is ``reach``."""
        raise NotImplementedError  # pragma: no cover - interface


class Spherical(LensModelType):
    """A sphere: the curvature only."""

    name = "spherical"

    def count(self, asphere_terms):
        """The curvature."""
        return 1

    def bounds(self, half_width, asphere_terms, steered):
        """A sphere that stays a graph over the aperture (rotated: over the whole reach, through ``u``)."""
        return [1e-6], [1 - GRAPH_MARGIN if steered else (1 - GRAPH_MARGIN) / half_width]

    def surface(self, params, asphere_terms, steered, reach):
        """``c`` (rotated: ``u / reach``), no conic, no asphere terms."""
        c = float(params[0])
        return (c / reach if steered else c), 0.0, ()

    def rotated_start(self, c, k, coeffs, reach):
        """``u = c reach``, kept inside the graph bound."""
        return [min(c * reach, 1 - 10 * GRAPH_MARGIN)]


class Aspheric(LensModelType):
    """An even asphere: curvature, conic (through ``q``) and ``asphere_terms`` coefficients a4, a6, ..."""

    name = "aspheric"
    conic = True

    def count(self, asphere_terms):
        """Curvature, ``q`` and the asphere coefficients."""
        return 2 + asphere_terms

    def bounds(self, half_width, asphere_terms, steered):
        """A graph over the aperture; the conic down to k = -51; coefficients within ±1e3."""
        lo = [1e-6, -50.0] + [-1e3] * asphere_terms
        hi = [(1 - GRAPH_MARGIN) / half_width, 1 - GRAPH_MARGIN] + [1e3] * asphere_terms
        return lo, hi

    def surface(self, params, asphere_terms, steered, reach):
        """``k = q / (c² reach²) - 1``; the coefficients as given."""
        c = float(params[0])
        k = float(params[1]) / (c * c * reach * reach) - 1.0
        return c, k, tuple(float(a) for a in params[2 : 2 + asphere_terms])

    def rotated_start(self, c, k, coeffs, reach):
        """The same curvature and coefficients, ``q`` for the new reach kept inside the graph bound."""
        q0 = (1 + k) * c**2 * reach**2
        return [c, min(q0, 1 - 10 * GRAPH_MARGIN), *coeffs]


#: Every model, by name, in the order ``--model`` lists them.
LENS_MODELS: dict[str, LensModelType] = {m.name: m for m in (Spherical(), Aspheric())}


def lens_model(name: str) -> LensModelType:
    """The model called ``name``; ``KeyError`` naming the known ones when there is none."""
    try:
        return LENS_MODELS[str(name)]
    except KeyError:
        raise KeyError(f"lens model {name!r}: expected one of {', '.join(LENS_MODELS)}") from None
