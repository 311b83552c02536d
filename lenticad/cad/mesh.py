"""Watertight meshes (manifold3d) from the same 2-D profiles as the B-rep, not from its tessellation.

Lens arcs are sampled to a chordal tolerance in mm: a uniform step ``sqrt(8 tol / max|sag''|)``
over each arc, halved until the sampled polyline's largest vertical deviation from the exact sag
(measured at 16 points per chord) is within ``tol``; the measured deviation is reported. Each slab's
faces of one material become one CrossSection (Clipper2 union), extruded along y; a strip's
extrusions and margin boxes are unioned per material.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Arc, Box, PrintGeometry, ProfileFace
from .tiles import Strip


def sample_arc(arc: Arc, tol_mm: float) -> tuple[np.ndarray, float]:
    """(N, 2) points along ``arc`` from start to end, and their measured max deviation from the sag."""
    d = arc.design
    lo, hi = sorted((arc.x_start, arc.x_end))
    span = hi - lo
    probe = np.linspace(lo, hi, 257) - arc.x_centre
    curv = float(np.max(np.abs(d.base_surface.sag_dd(probe)))) if span > 0 else 0.0
    n = max(1, int(np.ceil(span / np.sqrt(8 * tol_mm / curv)))) if curv > 0 else 1
    while True:
        xs = np.linspace(arc.x_start, arc.x_end, n + 1)
        zs = arc.z(xs)
        f = np.linspace(0, 1, 18)[1:-1]
        xm = xs[:-1, None] + (xs[1:] - xs[:-1])[:, None] * f[None, :]
        zm = zs[:-1, None] + (zs[1:] - zs[:-1])[:, None] * f[None, :]
        dev = float(np.max(np.abs(zm - arc.z(xm)))) if n > 0 else 0.0
        if dev <= tol_mm or n > 1_000_000:
            return np.stack([xs, zs], axis=1), dev
        n *= 2


def face_polygon(face: ProfileFace, tol_mm: float) -> tuple[np.ndarray, float]:
    """(N, 2) vertices of a face's loop, arcs sampled; and the worst arc deviation."""
    pts = []
    worst = 0.0
    for seg in face.segments:
        if isinstance(seg, Arc):
            p, dev = sample_arc(seg, tol_mm)
            worst = max(worst, dev)
            pts.append(p[:-1])
        else:
            pts.append(np.array([seg.p0]))
    return np.concatenate(pts, axis=0), worst


@dataclass
class StripMesh:
    """Per material a manifold, and the worst measured chordal deviation."""

    manifolds: dict
    deviation_mm: float


def _slab_manifold(polys: list[np.ndarray], y0: float, y1: float):
    import manifold3d as m3d

    cs = m3d.CrossSection([np.ascontiguousarray(p) for p in polys], m3d.FillRule.NonZero)
    return cs.extrude(y1 - y0).rotate((90.0, 0.0, 0.0)).translate((0.0, y1, 0.0))


def strip_meshes(geom: PrintGeometry, strip: Strip, boxes: list[Box], tol_mm: float) -> StripMesh:
    import manifold3d as m3d

    parts: dict[str, list] = {"clear": [], "black": []}
    worst = 0.0
    for line in geom.strip_scanlines(strip):
        for slab in line.slabs:
            polys: dict[str, list[np.ndarray]] = {"clear": [], "black": []}
            for face in slab.faces:
                poly, dev = face_polygon(face, tol_mm)
                worst = max(worst, dev)
                polys[face.material].append(poly)
            for mat, ps in polys.items():
                if ps:
                    parts[mat].append(_slab_manifold(ps, slab.y0, slab.y1))
    for box in boxes:
        (x0, y0, z0), (x1, y1, z1) = box.lo, box.hi
        parts[box.material].append(m3d.Manifold.cube((x1 - x0, y1 - y0, z1 - z0)).translate((x0, y0, z0)))
    out = {mat: m3d.Manifold.batch_boolean(ps, m3d.OpType.Add) if ps else m3d.Manifold() for mat, ps in parts.items()}
    return StripMesh(out, worst)


def mesh_arrays(manifold) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices and (T, 3) uint32 triangles of a manifold."""
    mesh = manifold.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3], np.asarray(mesh.tri_verts, dtype=np.uint32)
