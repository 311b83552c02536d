"""Exact B-rep solids of a strip with build123d (the only B-rep API lenticad uses).

Lens arcs are exact rational Béziers: a conic arc is a rational quadratic ``(X, S, w)`` in Bernstein
form, and adding even terms ``a_p x^p`` keeps it rational with denominator ``w^P`` (P the highest
power): ``x = X w^(P-1) / w^P``, ``sag = (S w^(P-1) + sum a_p X^p w^(P-p)) / w^P``, of degree 2P
(a plain conic: 2; with a4, a6: 12; up to a12: 24, within OCCT's 25 poles). Bernstein products keep
every weight positive. Each profile face is a planar face in the x-z plane, extruded once along y.
Faces are built on OCP, build123d's kernel, with shared vertices and edges added in order (build123d's
``Wire(edges)`` sorts edges in quadratic time); the solids are returned as build123d ``Solid``.
"""

from __future__ import annotations

import functools
from math import comb

import numpy as np

from .geometry import Arc, Box, Line, PrintGeometry, ProfileFace
from .tiles import Strip


@functools.cache
def _bern_product_weights(m: int, n: int) -> np.ndarray:
    """(m+1, n+1): C(m, i) C(n, j) / C(m+n, i+j), each the correctly rounded quotient of the exact integers."""
    return np.array([[comb(m, i) * comb(n, j) / comb(m + n, i + j) for j in range(n + 1)] for i in range(m + 1)])


def _bern_mul(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    """The Bernstein coefficients of the product of two polynomials in Bernstein form (degrees m and n).

    Row by row in i: each ``out[k]`` sums its terms in increasing i, and each term is ``(weight * f[i]) * g[j]``,
    the same operations in the same order as the plain double loop (the STEP files' poles keep their bits)."""
    m, n = f.size - 1, g.size - 1
    weights = _bern_product_weights(m, n)
    out = np.zeros(m + n + 1)
    for i in range(m + 1):
        out[i : i + n + 1] += weights[i] * f[i] * g
    return out


def _bern_pow(f: np.ndarray, p: int) -> np.ndarray:
    out = np.ones(1)
    for _ in range(p):
        out = _bern_mul(out, f)
    return out


def _bern_elevate(f: np.ndarray, degree: int) -> np.ndarray:
    """Degree elevation by multiplying with the Bernstein form of 1."""
    return _bern_mul(f, np.ones(degree - (f.size - 1) + 1)) if degree > f.size - 1 else f


def conic_quadratic(c: float, k: float, xa: float, xb: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rational quadratic Bézier of the conic sag ``s(x) = c x²/(1+sqrt(1-(1+k)c²x²))`` on [xa, xb].

    Returns Bernstein coefficients of the homogeneous numerators X, S and the weight w (each 3 long).
    """
    from ..optics.surfaces import Conic

    con = Conic(c, k)
    sa, sb = float(con.sag(np.array(xa))), float(con.sag(np.array(xb)))
    ma, mb = float(con.slope(np.array(xa))), float(con.slope(np.array(xb)))
    if abs(ma - mb) < 1e-15:  # flat (c == 0): a straight segment
        x1, s1, w1 = 0.5 * (xa + xb), 0.5 * (sa + sb), 1.0
    else:
        x1 = (sb - sa + ma * xa - mb * xb) / (ma - mb)
        s1 = sa + ma * (x1 - xa)
        mx, ms = 0.5 * (xa + xb), 0.5 * (sa + sb)
        # the conic c x² - 2 s + (1+k) c s² = 0 on the line M + λ (P1 - M), λ in (0, 1)
        dx, ds = x1 - mx, s1 - ms
        A = c * dx * dx + (1 + k) * c * ds * ds
        B = 2 * c * mx * dx - 2 * ds + 2 * (1 + k) * c * ms * ds
        C = c * mx * mx - 2 * ms + (1 + k) * c * ms * ms
        if abs(A) < 1e-300:
            lam = -C / B
        else:
            disc = np.sqrt(max(B * B - 4 * A * C, 0.0))
            q = -0.5 * (B + np.copysign(disc, B))
            roots = [r for r in (q / A, C / q if q != 0 else np.inf) if 0.0 < r < 1.0]
            lam = min(roots, key=lambda r: abs(r - 0.5)) if roots else 0.5
        w1 = lam / (1.0 - lam)
    w = np.array([1.0, w1, 1.0])
    return np.array([xa, w1 * x1, xb]), np.array([sa, w1 * s1, sb]), w


@functools.lru_cache(maxsize=4096)
def _arc_shape(c: float, k: float, coeffs: tuple[float, ...], xa: float, xb: float) -> tuple[np.ndarray, ...]:
    """The rational Bézier of the lens sag on [xa, xb] about its vertex: the x and sag numerators and the
    weights (each (N,), read-only). Every lens of one design and span has the same: computed once."""
    X, S, w = conic_quadratic(c, k, xa, xb)
    powers = [4 + 2 * i for i, a in enumerate(coeffs) if a != 0.0]
    P = max(powers) if powers else 1
    wp1 = _bern_pow(w, P - 1)
    den = _bern_pow(w, P)
    num_x = _bern_mul(X, wp1)
    num_s = _bern_mul(S, wp1)
    for i, a in enumerate(coeffs):
        p = 4 + 2 * i
        if a != 0.0:
            num_s = num_s + a * _bern_mul(_bern_pow(X, p), _bern_pow(w, P - p))
    deg = 2 * P
    out = tuple(_bern_elevate(v, deg) for v in (num_x, num_s, den))
    for v in out:
        v.flags.writeable = False
    return out


def arc_poles(arc: Arc) -> tuple[np.ndarray, np.ndarray]:
    """Control points (N, 2) in (x, z) and weights (N,) of the exact rational Bézier of ``arc``."""
    d = arc.design
    xa, xb = arc.x_start - arc.x_centre, arc.x_end - arc.x_centre
    num_x, num_s, den = _arc_shape(float(d.c), float(d.k), tuple(float(a) for a in d.coeffs), float(xa), float(xb))
    pts = np.stack([arc.x_centre + num_x / den, arc.z_top - num_s / den], axis=1)
    return pts, den.copy()


def eval_rational(points: np.ndarray, weights: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Evaluate a rational Bézier (de Casteljau in homogeneous coordinates); (len(t), 2)."""
    hom = np.concatenate([points * weights[:, None], weights[:, None]], axis=1)
    t = np.asarray(t, dtype=np.float64)[:, None, None]
    pts = np.broadcast_to(hom, (t.shape[0],) + hom.shape).copy()
    for _ in range(hom.shape[0] - 1):
        pts = (1 - t) * pts[:, :-1] + t * pts[:, 1:]
    out = pts[:, 0]
    return out[:, :2] / out[:, 2:3]


def _edge(seg, y: float):
    """A build123d Edge of one segment in the plane y = ``y`` (used by tests and callers one edge at a time)."""
    from build123d import Edge
    from OCP.gp import gp_Pnt

    if isinstance(seg, Line):
        return Edge.make_line((seg.p0[0], y, seg.p0[1]), (seg.p1[0], y, seg.p1[1]))
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge

    return Edge(
        BRepBuilderAPI_MakeEdge(
            _bezier(seg, y), gp_Pnt(seg.p0[0], y, seg.p0[1]), gp_Pnt(seg.p1[0], y, seg.p1[1])
        ).Edge()
    )


def _bezier(arc: Arc, y: float):
    from OCP.collections import Array1_double, Array1_gp_Pnt
    from OCP.Geom import Geom_BezierCurve
    from OCP.gp import gp_Pnt

    pts, wts = arc_poles(arc)
    pts[0], pts[-1] = arc.p0, arc.p1  # the end poles are the segment's exact end points
    poles = Array1_gp_Pnt(1, len(pts))
    weights = Array1_double(1, len(pts))
    for i, (p, w) in enumerate(zip(pts, wts), start=1):
        poles.SetValue(i, gp_Pnt(float(p[0]), y, float(p[1])))
        weights.SetValue(i, float(w))
    return Geom_BezierCurve(poles, weights)


def _topods_face(face: ProfileFace, y: float):
    """The planar TopoDS_Face of a profile loop: shared vertices, edges added in order (linear time)."""
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeVertex,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.gp import gp_Pnt

    segs = face.segments
    verts = [BRepBuilderAPI_MakeVertex(gp_Pnt(s.p0[0], y, s.p0[1])).Vertex() for s in segs]
    wire = BRepBuilderAPI_MakeWire()
    for i, s in enumerate(segs):
        v0, v1 = verts[i], verts[(i + 1) % len(segs)]
        if isinstance(s, Line):
            edge = BRepBuilderAPI_MakeEdge(v0, v1).Edge()
        else:
            edge = BRepBuilderAPI_MakeEdge(_bezier(s, y), v0, v1).Edge()
        wire.Add(edge)
    if not wire.IsDone():
        raise RuntimeError("profile loop does not close")
    maker = BRepBuilderAPI_MakeFace(wire.Wire(), True)
    if not maker.IsDone():
        raise RuntimeError("profile loop is not a planar face")
    return maker.Face()


def extrude_face(face: ProfileFace, y0: float, y1: float):
    """The solid swept by ``face`` from y0 to y1 (one prism)."""
    from build123d import Solid
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Vec

    return Solid(BRepPrimAPI_MakePrism(_topods_face(face, y0), gp_Vec(0.0, y1 - y0, 0.0)).Shape())


def box_brep(box: Box):
    """An axis-aligned :class:`Box` (mm) as an exact build123d solid."""
    from build123d import Solid

    (x0, y0, z0), (x1, y1, z1) = box.lo, box.hi
    return Solid.make_box(x1 - x0, y1 - y0, z1 - z0).translate((x0, y0, z0))


def strip_solids(geom: PrintGeometry, strip: Strip, boxes: list[Box], materials=("clear", "black")) -> dict[str, list]:
    """{material: [Solid, ...]} of one strip (only the ``materials`` asked for)."""
    out: dict[str, list] = {m: [] for m in materials}
    for line in geom.strip_scanlines(strip):
        for slab in line.slabs:
            for face in slab.faces:
                if face.material in out:
                    out[face.material].append(extrude_face(face, slab.y0, slab.y1))
    for box in boxes:
        if box.material in out:
            out[box.material].append(box_brep(box))
    return out


def check_valid(solids) -> list[int]:
    """Indices of the solids BRepCheck finds invalid (empty when all pass)."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    return [i for i, s in enumerate(solids) if not BRepCheck_Analyzer(s.wrapped).IsValid()]
