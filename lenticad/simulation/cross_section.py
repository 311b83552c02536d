"""One scanline of the print as the export builds it, as flat arrays a ray tracer walks.

The faces come from :mod:`lenticad.cad.geometry` (the one definition of the printed geometry): the
content slab of every tile column at the scanline, plus the clear side margins. Every face becomes a
counter-clockwise loop of straight segments; lens arcs are sampled either to the export's chordal
tolerance with facet normals (``exact = False``: the mesh as a shop prints it) or finely with the exact
surface normal interpolated along each chord (``exact = True``: the designed lens). Segments are
bucketed by x into bins an eighth of a pixel wide, so a ray only tests the segments of the bins it crosses.

With ``printed`` (a :class:`~lenticad.optics.printed.PrintedSurfaceModel`) every lens arc is the surface the
printer builds for it instead (the ``voxels`` effect: the layer staircase over the lateral voxels, levelled),
the same polyline the solve's printed-surface landing tables trace (its nodes, facet normals; the arc's end
points kept so that the faces stay closed).

With ``image_plane`` the image surface under every pixel is added as *marker* segments (face ``-1``,
``column`` the physical pixel): an opaque image plane that ends a ray where it meets it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cad.geometry import BLACK, CLEAR, Arc, PrintGeometry
from ..cad.mesh import sample_arc

#: Material codes of the trace.
AIR, CLEAR_M, BLACK_M = 0, 1, 2
MATERIAL_CODE = {CLEAR: CLEAR_M, BLACK: BLACK_M}
#: x bins per pixel column (bin edges on pixel boundaries, where the black columns' sides are).
BINS_PER_PIXEL = 8

#: Chordal tolerance (mm) of the "exact" arcs: the chords only carry the hit point (their normals are the
#: design's), 0.1 um off the surface at most (a 0.5 mm pixel is 5000 times wider).
EXACT_TOLERANCE_MM = 1e-4


@dataclass
class CrossSection:
    """A scanline's x-z cross-section. Segments (S, 4) as ``x0, z0, x1, z1`` (mm), CCW within their face;
    ``normals`` (S, 4) the outward unit normal at each end; ``face`` (S,) the face of each (-1 a marker of the
    image plane); ``column`` (S,) a marker's physical pixel (else -1); ``face_material`` (F,) material codes;
    ``bin_start`` (B + 1,) and ``bin_segment`` the segments of each x bin (CSR, bins ``bin_mm`` wide from
    ``bin_x0_mm``)."""

    segments: np.ndarray
    normals: np.ndarray
    face: np.ndarray
    column: np.ndarray
    face_material: np.ndarray
    bin_x0_mm: float
    bin_mm: float
    bin_start: np.ndarray
    bin_segment: np.ndarray
    width_mm: float
    z_top_mm: float
    arc_deviation_mm: float


def _facet_normals(p: np.ndarray) -> np.ndarray:
    """(N-1, 2) outward (right-hand) unit normals of the chords of a CCW polyline ``p`` (N, 2)."""
    d = np.diff(p, axis=0)
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _printed_points(arc: Arc, printed) -> np.ndarray:
    """(N, 2) the printed surface of ``arc`` (:func:`~lenticad.optics.printed.printed_surface` of its design
    over the design's aperture) from its start to its end point, both kept exactly."""
    from ..optics.printed import printed_surface

    d = arc.design
    poly = printed_surface(d.surface, d.half_width_mm, printed)
    x_aperture = arc.x_centre - d.decentre_mm  # the printed polyline's x is from the aperture's centre
    lo, hi = sorted((arc.x_start, arc.x_end))
    nodes = np.asarray(poly.xs) + x_aperture
    inner = nodes[(nodes > lo + 1e-9) & (nodes < hi - 1e-9)]
    xs = np.concatenate([[lo], inner, [hi]])
    zs = arc.z_top - poly.sag(xs - x_aperture)
    zs[0], zs[-1] = arc.z(lo), arc.z(hi)
    p = np.stack([xs, zs], axis=1)
    return p if arc.x_end > arc.x_start else p[::-1]


def _arc_points(arc: Arc, tol_mm: float, exact: bool, printed=None) -> tuple[np.ndarray, np.ndarray, float]:
    """Points (N, 2) along an arc in its loop's direction, the outward normal at each (N, 2) (empty: use the
    facets'), the deviation from the design."""
    if printed is not None:
        p = _printed_points(arc, printed)
        return p, np.empty((0, 2)), float(np.max(np.abs(p[:, 1] - arc.z(p[:, 0]))))
    p, dev = sample_arc(arc, tol_mm)
    if not exact:
        return p, np.empty((0, 2)), dev
    dzdx = -arc.design.base_surface.slope(p[:, 0] - arc.x_centre)
    sign = 1.0 if arc.x_end > arc.x_start else -1.0
    t = sign * np.stack([np.ones_like(dzdx), dzdx], axis=1)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return p, np.stack([t[:, 1], -t[:, 0]], axis=1), dev


def _face_loop(face, tol_mm: float, exact: bool, printed=None) -> tuple[np.ndarray, np.ndarray, float]:
    """Segments (S, 4) and end normals (S, 4) of one face, oriented counter-clockwise."""
    segs, nrms, worst = [], [], 0.0
    for seg in face.segments:
        if isinstance(seg, Arc):
            p, vn, dev = _arc_points(seg, tol_mm, exact, printed)
            worst = max(worst, dev)
            s = np.concatenate([p[:-1], p[1:]], axis=1)
            if len(vn):
                n = np.concatenate([vn[:-1], vn[1:]], axis=1)
            else:
                fn = _facet_normals(p)
                n = np.concatenate([fn, fn], axis=1)
        else:
            p = np.array([seg.p0, seg.p1], dtype=np.float64)
            s = p.reshape(1, 4)
            fn = _facet_normals(p)
            n = np.concatenate([fn, fn], axis=1)
        segs.append(s)
        nrms.append(n)
    s = np.concatenate(segs)
    n = np.concatenate(nrms)
    area = 0.5 * float(np.sum(s[:, 0] * s[:, 3] - s[:, 2] * s[:, 1]))
    if area < 0:  # clockwise: reverse the loop (normals computed for the other direction flip)
        s = s[::-1][:, [2, 3, 0, 1]]
        n = -n[::-1][:, [2, 3, 0, 1]]
    return s, n, worst


def cross_section(
    geom: PrintGeometry, row: int, *, tolerance_mm: float, exact: bool, image_plane: bool, printed=None
) -> CrossSection:
    """The cross-section of scanline ``row`` at its centre (the content slab of every tile column); lens arcs as
    ``printed`` builds them when given (else designed: ``exact`` or chords of ``tolerance_mm``)."""
    src = geom.source
    segs, nrms, faces, mats = [], [], [], []
    worst = 0.0
    loops = []
    for k in range(geom.columns):
        slab = src.build(row, k).slabs[0]
        loops += list(slab.faces)
    tol = EXACT_TOLERANCE_MM if exact else tolerance_mm
    for f in loops:
        s, n, dev = _face_loop(f, tol, exact, printed)
        worst = max(worst, dev)
        segs.append(s)
        nrms.append(n)
        faces.append(np.full(len(s), len(mats), dtype=np.int64))
        mats.append(MATERIAL_CODE[f.material])
    m, W, zt = geom.margin_mm, geom.width_mm, geom.z_top
    for x0, x1 in ((0.0, m), (W - m, W)):
        if x1 - x0 <= 0:
            continue
        p = np.array([(x0, 0.0), (x1, 0.0), (x1, zt), (x0, zt), (x0, 0.0)])
        s = np.concatenate([p[:-1], p[1:]], axis=1)
        fn = _facet_normals(p)
        segs.append(s)
        nrms.append(np.concatenate([fn, fn], axis=1))
        faces.append(np.full(len(s), len(mats), dtype=np.int64))
        mats.append(CLEAR_M)
    columns = [np.full(len(s), -1, dtype=np.int64) for s in segs]
    if image_plane:
        xs, left, right = src.image_tops(row)
        s = np.stack([xs[:-1], left, xs[1:], right], axis=1)
        segs.append(s)
        nrms.append(np.zeros_like(s))
        faces.append(np.full(len(s), -1, dtype=np.int64))
        columns.append(np.arange(len(s), dtype=np.int64))
    S = np.ascontiguousarray(np.concatenate(segs), dtype=np.float64)
    pitch = src.pitch_mm / BINS_PER_PIXEL
    x0 = src.x_pixels - pitch * (np.ceil(src.x_pixels / pitch) + 1)
    nbins = int(np.ceil((W + pitch - x0) / pitch)) + 1
    lo = np.floor((np.minimum(S[:, 0], S[:, 2]) - 1e-9 - x0) / pitch).astype(np.int64)
    hi = np.floor((np.maximum(S[:, 0], S[:, 2]) + 1e-9 - x0) / pitch).astype(np.int64)
    lo, hi = np.clip(lo, 0, nbins - 1), np.clip(hi, 0, nbins - 1)
    count = hi - lo + 1
    seg_of = np.repeat(np.arange(len(S)), count)
    bin_of = np.repeat(lo, count) + (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count))
    order = np.argsort(bin_of, kind="stable")
    start = np.zeros(nbins + 1, dtype=np.int64)
    np.cumsum(np.bincount(bin_of, minlength=nbins), out=start[1:])
    return CrossSection(
        segments=S,
        normals=np.ascontiguousarray(np.concatenate(nrms), dtype=np.float64),
        face=np.concatenate(faces),
        column=np.concatenate(columns),
        face_material=np.asarray(mats, dtype=np.int64),
        bin_x0_mm=float(x0),
        bin_mm=float(pitch),
        bin_start=start,
        bin_segment=seg_of[order].astype(np.int64),
        width_mm=float(W),
        z_top_mm=float(zt),
        arc_deviation_mm=worst,
    )
