"""cad/brep: the lens arcs as exact rational Béziers, and the OCCT edges built from them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenticad.cad.brep import arc_poles, eval_rational
from lenticad.cad.geometry import Arc
from lenticad.solver.lenses import DesignSpec, design_lens


@pytest.mark.smoke
@pytest.mark.parametrize("coeffs", [(), (-5e-5, -1.2e-6), (1e-4, -2e-6, 3e-8, -1e-9, 2e-11)])
@pytest.mark.parametrize("k", [0.0, -0.43, -1.0, -2.5])
def test_rational_bezier_is_the_exact_lens_sag(coeffs, k):
    base = design_lens(DesignSpec(30.0, 1.47, 10, "aspheric"), 5.0)
    d = dataclasses.replace(base, k=k, coeffs=coeffs)
    for x0, x1 in ((12.5, 7.5), (10.0, 7.5), (12.5, 10.0)):
        arc = Arc(d, 10.0, 20.0, x0, x1)
        pts, w = arc_poles(arc)
        assert np.all(w > 0) and len(pts) <= 25
        q = eval_rational(pts, w, np.linspace(0, 1, 4001))
        assert np.max(np.abs(q[:, 1] - arc.z(q[:, 0]))) < 1e-9
        np.testing.assert_allclose(q[[0, -1]], [arc.p0, arc.p1], atol=1e-12)


def test_occt_edge_evaluates_to_the_sag():
    from lenticad.cad.brep import _edge

    d = design_lens(DesignSpec(30.0, 1.47, 10, "aspheric"), 5.0)
    arc = Arc(d, 3.0, 11.0, 5.5, 0.5)
    edge = _edge(arc, 0.0)
    for u in np.linspace(0, 1, 101):
        p = edge.position_at(u)
        assert abs(p.Z - float(arc.z(p.X))) < 1e-9
