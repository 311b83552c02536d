"""Per-scanline 2-D profiles (x across the print, z up) of everything that is printed.

Frame: x from 0 to the print's full width (margins included), y along the print (scanline ``r``
occupies ``y = margin + r*h .. margin + (r+1)*h``), z up from the build plate. By default all lens
vertices lie on the plane ``z = z_top`` (aligned lens surfaces, paper Figure 5b); each lens's image
surface sits at its own focal depth below it, and its pixels hang under the image surface as black
columns whose thickness makes the gray. With ``align = "image"`` (paper Figure 5a, the comparison the
paper rejected) every image surface lies on one plane and each lens's vertex sits its own depth above
it (:class:`VertexHeights`). Pixels are mirrored under their lens: bin ``j`` of a lens
starting at column ``s`` of width ``w`` is printed in column ``s + w - 1 - j``.

Each scanline's content slab is cut into simple faces without holes (OCCT checks and writes faces
with many holes in quadratic time): one *upper* clear face (the lens arcs and flat no-lens tops over
the image surfaces), one *lower* clear face (build plate up to the black bottoms) and one black face
per run of adjacent inked pixels whose columns overlap.
The last ``baffle_mm`` of every scanline but the last is a baffle slab: a black wall from the base
up to just under the lowest lens rim, clear lens tops above it and clear base below. Margins are
clear boxes.

A print wider than the tray is cut across x into tile columns; each scanline is cut at the element
boundary at or before each nominal cut, so no lens is ever split and neighbouring tiles interlock
along a stepped edge (one step per scanline). Profiles are built on demand, per scanline and tile
column, from a compact :class:`ScanlineSource` (element widths, design indices, thicknesses):
a worker given a few rows builds only those, so memory does not grow with the print. Faces are loops of
:class:`Line` and :class:`Arc` segments, exact: the CAD module
turns arcs into rational Béziers, the mesh module samples them to a chordal tolerance.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from ..exceptions import ParameterError
from ..layout import NO_LENS_WIDTH, Layout, physical_pixels
from ..solver.lenses import LensDesign

CLEAR, BLACK = "clear", "black"

LOWER_CHUNK = 32  # pixels per piece of a scanline's lower clear face, for OCCT's STEP translator
DIRECT_STEP_CHUNK = 64  # the same for lenticad's STEP writer: fewer cut faces (0.8 % smaller files); OCCT
# reads the clear file about as fast as with 32 (within the run-to-run noise of benchmarks/bench_step_writer.py)


@dataclass(frozen=True)
class VertexHeights:
    """Where each element's top (lens vertex, or a bare pixel's flat top) sits, in mm.

    ``align = "lenses"``: every vertex on ``z_top`` (Figure 5b). ``align = "image"``: every image surface on
    ``image_z`` (the deepest element's) and each vertex its own depth above it, the depth of its image surface's
    deepest point (a bare pixel's skin) (Figure 5a).
    """

    z_top: float
    align: str = "lenses"
    image_z: float = 0.0
    skin_mm: float = 0.0

    def __call__(self, design: LensDesign | None) -> float:
        if self.align == "lenses":
            return self.z_top
        depth = self.skin_mm if design is None else design.thickness_mm
        return float(np.round((self.image_z + depth) / GRID_MM) * GRID_MM)


ALIGNMENTS = ("lenses", "image")


@dataclass(frozen=True)
class Line:
    """Straight segment from ``p0`` to ``p1``, points (x, z) in mm."""

    p0: tuple[float, float]
    p1: tuple[float, float]


@dataclass(frozen=True)
class Arc:
    """Lens surface ``z = z_top - sag(x - x_centre)`` from ``x_start`` to ``x_end``.

    ``x_centre`` is the lens vertex: the cell's centre, moved by the decentre of a rotated lens;
    ``sag`` is the design's surface about its vertex.
    """

    design: LensDesign
    x_centre: float
    z_top: float
    x_start: float
    x_end: float

    def z(self, x):
        """Height (mm) of the arc's lens surface at ``x`` (mm, array or scalar): top minus the design's sag."""
        return self.z_top - self.design.base_surface.sag(np.asarray(x, dtype=np.float64) - self.x_centre)

    @property
    def p0(self) -> tuple[float, float]:
        """The arc's start point (x, z) in mm."""
        return (self.x_start, float(self.z(self.x_start)))

    @property
    def p1(self) -> tuple[float, float]:
        """The arc's end point (x, z) in mm."""
        return (self.x_end, float(self.z(self.x_end)))


Segment = Line | Arc


@dataclass(frozen=True)
class ProfileFace:
    """A closed loop of segments (counter-clockwise in x-z) of one material."""

    material: str
    segments: tuple[Segment, ...]


@dataclass(frozen=True)
class Slab:
    """Faces extruded together over ``y0 .. y1``."""

    y0: float
    y1: float
    faces: tuple[ProfileFace, ...]


@dataclass(frozen=True)
class Box:
    """A clear or black axis-aligned box (margins)."""

    material: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass
class ScanlineGeometry:
    """The profile (x-z cross-section, mm) of one scanline: clear faces and black columns, exact."""

    row: int
    slabs: list[Slab]


@dataclass
class ScanlineSource:
    """What the profiles of scanlines ``row0 ..`` are built from (picklable, small).

    Arrays: ``widths`` (E,) element widths in pixels and ``design_index`` (E,) into ``designs``
    (-1 for a bare pixel), scanline ``i`` holding elements ``row_offsets[i] .. row_offsets[i+1]``;
    ``thickness`` (rows, m) black thickness per physical column ``col0 .. col0 + m - 1`` (mm);
    ``cuts`` (rows, K+1) the pixel column where each tile column starts, per scanline (first 0, last n).
    """

    row0: int
    total_rows: int
    widths: np.ndarray
    design_index: np.ndarray
    row_offsets: np.ndarray
    thickness: np.ndarray
    cuts: np.ndarray
    designs: list
    pitch_mm: float
    scanline_mm: float
    baffle_mm: float
    skin_mm: float
    x_pixels: float
    margin_mm: float
    z_top: float
    z_baffle: float
    base_mm: float
    col0: int = 0
    lower_chunk_px: int = LOWER_CHUNK  # pixels per piece of a scanline's lower clear face (see scanline_faces)
    vertex: VertexHeights | None = None  # None: every vertex on z_top (aligned lens surfaces)
    black_lift: float = 0.0  # part of each lens's black above its image surface (0: all below; see scanline_faces)

    def vertex_z(self, design: LensDesign | None) -> float:
        """The z (mm) of an element's top: its lens vertex, or a bare pixel's flat top."""
        return self.z_top if self.vertex is None else self.vertex(design)

    @property
    def rows(self) -> int:
        """Number of scanlines."""
        return int(self.row_offsets.size - 1)

    @property
    def columns(self) -> int:
        """Tile columns across x."""
        return int(self.cuts.shape[1] - 1)

    def elements(self, row: int) -> list[tuple[int, LensDesign | None]]:
        """Scanline ``row``'s elements left to right: (width in pixels, its lens design or None for a bare pixel)."""
        i = row - self.row0
        a, b = int(self.row_offsets[i]), int(self.row_offsets[i + 1])
        return [(int(w), None if k < 0 else self.designs[k]) for w, k in zip(self.widths[a:b], self.design_index[a:b])]

    def x_range(self, row: int, column: int) -> tuple[float, float]:
        """x (mm) where scanline ``row``'s part of tile column ``column`` starts and ends."""
        c = self.cuts[row - self.row0]
        return self.x_pixels + int(c[column]) * self.pitch_mm, self.x_pixels + int(c[column + 1]) * self.pitch_mm

    def image_tops(self, row: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scanline ``row``'s image surface as printed: pixel boundaries ``xs`` (n+1,) in mm and the surface's z
        at each pixel's left and right edge, (n,) each (every lens's image surface; a bare pixel's under its
        skin). The black column of pixel ``i`` hangs from this surface."""
        n = int(self.cuts[row - self.row0, -1])
        xs = self.x_pixels + np.arange(n + 1) * self.pitch_mm
        left, right = np.empty(n), np.empty(n)
        col = 0
        for w, d in self.elements(row):
            z_v = self.vertex_z(d)
            left[col : col + w], right[col : col + w] = _image_tops(d, self.pitch_mm, w, z_v, self.skin_mm)
            col += w
        return xs, left, right

    def build(self, row: int, column: int) -> ScanlineGeometry:
        """The slabs of scanline ``row`` inside tile column ``column``."""
        i = row - self.row0
        c0, c1 = int(self.cuts[i, column]), int(self.cuts[i, column + 1])
        elements, col = [], 0
        for w, d in self.elements(row):
            if c0 <= col < c1:
                elements.append((w, d))
            col += w
        x0 = self.x_pixels + c0 * self.pitch_mm
        y0 = self.margin_mm + row * self.scanline_mm
        h = self.scanline_mm
        last = row == self.total_rows - 1
        content_end = y0 + h - (0.0 if last else self.baffle_mm)
        frame = SlabFrame(self.pitch_mm, self.z_top, self.skin_mm, self.lower_chunk_px, self.vertex_z, self.black_lift)
        faces = scanline_faces(x0, elements, self.thickness[i, c0 - self.col0 : c1 - self.col0], frame)
        slabs = [Slab(y0, content_end, tuple(faces))]
        if not last:  # baffle slab: lens tops over a black wall over the clear base
            x_end = self.x_pixels + c1 * self.pitch_mm
            cells, col = [], c0
            for w, d in elements:
                cells.append((self.x_pixels + col * self.pitch_mm, self.x_pixels + (col + w) * self.pitch_mm, d))
                col += w
            top = _top_profile(cells, self.vertex_z)
            zb, base = self.z_baffle, self.base_mm
            slab_faces = (
                _loop(CLEAR, [(x0, zb), (x_end, zb)], top),
                polyline_loop(BLACK, [(x0, base), (x_end, base), (x_end, zb), (x0, zb)]),
                polyline_loop(CLEAR, [(x0, 0.0), (x_end, 0.0), (x_end, base), (x0, base)]),
            )
            slabs.append(Slab(content_end, y0 + h, slab_faces))
        return ScanlineGeometry(row, slabs)

    def subset(self, row_start: int, row_end: int, column: int | None = None) -> ScanlineSource:
        """The source of scanlines ``row_start .. row_end - 1`` only (and of one tile column's pixels)."""
        a, b = row_start - self.row0, row_end - self.row0
        cuts = self.cuts[a:b]
        lo, hi = (
            (self.col0, self.col0 + self.thickness.shape[1])
            if column is None
            else (int(cuts[:, column].min()), int(cuts[:, column + 1].max()))
        )
        e0, e1 = int(self.row_offsets[a]), int(self.row_offsets[b])
        used = np.unique(self.design_index[e0:e1])
        used = used[used >= 0]
        remap = np.full(len(self.designs), -1, dtype=np.int64)
        remap[used] = np.arange(used.size)
        di = self.design_index[e0:e1]
        return replace(
            self,
            row0=row_start,
            widths=self.widths[e0:e1].copy(),
            design_index=np.where(di >= 0, remap[np.maximum(di, 0)], -1) if remap.size else np.full_like(di, -1),
            row_offsets=self.row_offsets[a : b + 1] - e0,
            thickness=self.thickness[a:b, lo - self.col0 : hi - self.col0].copy(),
            cuts=cuts.copy(),
            designs=[self.designs[k] for k in used],
            col0=lo,
        )


@dataclass
class PrintGeometry:
    """Everything printed, in one frame. Sizes in mm. Scanline profiles are built on demand."""

    width_mm: float
    depth_mm: float  # along y
    source: ScanlineSource

    @property
    def z_top(self) -> float:
        """The plane of the lens vertices (the print's height)."""
        return self.source.z_top

    @property
    def margin_mm(self) -> float:
        """Clear frame around the pixel area (mm)."""
        return self.source.margin_mm

    @property
    def x_pixels(self) -> float:
        """x of the first pixel column."""
        return self.source.x_pixels

    @property
    def scanline_mm(self) -> float:
        """Height of one scanline along y (mm)."""
        return self.source.scanline_mm

    @property
    def rows(self) -> int:
        """Number of scanlines."""
        return self.source.total_rows

    @property
    def columns(self) -> int:
        """Tile columns across x (1 when the print fits the tray's width)."""
        return self.source.columns

    @property
    def scanlines(self) -> list[ScanlineGeometry]:
        """Every scanline, all tile columns' slabs together (built now: for small prints and tests)."""
        out = []
        for r in range(self.source.row0, self.source.row0 + self.source.rows):
            slabs = [slab for k in range(self.columns) for slab in self.source.build(r, k).slabs]
            out.append(ScanlineGeometry(r, slabs))
        return out

    def strip_scanlines(self, strip) -> Iterator[ScanlineGeometry]:
        """The scanlines of one strip (its rows, its tile column), built one at a time."""
        for r in range(strip.row_start, strip.row_end):
            yield self.source.build(r, strip.column)

    def for_strip(self, strip) -> PrintGeometry:
        """A copy holding only the data of ``strip``'s rows (what a worker needs)."""
        return replace(self, source=self.source.subset(strip.row_start, strip.row_end, strip.column))


def _clean(points: list[tuple[float, float]], closed: bool) -> list[tuple[float, float]]:
    """Drop repeated points and points in the middle of straight runs (an image plane crosses many
    pixel boundaries; each kept vertex would become a face in 3-D)."""
    pts = [points[0]]
    for p in points[1:]:
        if abs(p[0] - pts[-1][0]) > 1e-12 or abs(p[1] - pts[-1][1]) > 1e-12:
            pts.append(p)
    if closed and len(pts) > 1 and abs(pts[0][0] - pts[-1][0]) <= 1e-12 and abs(pts[0][1] - pts[-1][1]) <= 1e-12:
        pts.pop()
    changed = True
    while changed and len(pts) > 3:
        changed = False
        keep = []
        for i, p in enumerate(pts):
            if not closed and i in (0, len(pts) - 1):
                keep.append(p)
                continue
            a, b = pts[i - 1], pts[(i + 1) % len(pts)]
            cross = (p[0] - a[0]) * (b[1] - a[1]) - (p[1] - a[1]) * (b[0] - a[0])
            dot = (p[0] - a[0]) * (b[0] - p[0]) + (p[1] - a[1]) * (b[1] - p[1])
            if abs(cross) <= 1e-12 and dot > 0:
                changed = True
                continue
            keep.append(p)
        pts = keep
    return pts


def polyline_loop(material: str, points: list[tuple[float, float]]) -> ProfileFace:
    """A polygon face from its vertices (counter-clockwise)."""
    pts = _clean(points, closed=True)
    return ProfileFace(material, tuple(Line(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))))


GRID_MM = 1e-6  # image-surface heights are snapped to this grid: two of them are equal or >= 1 nm apart,
# never a few picometres apart (OCCT merges points closer than 1e-7 mm and would see broken wires)


def _image_tops(design: LensDesign | None, pitch: float, count: int, z_top: float, skin: float):
    """Per pixel of one element (left to right) the image surface's z at its left and right edges."""
    left, right = _image_tops_exact(design, pitch, count, z_top, skin)
    return np.round(left / GRID_MM) * GRID_MM, np.round(right / GRID_MM) * GRID_MM


def _image_tops_exact(design: LensDesign | None, pitch: float, count: int, z_top: float, skin: float):
    if design is None:
        z = np.full(count, z_top - skin)
        return z, z.copy()
    img = design.image
    if not img.type.printable:
        raise ParameterError(
            f"image surface {img.kind!r}: the CAD export supports planar, patches and facets image surfaces"
        )
    left, right = img.type.pixel_edge_depths(img.params, count)
    return z_top - left, z_top - right


def _terrain(xs: np.ndarray, left: np.ndarray, right: np.ndarray) -> list[tuple[float, float]]:
    """Points of a piecewise-linear path over pixels ``[xs[i], xs[i+1]]`` from z ``left[i]`` to ``right[i]``."""
    pts: list[tuple[float, float]] = []
    for i in range(len(left)):
        pts += [(float(xs[i]), float(left[i])), (float(xs[i + 1]), float(right[i]))]
    return pts


def _top_profile(elements, vertex_z) -> list[Segment]:
    """The print's top along one scanline, right to left: lens arcs and flat no-lens runs, joined by steps.
    ``vertex_z(design)`` is an element's top (a float: the same for all)."""
    at = vertex_z if callable(vertex_z) else (lambda _d: vertex_z)
    segs: list[Segment] = []
    for x0, x1, design in reversed(elements):
        z_v = at(design)
        if design is None:
            seg: Segment = Line((x1, z_v), (x0, z_v))
        else:
            seg = Arc(design, 0.5 * (x0 + x1) + design.decentre_mm, z_v, x1, x0)
        if segs and abs(segs[-1].p1[1] - seg.p0[1]) > 1e-12:
            segs.append(Line(segs[-1].p1, seg.p0))
        segs.append(seg)
    return segs


def _loop(material: str, path: list[tuple[float, float]], top: list[Segment]) -> ProfileFace:
    """A face bounded below by ``path`` (left to right) and above by ``top`` (right to left)."""
    pts = _clean(path, closed=False)
    segs: list[Segment] = [Line(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
    if pts[-1] != top[0].p0:
        segs.append(Line(pts[-1], top[0].p0))
    segs += top
    if top[-1].p1 != pts[0]:
        segs.append(Line(top[-1].p1, pts[0]))
    return ProfileFace(material, tuple(segs))


class SlabFrame(NamedTuple):
    """What every scanline's faces share: the pixel ``pitch`` (mm), the print's top ``z_top`` and bare-pixel
    ``skin`` (mm), the lower clear region's pieces of ``chunk_px`` pixels, each element's top ``vertex_z(design)``
    (None: all on ``z_top``) and the ``black_lift`` (see :func:`scanline_faces`)."""

    pitch: float
    z_top: float
    skin: float
    chunk_px: int = LOWER_CHUNK
    vertex_z: Any = None
    black_lift: float = 0.0


def scanline_faces(
    x_start: float, elements: list[tuple[int, LensDesign | None]], thickness: np.ndarray, frame: SlabFrame
) -> list[ProfileFace]:
    """The faces of one scanline's content slab, starting at ``x_start`` (mm).

    ``elements`` are (width in pixels, design or None for bare pixels) left to right; runs of bare
    pixels are treated as one flat element. ``thickness`` is per physical column. The lower clear
    region is cut into pieces of ``frame.chunk_px`` pixels. ``frame.vertex_z(design)`` is an element's top
    (default: all on ``z_top``). ``frame.black_lift``: the part of each lens pixel's black column above its image
    surface (0: the column hangs below it; 0.5: centred on it), less where the lens body above has no room (a bare
    pixel's stays below).
    """
    pitch, z_top, skin, chunk_px, vertex_z, black_lift = frame
    at = vertex_z or (lambda _d: z_top)
    n = int(sum(w for w, _ in elements))
    xs = x_start + np.arange(n + 1) * pitch
    merged: list[tuple[int, LensDesign | None]] = []
    for w, d in elements:
        if d is None and merged and merged[-1][1] is None:
            merged[-1] = (merged[-1][0] + w, None)
        else:
            merged.append((w, d))
    top_l, top_r, cells = _element_tops(merged, xs, frame, at)
    t = np.asarray(thickness, dtype=np.float64)
    if black_lift > 0:  # black columns raised into each lens's body, centred nearer its focus
        _lift_black(merged, top_l, top_r, t, black_lift, at)
    faces = _upper_clear_faces(merged, cells, xs, top_l, top_r, at)
    faces += _black_faces(xs, top_l, top_r, t)
    # the lower clear region in pieces of chunk_px pixels: OCCT translates a face with a few dozen
    # edges much faster per edge than one with thousands (the cuts are vertical, at pixel boundaries)
    for c0 in range(0, n, chunk_px):
        c1 = min(n, c0 + chunk_px)
        low = _terrain(xs[c0 : c1 + 1], top_l[c0:c1] - t[c0:c1], top_r[c0:c1] - t[c0:c1])
        faces.append(polyline_loop(CLEAR, [(float(xs[c0]), 0.0), (float(xs[c1]), 0.0)] + low[::-1]))
    return faces


def _element_tops(merged, xs: np.ndarray, frame: SlabFrame, at):
    """(top_l (n,), top_r (n,), cells): each pixel's image-surface z at its left and right edges and each merged
    element's (x0, x1, design); refuses an image surface that reaches its lens surface."""
    n = xs.size - 1
    top_l = np.empty(n)
    top_r = np.empty(n)
    cells = []
    col = 0
    for w, d in merged:
        left, right = _image_tops(d, frame.pitch, w, at(d), frame.skin)
        top_l[col : col + w], top_r[col : col + w] = left, right
        cells.append((float(xs[col]), float(xs[col + w]), d))
        if d is not None:
            rim = at(d) - d.sag_mm
            if max(left.max(), right.max()) >= rim - 1e-9:
                raise ParameterError(f"lens at x = {xs[col]:g} mm: its image surface reaches the lens surface")
        col += w
    return top_l, top_r, cells


def _lift_black(merged, top_l: np.ndarray, top_r: np.ndarray, t: np.ndarray, black_lift: float, at) -> None:
    """Raise each lens pixel's black column (``top_l``/``top_r`` in place) by ``black_lift`` of its thickness,
    as far as the lens body above has room (a micrometre of clear kept under the rim)."""
    col = 0
    for w, d in merged:
        if d is not None and t[col : col + w].max() > 0:
            room = at(d) - d.sag_mm - max(top_l[col : col + w].max(), top_r[col : col + w].max())
            room -= 1e-3  # a micrometre of clear under the rim
            f = min(black_lift, max(0.0, room) / float(t[col : col + w].max()))
            lift = np.round(f * t[col : col + w] / GRID_MM) * GRID_MM
            top_l[col : col + w] += lift
            top_r[col : col + w] += lift
        col += w


def _upper_clear_faces(merged, cells, xs: np.ndarray, top_l: np.ndarray, top_r: np.ndarray, at) -> list[ProfileFace]:
    """The upper clear region, one face per group of elements whose regions meet at their borders (a bare
    pixel's skin can sit above a neighbouring lens's rim: then they only touch at a point)."""
    faces: list[ProfileFace] = []
    group_start = 0
    col = 0
    bounds = []
    for w, _ in merged:
        bounds.append((col, col + w))
        col += w

    def rim(cell, side: int) -> float:  # z of a cell's top at its left (0) or right (1) edge
        x0, x1, d = cell
        return at(d) if d is None else at(d) - float(d.surface.sag(np.array((x1 - x0) / 2 * (2 * side - 1))))

    for e in range(len(cells)):
        last = e == len(cells) - 1
        if not last:
            c_end = bounds[e][1]
            lo = max(top_r[c_end - 1], top_l[c_end])
            hi = min(rim(cells[e], 1), rim(cells[e + 1], 0))
            if hi - lo > 1e-9:
                continue
        c0, c1 = bounds[group_start][0], bounds[e][1]
        faces.append(
            _loop(
                CLEAR,
                _terrain(xs[c0 : c1 + 1], top_l[c0:c1], top_r[c0:c1]),
                _top_profile(cells[group_start : e + 1], at),
            )
        )
        group_start = e + 1
    return faces


def _black_faces(xs: np.ndarray, top_l: np.ndarray, top_r: np.ndarray, t: np.ndarray) -> list[ProfileFace]:
    """The black columns, one face per run of neighbouring columns whose black overlaps along their border."""
    runs: list[list[int]] = []
    for i in range(xs.size - 1):
        if t[i] <= 0:
            continue
        if runs and runs[-1][-1] == i - 1:
            j = i - 1
            lo = max(top_r[j] - t[j], top_l[i] - t[i])
            hi = min(top_r[j], top_l[i])
            if hi - lo > 1e-9:
                runs[-1].append(i)
                continue
        runs.append([i])
    faces = []
    for run in runs:
        idx = np.asarray(run)
        sub = xs[idx[0] : idx[-1] + 2]
        top_path = _terrain(sub, top_l[idx], top_r[idx])
        bottom_path = _terrain(sub, top_l[idx] - t[idx], top_r[idx] - t[idx])
        faces.append(polyline_loop(BLACK, bottom_path + top_path[::-1]))
    return faces


def physical_thickness(layout: Layout, thickness_bins: np.ndarray) -> np.ndarray:
    """(rows, n) thickness per physical column from per-bin thickness (mirrored under each lens)."""
    return physical_pixels(layout, thickness_bins[..., None])[..., 0]


def element_designs(
    layout: Layout, designs: dict[int, LensDesign], pitch_mm: float, rotation=None, progress=None, profile=None
) -> list[list[LensDesign | None]]:
    """Per scanline, the design of each element (None for a bare pixel).

    Upright: ``designs[width]``. With a :class:`~lenticad.solver.lenses.LensRotation`, each lens gets
    the design for its tilt towards the viewer (from its centre's distance to the print centre).
    """
    rows = [layout.scanline_widths(r) for r in range(layout.rows)]
    if rotation is None:
        return [[None if int(w) == NO_LENS_WIDTH else designs[int(w)] for w in ws] for ws in rows]
    from ..solver.lenses import rotated_designs

    n = layout.sampling.columns
    centres = [(np.cumsum(ws) - ws / 2 - n / 2) * pitch_mm for ws in (np.asarray(w, dtype=np.float64) for w in rows)]
    steered = rotated_designs(
        designs, layout.widths, np.concatenate(centres) if centres else np.zeros(0), rotation, progress, profile
    )
    out = []
    for ws, xc in zip(rows, centres):
        tilts = rotation.tilt_deg(xc)
        out.append([None if int(w) == NO_LENS_WIDTH else steered[(int(w), float(t))] for w, t in zip(ws, tilts)])
    return out


class Placement(NamedTuple):
    """How the lenses and the black are placed: ``rotation`` (a :class:`~lenticad.solver.lenses.LensRotation`:
    every lens built as designed for its tilt; None upright), ``align`` (``"lenses"``: every vertex on one plane,
    Figure 5b; ``"image"``: every image surface, Figure 5a) and ``black_lift`` (the part of each lens pixel's
    black raised into the lens body, :func:`scanline_faces`)."""

    rotation: Any = None
    align: str = "lenses"
    black_lift: float = 0.0


def build_geometry(
    layout: Layout,
    designs: dict[int, LensDesign],
    thickness_bins: np.ndarray,
    profile,
    *,
    max_black_mm: float | None = None,
    placement: Placement | None = None,
    progress=None,
    **fields: Any,
) -> PrintGeometry:
    """The print's profiles from a Layout, one LensDesign per lens width (pixels) and the black
    thickness of every pixel in bin order, shaped (rows, n), the lenses and black placed by ``placement``
    (:class:`Placement`; ``fields`` naming its fields, ``rotation=``, ``align=``, ``black_lift=``, are applied on
    top); ``progress(done, total)`` follows the rotated lenses' designs."""
    placement = (placement or Placement())._replace(**fields)
    rotation, align, black_lift = placement
    if align not in ALIGNMENTS:
        raise ParameterError(f"align: expected one of {', '.join(ALIGNMENTS)}, got {align!r}")
    s = layout.sampling
    pitch = profile.pixel_pitch_mm
    h = profile.scanline_height_mm
    if s.pixel_pitch_mm not in (None, pitch) or s.scanline_height_mm not in (None, h):
        raise ParameterError(
            f"layout sampled at {s.pixel_pitch_mm} x {s.scanline_height_mm} mm, profile {profile.name} prints "
            f"{pitch} x {h} mm pixels"
        )
    if thickness_bins.shape != (s.rows, s.columns):
        raise ParameterError(f"thickness shaped {thickness_bins.shape}, expected {(s.rows, s.columns)}")
    m = profile.margin_mm
    base = profile.base_mm
    t_max = float(np.max(thickness_bins)) if max_black_mm is None else max_black_mm
    skin = profile.no_lens_skin_mm
    per_element = element_designs(layout, designs, pitch, rotation, progress, profile)
    used = list({id(d): d for row in per_element for d in row if d is not None}.values())
    deepest = max([skin] + [d.thickness_mm for d in used])
    z_top = float(np.round((base + deepest + t_max) / GRID_MM) * GRID_MM)
    vertex = None
    if align == "image":
        if any(d.image.type.shaped for d in used):
            raise ParameterError("align 'image': aligned image planes need planar image surfaces")
        vertex = VertexHeights(z_top, "image", z_top - deepest, skin)
    rims = [(z_top if vertex is None else vertex(d)) - d.sag_mm for d in used]
    lowest_top = min(rims + ([z_top if vertex is None else vertex(None)] if vertex is not None else []), default=z_top)
    z_baffle = lowest_top - profile.min_feature_mm
    thick = physical_thickness(layout, thickness_bins)
    width = 2 * m + s.columns * pitch
    depth = 2 * m + s.rows * h
    index_of = {id(d): i for i, d in enumerate(used)}
    design_index = np.array([-1 if d is None else index_of[id(d)] for row in per_element for d in row], dtype=np.int64)
    from .tiles import plan_columns

    cuts = plan_columns(layout, pitch, m, profile.tray_mm[0])
    source = ScanlineSource(
        row0=0,
        total_rows=s.rows,
        widths=layout.widths.astype(np.int64),
        design_index=design_index,
        row_offsets=layout.row_offsets.astype(np.int64),
        thickness=thick,
        cuts=cuts,
        designs=used,
        pitch_mm=pitch,
        scanline_mm=h,
        baffle_mm=profile.baffle_mm,
        skin_mm=skin,
        x_pixels=m,
        margin_mm=m,
        z_top=z_top,
        z_baffle=z_baffle,
        base_mm=base,
        vertex=vertex,
        black_lift=float(black_lift),
    )
    return PrintGeometry(width, depth, source)


def margin_boxes(geom: PrintGeometry, strip) -> list[Box]:
    """Clear margin boxes of a strip: the side margins on the first and last tile columns, the end
    margins (front on the first row strip, back on the last) across the strip's own x range."""
    m, W, z = geom.margin_mm, geom.width_mm, geom.z_top
    y0, y1 = strip.y0, strip.y1
    k, K = strip.column, geom.columns
    boxes = []
    if k == 0:
        boxes.append(Box(CLEAR, (0.0, y0, 0.0), (m, y1, z)))
    if k == K - 1:
        boxes.append(Box(CLEAR, (W - m, y0, 0.0), (W, y1, z)))
    if strip.first:
        xa, xb = geom.source.x_range(strip.row_start, k)
        boxes.append(Box(CLEAR, (xa, 0.0, 0.0), (xb, m, z)))
    if strip.last:
        xa, xb = geom.source.x_range(strip.row_end - 1, k)
        boxes.append(Box(CLEAR, (xa, geom.depth_mm - m, 0.0), (xb, geom.depth_mm, z)))
    return boxes
