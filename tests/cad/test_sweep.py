"""The direct sweep mesher: closed 2-manifolds as an independent weld sees them, the volume manifold3d's
boolean gives, notches only at pinches, the boolean fallback when the sweep cannot close a mesh."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import weld_counts
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.cad.sweep import Piece, closed_sweep, mesh_grid_mm

NOTCH_MM = 1e-3


def weld_check(verts: np.ndarray, tris: np.ndarray) -> tuple[int, int, int]:
    """Weld the float32 positions (as written), count bad edges, bad winding and slivers (helpers.weld_counts)."""
    return weld_counts(verts.astype(np.float32), tris)[:3]


def boolean_volume(pieces: list[Piece]) -> float:
    """manifold3d's union of the extruded prisms (no lenticad meshing)."""
    import manifold3d as m3d

    # the non-zero fill rule: a named constructor from manifold3d 4.0, a FillRule argument before
    nonzero = getattr(m3d.CrossSection, "non_zero", None) or (lambda c: m3d.CrossSection(c, m3d.FillRule.NonZero))
    parts = []
    for p in pieces:
        cs = nonzero([np.asarray(lp, dtype=np.float64) for lp in p.loops])
        parts.append(cs.extrude(p.y1 - p.y0).translate((0.0, 0.0, p.y0)))  # (x, z) -> (x, y), y -> z here
    return m3d.Manifold.batch_boolean(parts, m3d.OpType.Add).volume()


def polygon_area(loop: np.ndarray) -> float:
    x, z = loop[:, 0], loop[:, 1]
    return abs(0.5 * float(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1))))


def rect(x0, z0, x1, z1) -> np.ndarray:
    return np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]], dtype=np.float64)


def arc(cx: float, r: float, z0: float, n: int = 40) -> np.ndarray:
    """A half-disc of radius r over [cx - r, cx + r] standing on z0, CCW."""
    th = np.linspace(0.0, np.pi, n)
    top = np.stack([cx + r * np.cos(th), z0 + r * np.sin(th)], axis=1)
    return top


@st.composite
def slab_stacks(draw):
    """Slabs along y, each a few rectangles on a coarse grid (coincident edges, pinches, touching corners),
    some with a half-disc (curves crossing between slabs)."""
    n = draw(st.integers(1, 5))
    pieces, y = [], 0.0
    for _ in range(n):
        dy = draw(st.sampled_from([0.2, 0.5, 1.0, 2.5]))
        loops = []
        for _ in range(draw(st.integers(1, 3))):
            x0 = draw(st.integers(0, 6)) * 0.5
            z0 = draw(st.integers(0, 4)) * 0.5
            w = draw(st.integers(1, 4)) * 0.5
            h = draw(st.integers(1, 4)) * 0.5
            loops.append(rect(x0, z0, x0 + w, z0 + h))
        if draw(st.booleans()):
            cx = draw(st.integers(2, 8)) * 0.37
            loops.append(arc(cx, draw(st.sampled_from([0.4, 0.75, 1.0])), draw(st.integers(0, 4)) * 0.5))
        if draw(st.booleans()) or not pieces:
            pieces.append(Piece(y, y + dy, tuple(loops)))
        y += dy  # else: a gap in y (two separate solids)
    return pieces


@pytest.mark.smoke
@settings(max_examples=150, deadline=None)
@given(pieces=slab_stacks())
def test_sweep_is_a_closed_two_manifold_with_the_booleans_volume(pieces):
    result = closed_sweep(pieces, NOTCH_MM)
    assert result is not None  # the sweep closed it: no fallback needed for these
    verts, tris, notches, notched = result
    assert weld_check(verts, tris) == (0, 0, 0)
    volume = weld_counts(verts, tris)[3]
    reference = boolean_volume(pieces)
    # the vertex grid moves every face by at most one grid step: a volume of (surface area) x (step); each
    # notch removes its own small volume, reported
    grid = mesh_grid_mm(10.0)
    surface = sum(
        np.sum(np.hypot(*np.diff(np.vstack([lp, lp[:1]]), axis=0).T)) * (p.y1 - p.y0) + 2 * polygon_area(lp)
        for p in pieces
        for lp in p.loops
    )
    assert abs(volume + notched - reference) <= grid * surface + 1e-9
    assert 0.0 <= notched <= notches * 2 * NOTCH_MM * 3.0 * 2.5 + 1e-12  # a groove: 2 notch widths x edge x slab
    assert (notches == 0) == (notched == 0.0)


def test_edge_and_point_contacts_are_notched_apart():
    touching_edge = [Piece(0.0, 1.0, (rect(0, 0, 1, 1),)), Piece(1.0, 2.0, (rect(1, 0, 2, 1),))]
    touching_point = [Piece(0.0, 1.0, (rect(0, 0, 1, 1),)), Piece(1.0, 2.0, (rect(1, 1, 2, 2),))]
    self_touching = [Piece(0.0, 1.0, (rect(0, 0, 1, 1), rect(1, 1, 2, 2)))]
    separate = [Piece(0.0, 1.0, (rect(0, 0, 1, 1),)), Piece(1.0, 2.0, (rect(1.5, 0, 2, 1),))]
    for pieces, expect in ((touching_edge, 1), (touching_point, 1), (self_touching, 1), (separate, 0)):
        verts, tris, notches, notched = closed_sweep(pieces, NOTCH_MM)
        assert notches == expect
        assert weld_check(verts, tris) == (0, 0, 0)
        # without the notch the weld sees the contact: an edge in four triangles, or a shared vertex
        if expect:
            assert 0 < notched < 1e-2


def test_strip_meshes_falls_back_to_the_boolean_when_the_sweep_cannot_close(monkeypatch):
    from helpers import make_layout

    from lenticad.cad import mesh as mesh_mod
    from lenticad.cad.export import prepare
    from lenticad.cad.geometry import margin_boxes
    from lenticad.profiles import load_profile

    fab = prepare(make_layout([[5, 1, 1, 3], [3, 5, 1, 1]], seed=3), load_profile(), gray="luminance")
    strip = fab.strips[0]
    boxes = margin_boxes(fab.geometry, strip)
    swept = mesh_mod.strip_meshes(fab.geometry, strip, boxes, 1e-2, whole=True)
    monkeypatch.setattr(mesh_mod, "swept_solid", lambda pieces, **kw: None)
    fallback = mesh_mod.strip_meshes(fab.geometry, strip, boxes, 1e-2, whole=True)
    assert swept.mesher == {"clear": "sweep", "black": "sweep", "print": "sweep"}
    assert fallback.mesher == {"clear": "boolean", "black": "boolean", "print": "boolean"}
    for mat in ("clear", "black", "print"):
        v, t = fallback.arrays[mat]
        assert weld_check(v, t.astype(np.int64))[:2] == (0, 0)
        vs, ts = swept.arrays[mat]
        va, vb = weld_counts(vs, ts)[3], weld_counts(v, t)[3]
        # the same solid, up to the vertex grid (which moves each face by at most a step: surface x step)
        # and the notches (the sweep's run along a slab, the boolean's are 2 um cubes, ~1e-8 mm³ each)
        area = 0.5 * np.linalg.norm(np.cross(vs[ts[:, 1]] - vs[ts[:, 0]], vs[ts[:, 2]] - vs[ts[:, 0]]), axis=1).sum()
        assert abs(va - vb) <= swept.notch_volume_mm3[mat] + mesh_grid_mm(10.0) * area


def _lens_top(x0: float, x1: float, step: float, z0: float, slope: float, xc: float) -> np.ndarray:
    """A closed loop: a flat bottom at z = 0 and a sampled straight top z0 + slope (x - xc) from x1 back to x0."""
    xs = np.arange(x1, x0 - 1e-12, -step)
    top = np.stack([xs, z0 + slope * (xs - xc)], axis=1)
    return np.concatenate([np.array([[x0, 0.0], [x1, 0.0]]), top])


def test_shallow_crossings_near_a_vertex_still_close():
    """Two scanlines whose top surfaces cross at a shallow angle a few grid steps from a vertex of one of them
    (where rounding the crossing to the grid leaves two points a grid step from both boundaries, and each edge
    once decided alone which lay on it: open edges at train scale, then the 3-D boolean): every case closes."""
    grid = mesh_grid_mm(500.0)  # a train-scale print's grid (0.12 um)
    rng = np.random.default_rng(7)
    failed = []
    for case in range(120):
        xc = 400.0 + rng.uniform(-1, 1)
        angle = rng.uniform(0.005, 0.1)  # radians between the two tops
        step_b, step_a = rng.uniform(0.05, 0.12), rng.uniform(0.2, 0.3)
        x0, x1 = xc - 1.0, xc + 1.0
        b = _lens_top(x0, x1, step_b, 39.0, -0.2, xc)
        # put A's crossing with B within 0..12 grid steps of one of B's vertices
        vertex_x = b[2 + int(np.argmin(np.abs(b[2:, 0] - xc))), 0]
        cross_x = vertex_x + rng.uniform(-12, 12) * grid
        a = _lens_top(x0, x1, step_a, 39.0 + (-0.2) * (cross_x - xc), -0.2 + angle, cross_x)
        pieces = [Piece(0.0, 2.5, (b,)), Piece(2.5, 5.0, (a,))]
        result = closed_sweep(pieces, NOTCH_MM, grid_mm=grid, why=(why := []))
        if result is None:
            failed.append((case, why))
            continue
        assert weld_check(result[0], result[1]) == (0, 0, 0), case
    assert not failed


def test_a_fallback_says_why_and_which_strip(monkeypatch, tmp_path):
    import warnings

    from helpers import make_layout

    from lenticad.cad import mesh as mesh_mod
    from lenticad.cad.export import export_print
    from lenticad.profiles import load_profile

    def refuse(pieces, why=None, **kw):
        why.append("a reason from the sweep")
        return None

    monkeypatch.setattr(mesh_mod, "swept_solid", refuse)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        manifest = export_print(make_layout([[5, 1, 1, 3]], seed=3), load_profile(), tmp_path, step=False, jobs=1)
    said = [str(w.message) for w in caught if "3-D boolean" in str(w.message)]
    assert any("strip 0 (clear)" in m and "a reason from the sweep" in m for m in said), said
    assert manifest["strips"][0]["mesher"]["clear"] == "boolean"
    assert manifest["strips"][0]["mesher_fallback"]["clear"] == "a reason from the sweep"
