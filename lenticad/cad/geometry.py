"""Per-scanline 2-D profiles (x across the print, z up) of everything that is printed.

Frame: x from 0 to the print's full width (margins included), y along the print (scanline ``r``
occupies ``y = margin + r*h .. margin + (r+1)*h``), z up from the build plate. All lens vertices
lie on the plane ``z = z_top`` (aligned lens surfaces, paper Figure 5b); each lens's image surface
sits at its own focal depth below it, and its pixels hang under the image surface as black
columns whose thickness makes the gray. Pixels are mirrored under their lens: bin ``j`` of a lens
starting at column ``s`` of width ``w`` is printed in column ``s + w - 1 - j``.

Each scanline's content slab is cut into simple faces without holes (OCCT checks and writes faces
with many holes in quadratic time): one *upper* clear face (the lens arcs and flat no-lens tops over
the image surfaces), one *lower* clear face (build plate up to the black bottoms) and one black face
per run of adjacent inked pixels whose columns overlap.
The last ``baffle_mm`` of every scanline but the last is a baffle slab: a black wall from the base
up to just under the lowest lens rim, clear lens tops above it and clear base below. Margins are
clear boxes. Faces are loops of :class:`Line` and :class:`Arc` segments, exact: the CAD module
turns arcs into rational Béziers, the mesh module samples them to a chordal tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

from ..exceptions import ParameterError
from ..layout import NO_LENS_WIDTH, Layout, physical_pixels
from ..solver.lenses import LensDesign

CLEAR, BLACK = "clear", "black"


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
        return self.z_top - self.design.base_surface.sag(np.asarray(x, dtype=np.float64) - self.x_centre)

    @property
    def p0(self) -> tuple[float, float]:
        return (self.x_start, float(self.z(self.x_start)))

    @property
    def p1(self) -> tuple[float, float]:
        return (self.x_end, float(self.z(self.x_end)))


Segment = Union[Line, Arc]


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
    row: int
    slabs: list[Slab]


@dataclass
class PrintGeometry:
    """Everything printed, in one frame. Sizes in mm."""

    width_mm: float
    depth_mm: float  # along y
    z_top: float
    base_mm: float
    margin_mm: float
    x_pixels: float  # x of the first pixel column
    scanline_mm: float
    scanlines: list[ScanlineGeometry]
    margins: list[Box] = field(default_factory=list)

    def y_of_row(self, row: int) -> float:
        return self.margin_mm + row * self.scanline_mm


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


LOWER_CHUNK = 32  # pixels per piece of a scanline's lower clear face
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
    if img.kind == "planar":
        z = np.full(count, z_top - img.params[0])
        return z, z.copy()
    if img.kind == "patches":
        z = z_top - np.asarray(img.params)
        return z, z.copy()
    if img.kind == "facets":
        z = z_top - np.asarray(img.params)
        return z[:-1], z[1:]
    raise ParameterError(
        f"image surface {img.kind!r}: the CAD export supports planar, patches and facets image surfaces"
    )


def _terrain(xs: np.ndarray, left: np.ndarray, right: np.ndarray) -> list[tuple[float, float]]:
    """Points of a piecewise-linear path over pixels ``[xs[i], xs[i+1]]`` from z ``left[i]`` to ``right[i]``."""
    pts: list[tuple[float, float]] = []
    for i in range(len(left)):
        pts += [(float(xs[i]), float(left[i])), (float(xs[i + 1]), float(right[i]))]
    return pts


def _top_profile(elements, z_top: float) -> list[Segment]:
    """The print's top along one scanline, right to left: lens arcs and flat no-lens runs, joined by steps."""
    segs: list[Segment] = []
    for x0, x1, design in reversed(elements):
        if design is None:
            seg: Segment = Line((x1, z_top), (x0, z_top))
        else:
            seg = Arc(design, 0.5 * (x0 + x1) + design.decentre_mm, z_top, x1, x0)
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


def scanline_faces(
    x_start: float, pitch: float, elements: list[tuple[int, LensDesign | None]], thickness: np.ndarray,
    z_top: float, skin: float,
) -> list[ProfileFace]:
    """The faces of one scanline's content slab.

    ``elements`` are (width in pixels, design or None for bare pixels) left to right; runs of bare
    pixels are treated as one flat element. ``thickness`` is per physical column.
    """
    n = int(sum(w for w, _ in elements))
    xs = x_start + np.arange(n + 1) * pitch
    top_l = np.empty(n)
    top_r = np.empty(n)
    cells = []
    col = 0
    merged: list[tuple[int, LensDesign | None]] = []
    for w, d in elements:
        if d is None and merged and merged[-1][1] is None:
            merged[-1] = (merged[-1][0] + w, None)
        else:
            merged.append((w, d))
    for w, d in merged:
        l, r = _image_tops(d, pitch, w, z_top, skin)
        top_l[col : col + w], top_r[col : col + w] = l, r
        cells.append((float(xs[col]), float(xs[col + w]), d))
        if d is not None:
            rim = z_top - d.sag_mm
            if max(l.max(), r.max()) >= rim - 1e-9:
                raise ParameterError(f"lens at x = {xs[col]:g} mm: its image surface reaches the lens surface")
        col += w
    # the upper clear region, one face per group of elements whose regions meet at their borders
    # (a bare pixel's skin can sit above a neighbouring lens's rim: then they only touch at a point)
    faces: list[ProfileFace] = []
    group_start = 0
    col = 0
    bounds = []
    for w, d in merged:
        bounds.append((col, col + w))
        col += w
    def rim(cell, side: int) -> float:  # z of a cell's top at its left (0) or right (1) edge
        x0, x1, d = cell
        return z_top if d is None else z_top - float(d.surface.sag(np.array((x1 - x0) / 2 * (2 * side - 1))))

    for e in range(len(cells)):
        last = e == len(cells) - 1
        if not last:
            c_end = bounds[e][1]
            lo = max(top_r[c_end - 1], top_l[c_end])
            hi = min(rim(cells[e], 1), rim(cells[e + 1], 0))
            if hi - lo > 1e-9:
                continue
        c0, c1 = bounds[group_start][0], bounds[e][1]
        faces.append(_loop(CLEAR, _terrain(xs[c0 : c1 + 1], top_l[c0:c1], top_r[c0:c1]), _top_profile(cells[group_start : e + 1], z_top)))
        group_start = e + 1
    t = np.asarray(thickness, dtype=np.float64)
    runs: list[list[int]] = []
    for i in range(n):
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
    for run in runs:
        idx = np.asarray(run)
        sub = xs[idx[0] : idx[-1] + 2]
        top_path = _terrain(sub, top_l[idx], top_r[idx])
        bottom_path = _terrain(sub, top_l[idx] - t[idx], top_r[idx] - t[idx])
        faces.append(polyline_loop(BLACK, bottom_path + top_path[::-1]))
    # the lower clear region in pieces of LOWER_CHUNK pixels: OCCT translates a face with a few dozen
    # edges much faster per edge than one with thousands (the cuts are vertical, at pixel boundaries)
    for c0 in range(0, n, LOWER_CHUNK):
        c1 = min(n, c0 + LOWER_CHUNK)
        low = _terrain(xs[c0 : c1 + 1], top_l[c0:c1] - t[c0:c1], top_r[c0:c1] - t[c0:c1])
        faces.append(polyline_loop(CLEAR, [(float(xs[c0]), 0.0), (float(xs[c1]), 0.0)] + low[::-1]))
    return faces


def physical_thickness(layout: Layout, thickness_bins: np.ndarray) -> np.ndarray:
    """(rows, n) thickness per physical column from per-bin thickness (mirrored under each lens)."""
    return physical_pixels(layout, thickness_bins[..., None])[..., 0]


def element_designs(layout: Layout, designs: dict[int, LensDesign], pitch_mm: float, rotation=None,
                    progress=None, profile=None) -> list[list[LensDesign | None]]:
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
    steered = rotated_designs(designs, layout.widths, np.concatenate(centres) if centres else np.zeros(0), rotation, progress,
                              profile)
    out = []
    for ws, xc in zip(rows, centres):
        tilts = rotation.tilt_deg(xc)
        out.append([None if int(w) == NO_LENS_WIDTH else steered[(int(w), float(t))] for w, t in zip(ws, tilts)])
    return out


def build_geometry(
    layout: Layout, designs: dict[int, LensDesign], thickness_bins: np.ndarray, profile, *, max_black_mm: float | None = None,
    rotation=None, progress=None,
) -> PrintGeometry:
    """The print's profiles from a Layout, one LensDesign per lens width (pixels) and the black
    thickness of every pixel in bin order, shaped (rows, n). With ``rotation`` (a
    :class:`~lenticad.solver.lenses.LensRotation`) every lens is built as designed for its tilt."""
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
    tallest_sag = max([0.0] + [d.sag_mm for d in used])
    z_baffle = z_top - tallest_sag - profile.min_feature_mm
    thick = physical_thickness(layout, thickness_bins)
    x_pix = m
    width = 2 * m + s.columns * pitch
    depth = 2 * m + s.rows * h
    scanlines = []
    for r in range(s.rows):
        y0 = m + r * h
        content_end = y0 + h - (profile.baffle_mm if r < s.rows - 1 else 0.0)
        elements = [(int(w), d) for w, d in zip(layout.scanline_widths(r), per_element[r])]
        faces = scanline_faces(x_pix, pitch, elements, thick[r], z_top, skin)
        slabs = [Slab(y0, content_end, tuple(faces))]
        if r < s.rows - 1:  # baffle slab: lens tops over a black wall over the clear base
            x_end = x_pix + s.columns * pitch
            cells = []
            col = 0
            for w, d in elements:
                cells.append((x_pix + col * pitch, x_pix + (col + w) * pitch, d))
                col += w
            top = _top_profile(cells, z_top)
            slab_faces = (
                _loop(CLEAR, [(x_pix, z_baffle), (x_end, z_baffle)], top),
                polyline_loop(BLACK, [(x_pix, base), (x_end, base), (x_end, z_baffle), (x_pix, z_baffle)]),
                polyline_loop(CLEAR, [(x_pix, 0.0), (x_end, 0.0), (x_end, base), (x_pix, base)]),
            )
            slabs.append(Slab(content_end, y0 + h, slab_faces))
        scanlines.append(ScanlineGeometry(r, slabs))
    geom = PrintGeometry(width, depth, z_top, base, m, x_pix, h, scanlines)
    return geom


def margin_boxes(geom: PrintGeometry, y0: float, y1: float, first: bool, last: bool) -> list[Box]:
    """Clear margin boxes of a strip covering ``y0 .. y1`` (the first and last strips carry the end margins)."""
    m, W, z = geom.margin_mm, geom.width_mm, geom.z_top
    boxes = [Box(CLEAR, (0.0, y0, 0.0), (m, y1, z)), Box(CLEAR, (W - m, y0, 0.0), (W, y1, z))]
    if first:
        boxes.append(Box(CLEAR, (m, 0.0, 0.0), (W - m, m, z)))
    if last:
        boxes.append(Box(CLEAR, (m, geom.depth_mm - m, 0.0), (W - m, geom.depth_mm, z)))
    return boxes
