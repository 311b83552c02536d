"""Watertight meshes from the same 2-D profiles as the B-rep, not from its tessellation.

Lens arcs are sampled to a chordal tolerance in mm: a uniform step ``sqrt(8 tol / max|sag''|)``
over each arc, halved until the sampled polyline's largest vertical deviation from the exact sag
(measured at 16 points per chord) is within ``tol``; the measured deviation is reported. Each slab's
faces of one material are one prism; a strip's prisms and margin boxes are meshed per material by
sweeping their cross-sections along y (:mod:`lenticad.cad.sweep`, no 3-D boolean), or, where that does
not close a mesh, unioned with manifold3d (the fallback, recorded as the strip's ``mesher``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)
from .geometry import Arc, Box, PrintGeometry, ProfileFace
from .tiles import Strip


def sample_arc(arc: Arc, tol_mm: float, grid_mm: float | None = None) -> tuple[np.ndarray, float]:
    """(N, 2) points along ``arc`` from start to end, and their measured max deviation from the sag; with
    ``grid_mm`` the points are on that grid (:func:`~lenticad.cad.sweep.on_grid`) and the deviation is that
    of the rounded polyline (chords are not made shorter than 4 grid steps)."""
    from .sweep import on_grid

    d = arc.design
    lo, hi = sorted((arc.x_start, arc.x_end))
    span = hi - lo
    probe = np.linspace(lo, hi, 257) - arc.x_centre
    curv = float(np.max(np.abs(d.base_surface.sag_dd(probe)))) if span > 0 else 0.0
    n = max(1, int(np.ceil(span / np.sqrt(8 * tol_mm / curv)))) if curv > 0 else 1
    while True:
        xs = np.linspace(arc.x_start, arc.x_end, n + 1)
        zs = arc.z(xs)
        if grid_mm:
            xs, zs = on_grid(xs, grid_mm), on_grid(zs, grid_mm)
        f = np.linspace(0, 1, 18)[1:-1]
        xm = xs[:-1, None] + (xs[1:] - xs[:-1])[:, None] * f[None, :]
        zm = zs[:-1, None] + (zs[1:] - zs[:-1])[:, None] * f[None, :]
        dev = float(np.max(np.abs(zm - arc.z(xm)))) if n > 0 else 0.0
        finest = grid_mm is not None and span / (2 * n) < 4 * grid_mm
        if dev <= tol_mm or n > 1_000_000 or finest:
            return np.stack([xs, zs], axis=1), dev
        n *= 2


def face_polygon(face: ProfileFace, tol_mm: float, grid_mm: float | None = None) -> tuple[np.ndarray, float]:
    """(N, 2) vertices of a face's loop, arcs sampled (on ``grid_mm`` if given); and the worst arc
    deviation."""
    from .sweep import on_grid

    pts = []
    worst = 0.0
    for seg in face.segments:
        if isinstance(seg, Arc):
            p, dev = sample_arc(seg, tol_mm, grid_mm)
            worst = max(worst, dev)
            pts.append(p[:-1])
        else:
            pts.append(np.array([seg.p0]) if not grid_mm else on_grid(np.array([seg.p0]), grid_mm))
    return np.concatenate(pts, axis=0), worst


def estimate_triangles(geom: PrintGeometry, strip: Strip, tol_mm: float, samples: int = 8) -> int:
    """About how many triangles the meshes of ``strip`` hold at chordal tolerance ``tol_mm``, before building them:
    the cross-section vertices of up to ``samples`` of its scanlines (arcs sampled exactly as the meshes are), each
    swept along its scanline (two triangles per vertex edge, both materials and the joint print mesh)."""
    rows = list(range(strip.row_start, strip.row_end))
    if not rows:
        return 0
    picks = sorted({rows[int(i)] for i in np.linspace(0, len(rows) - 1, min(samples, len(rows)))})
    vertices = 0
    for r in picks:
        for slab in geom.source.build(r, strip.column).slabs:
            for face in slab.faces:
                vertices += len(face_polygon(face, tol_mm)[0])
    return int(2 * 2 * vertices * len(rows) / len(picks))  # 2 triangles per edge; the print mesh again


#: Bytes of memory per triangle a strip's meshing may hold at its peak (float64 vertices and int64 indices, the
#: manifold's copy, the STL and 3MF writers' buffers): a deliberately generous estimate, not a measurement; it only
#: decides when an export is refused as too large for the memory.
MESH_BYTES_PER_TRIANGLE = 2048


#: Half-width of the notch cut around a pinch (mm): far below the printer's resolution (42 um voxels).
PINCH_NOTCH_MM = 1e-3


class _Manifolds(dict):
    """Per material a manifold3d Manifold, made from the mesh arrays the first time it is asked for (the
    export needs only the arrays)."""

    def __init__(self, arrays: dict, built: dict):
        super().__init__(built)
        self._arrays = arrays

    def __missing__(self, mat: str):
        import manifold3d as m3d

        verts, tris = self._arrays[mat]
        self[mat] = _manifold64(verts, tris) if len(tris) else m3d.Manifold()
        return self[mat]


@dataclass
class StripMesh:
    """Per material a manifold, the worst measured chordal deviation and the pinches notched apart."""

    manifolds: dict
    deviation_mm: float
    pinches: dict | None = None
    arrays: dict | None = None  # per material (and "print" when asked) (V, 3) float64, (T, 3) uint32
    mesher: dict | None = None  # per mesh "sweep" (built directly) or "boolean" (the fallback)
    notch_volume_mm3: dict | None = None  # per mesh, the volume the sweep's pinch notches removed
    fallback_reasons: dict | None = None  # per mesh made by the boolean, why the sweep did not close it


@numba.njit(cache=True)
def _welded_index(bits):  # pragma: no cover - compiled
    """For (V, 3) uint64 coordinate bit patterns: each vertex's first vertex at the same position (itself
    when alone), by open addressing, O(V)."""
    n = bits.shape[0]
    size = 2
    while size < 2 * n:
        size *= 2
    table = np.full(size, -1, np.int64)
    first = np.empty(n, np.int64)
    for i in range(n):
        h = (bits[i, 0] * np.uint64(0x9E3779B97F4A7C15)) ^ (bits[i, 1] * np.uint64(0xC2B2AE3D27D4EB4F))
        h ^= bits[i, 2] * np.uint64(0x165667B19E3779F9)
        h ^= h >> np.uint64(29)
        slot = np.int64(h & np.uint64(size - 1))
        first[i] = i
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                break
            if bits[j, 0] == bits[i, 0] and bits[j, 1] == bits[i, 1] and bits[j, 2] == bits[i, 2]:
                first[i] = j
                break
            slot = (slot + 1) & (size - 1)
    return first


def pinch_boxes(verts: np.ndarray, tris: np.ndarray, notch_mm: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Boxes ``(lo, hi)`` around every pinch of a mesh (V, 3), (T, 3): an edge that four faces share once
    vertices are welded by position, or a vertex manifold3d keeps twice where two parts touch at a point.

    Two scanlines whose element boundaries lie at the same x with the walls facing opposite ways (a bare
    pixel beside a lens in one, the lens beside the bare pixel in the next) touch only along that edge:
    the union is a 2-manifold with the edge's vertices doubled, but a file that shares vertices by
    position (STL, and every reader that welds) sees an edge in four triangles.
    """
    coords = np.ascontiguousarray(verts, dtype=np.float64) + 0.0  # -0.0 -> 0.0: equal positions, equal bits
    first = _welded_index(coords.view(np.uint64))
    doubled = first != np.arange(len(first))
    if not doubled.any():
        return []
    shared = np.zeros(len(first), dtype=bool)
    shared[first[doubled]] = True
    shared[doubled] = True
    t = first[tris]  # welded
    near = shared[tris].any(axis=1)  # every triangle of a pinch edge has its ends doubled
    t = t[near]
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    e, uses = np.unique(edges, axis=0, return_counts=True)
    boxes = []
    on_edge = set()
    for a, b in e[uses > 2]:
        lo, hi = np.minimum(coords[a], coords[b]), np.maximum(coords[a], coords[b])
        boxes.append((lo - notch_mm, hi + notch_mm))
        on_edge.update((int(a), int(b)))
    for v in np.unique(first[doubled]):
        if int(v) not in on_edge:  # touching at a point only
            boxes.append((coords[v] - notch_mm, coords[v] + notch_mm))
    return boxes


def notch_pinches(manifold, notch_mm: float = PINCH_NOTCH_MM):
    """``manifold`` with a notch ``notch_mm`` wide cut around each pinch (:func:`pinch_boxes`), so that its
    parts no longer touch along an edge or at a point; the number of notches (0: unchanged) and the
    result's :func:`mesh_arrays`."""
    import manifold3d as m3d

    arrays = mesh_arrays(manifold)
    boxes = pinch_boxes(*arrays, notch_mm)
    if not boxes:
        return manifold, 0, arrays
    cut = manifold - m3d.Manifold.batch_boolean([_box(lo, hi) for lo, hi in boxes], m3d.OpType.Add)
    return cut, len(boxes), mesh_arrays(cut)


def _prism(polys: list[np.ndarray], y0: float, y1: float):
    """The solid over ``y0 .. y1`` whose (x, z) cross-section is ``polys`` (CCW outer loops, CW holes),
    built with exact vertex coordinates: x and z exactly the profile's, y exactly ``y0`` or ``y1``.

    (Extruding along z and rotating by 90 degrees moves every vertex by rounding, so faces that should meet
    an exact neighbour, such as the margin frame at the print's top height, miss it by an ulp and leave
    slivers and edges used four times.)
    """
    import manifold3d as m3d

    polys = [np.asarray(p, dtype=np.float64) for p in polys if len(p) >= 3]
    if not polys:
        return m3d.Manifold()
    pts = np.concatenate(polys, axis=0)
    tri = np.asarray(m3d.triangulate(polys), dtype=np.int64)
    n = pts.shape[0]
    verts = np.empty((2 * n, 3))
    verts[:n, 0], verts[:n, 1], verts[:n, 2] = pts[:, 0], y0, pts[:, 1]
    verts[n:, 0], verts[n:, 1], verts[n:, 2] = pts[:, 0], y1, pts[:, 1]
    # a CCW loop in (x, z) has its normal along x × z = -y: as given it faces y0, reversed it faces y1
    faces = [tri, tri[:, ::-1] + n]
    start = 0
    for p in polys:
        k = np.arange(len(p)) + start
        k1 = np.roll(k, -1)
        faces.append(np.stack([k, k1 + n, k1], axis=1))
        faces.append(np.stack([k, k + n, k1 + n], axis=1))
        start += len(p)
    return _manifold64(verts, np.concatenate(faces))


def _manifold64(verts: np.ndarray, tris: np.ndarray):
    """A manifold from exact float64 vertices (V, 3) and triangles (T, 3)."""
    import manifold3d as m3d

    mesh = m3d.Mesh64(
        vert_properties=np.ascontiguousarray(verts, dtype=np.float64),
        tri_verts=np.ascontiguousarray(tris, dtype=np.uint64),
    )
    return m3d.Manifold(mesh)


def box_arrays(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (8, 3), triangles (12, 3), outward) of an axis-aligned box with its corners exactly ``lo``, ``hi``."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ],
        dtype=np.float64,
    )
    t = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ]
    )
    return v, t


def _box(lo, hi):
    """An axis-aligned box with its corners exactly ``lo`` and ``hi`` (no translation rounding)."""
    return _manifold64(*box_arrays(lo, hi))


def _slab_manifold(polys: list[np.ndarray], y0: float, y1: float):
    """One material's faces of a slab merged in 2-D (Clipper2), extruded over ``y0 .. y1``.

    Clipper2 works on a fixed-point grid, so its output vertices are the input vertices rounded (by up to
    ~1e-10 mm): each is put back exactly on the input vertex it came from, so that heights shared with the
    margin frame (the print's top plane) stay exactly equal and the union leaves no slivers.
    """
    from scipy.spatial import cKDTree

    from .regions import nonzero_section

    src = [np.ascontiguousarray(p, dtype=np.float64) for p in polys]
    cs = nonzero_section(src)
    merged = [np.asarray(p, dtype=np.float64) for p in cs.to_polygons()]
    if merged:
        exact = np.concatenate(src, axis=0)
        tree = cKDTree(exact)
        scale = max(1.0, float(np.max(np.abs(exact))))
        for p in merged:
            dist, idx = tree.query(p)
            near = dist <= 1e-7 * scale
            p[near] = exact[idx[near]]
    return _prism(merged, y0, y1)


def swept_solid(pieces: list, notch_mm: float = PINCH_NOTCH_MM, grid_mm: float | None = None, why: list | None = None):
    """The closed mesh of a union of y-prisms built directly (:func:`~lenticad.cad.sweep.closed_sweep`),
    notched at pinches: ``(verts, tris, notches, notch_volume_mm3)``, or None where that gives no closed
    2-manifold (``why`` then gets the reason)."""
    from .sweep import closed_sweep

    return closed_sweep(pieces, notch_mm, grid_mm=grid_mm, why=why)


def _boolean_solid(pieces: list, boxes: list[Box]):
    """The fallback: one prism per piece unioned in 3-D (manifold3d), pinches notched; (manifold, notches,
    arrays)."""
    import manifold3d as m3d

    parts = [_slab_manifold(list(p.loops), p.y0, p.y1) for p in pieces] + [_box(b.lo, b.hi) for b in boxes]
    union = m3d.Manifold.batch_boolean(parts, m3d.OpType.Add) if parts else m3d.Manifold()
    return notch_pinches(union)


def strip_meshes(geom: PrintGeometry, strip: Strip, boxes: list[Box], tol_mm: float, whole: bool = False) -> StripMesh:
    """The clear and black triangle meshes of one strip (closed 2-manifolds, mm), lens arcs sampled to
    ``tol_mm``; with ``whole`` also both materials as one solid (``arrays["print"]``, for inspection).

    Each is swept directly from the scanline profiles (:mod:`lenticad.cad.sweep`); where that does not give
    a closed 2-manifold, the prisms are unioned in 3-D instead (``StripMesh.mesher`` says which)."""

    from .sweep import Piece, mesh_grid_mm

    pieces: dict[str, list] = {"clear": [], "black": []}
    worst = 0.0
    grid = mesh_grid_mm(max(geom.width_mm, geom.depth_mm, geom.z_top))  # the print's: tiles share it
    for line in geom.strip_scanlines(strip):
        for slab in line.slabs:
            polys: dict[str, list[np.ndarray]] = {"clear": [], "black": []}
            for face in slab.faces:
                poly, dev = face_polygon(face, tol_mm, grid)
                worst = max(worst, dev)
                polys[face.material].append(poly)
            for mat, ps in polys.items():
                if ps:
                    pieces[mat].append(Piece(slab.y0, slab.y1, tuple(ps)))
    box_pieces = {"clear": [], "black": []}
    for box in boxes:
        (x0, y0, z0), (x1, y1, z1) = box.lo, box.hi
        rect = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]], dtype=np.float64)
        box_pieces[box.material].append(Piece(y0, y1, (rect,)))
    wanted = {"clear": pieces["clear"] + box_pieces["clear"], "black": pieces["black"] + box_pieces["black"]}
    if whole:
        wanted["print"] = wanted["clear"] + wanted["black"]
    out, pinches, arrays, mesher, notched, reasons = {}, {}, {}, {}, {}, {}
    for mat, ps in wanted.items():
        why: list[str] = []
        swept = swept_solid(ps, grid_mm=grid, why=why)
        if swept is not None:
            verts, tris, pinches[mat], notched[mat] = swept
            arrays[mat] = (verts, tris.astype(np.uint32))
            mesher[mat] = "sweep"
        else:
            mat_boxes = [b for b in boxes if b.material == mat or mat == "print"]
            manifold, pinches[mat], arrays[mat] = _boolean_solid(
                pieces[mat] if mat != "print" else pieces["clear"] + pieces["black"], mat_boxes
            )
            mesher[mat] = "boolean"
            reasons[mat] = "; ".join(why) or "the sweep gave no closed mesh"
            notched[mat] = None  # not measured (the boolean's notches are 2 um cubes around each pinch)
            if mat != "print":
                out[mat] = manifold
    two = ("clear", "black")
    manifolds = _Manifolds({m: arrays[m] for m in two}, out)
    return StripMesh(manifolds, worst, {m: pinches[m] for m in two}, arrays, mesher, notched, reasons or None)


def mesh_arrays(manifold) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices and (T, 3) uint32 triangles of a manifold."""
    mesh = manifold.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3], np.asarray(mesh.tri_verts, dtype=np.uint32)
