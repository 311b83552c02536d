"""Physical effects of a real print, one stage each; only the stages a Scene asks for run.

Every stage works on the print's elements (one lens or bare pixel of one scanline) seen from one
viewer position: the world angle ``θ`` from the element's centre to the viewer decides which of its
pixels it shows.

* pinhole (always): the bin whose angular range holds ``θ``; outside the field of view the nearest
  edge bin (an ideal lens shows nothing else).
* ``lenses``: the designed lens is ray traced (:func:`lenticad.solver.lenses.trace_lens`); an
  element shows the mean of the pixels its bundle lands on (aberration blur, crosstalk). Landing
  tables are built once per lens width on a fine angle grid.
* ``fov_overflow``: beyond its field a lens images its neighbour's pixels; where the neighbour's
  image surface lies at another depth (aligned lens surfaces, Section 5) the backlight leaks.
* ``gray``: black-resin transmittance ``exp(-a t)`` of the printed, layer-quantised thickness over
  the backlight (white or the approximated-colour backlight).
* ``baffles``: a viewer above or below sees each scanline's image surface shifted by
  ``d tan(φ_resin)``; the part that leaves the scanline's slab meets the black baffle.
* ``rotation``: lenses turned towards a viewer at the scene's distance: each lens is the design
  for its tilt (rounded to the scene's step, as exported), its angles are taken from that tilt.
* ``dispersion``: one refractive index per colour channel (the paper used one).
* ``voxels``: the lens surface quantised to the printer's layers and lateral voxels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..layout import NO_LENS_WIDTH, Layout, physical_pixels  # noqa: F401  (re-exported)
from ..optics.surfaces import Polyline
from ..optics.raytrace import OK
from ..solver.lenses import LensDesign, trace_lens

ANGLE_STEPS = 481


@dataclass
class Elements:
    """The print's elements flattened over scanlines. Arrays shaped (E,)."""

    row: np.ndarray
    start: np.ndarray
    width: np.ndarray
    x_centre_mm: np.ndarray  # relative to the print centre
    y_centre_mm: np.ndarray
    depth_mm: np.ndarray


def elements_of(layout: Layout, designs: dict[int, LensDesign], pitch: float, scanline: float, skin: float) -> Elements:
    width = layout.widths.astype(np.int64)
    counts = np.diff(layout.row_offsets)
    row = np.repeat(np.arange(layout.rows), counts)
    ends = np.cumsum(width)
    start = ends - width - np.repeat(ends[layout.row_offsets[:-1]] - width[layout.row_offsets[:-1]], counts)
    n, R = layout.sampling.columns, layout.rows
    xc = (start + width / 2) * pitch - n * pitch / 2
    yc = (row + 0.5) * scanline - R * scanline / 2
    depth_of = {w: (skin if w == NO_LENS_WIDTH else designs[w].thickness_mm) for w in np.unique(width).tolist()}
    depth = np.vectorize(depth_of.get, otypes=[float])(width) if width.size else np.zeros(0)
    return Elements(row, start, width, xc, yc, depth)


def image_graph(design: LensDesign):
    """The design's image surface as a graph (sag = depth below the vertex) any ray can meet."""
    r = design.half_width_mm
    img = design.image
    v = design.spec.views
    if img.kind == "planar":
        return Polyline((-r, r), (img.params[0], img.params[0]))
    if img.kind == "facets":
        return Polyline(tuple(np.linspace(-r, r, len(img.params))), tuple(img.params))
    if img.kind == "patches":
        edges = np.linspace(-r, r, v + 1)
        eps = 1e-7 * design.width_mm
        xs, zs = [], []
        for i, dpt in enumerate(img.params):
            xs += [edges[i] + (eps if i else 0.0), edges[i + 1] - (eps if i < v - 1 else 0.0)]
            zs += [dpt, dpt]
        return Polyline(tuple(xs), tuple(zs))
    from ..optics.surfaces import EvenPolynomial

    return EvenPolynomial(tuple(img.params))


def voxel_surface(design: LensDesign, layer_mm: float, voxel_mm: float) -> Polyline:
    """The lens sag as printed: sampled at voxel centres, rounded to whole layers."""
    r = design.half_width_mm
    count = max(2, int(round(2 * r / voxel_mm)) + 1)
    xs = np.linspace(-r, r, count)
    sag = np.round(design.surface.sag(xs) / layer_mm) * layer_mm
    return Polyline(tuple(xs), tuple(sag))


@dataclass
class LandingTable:
    """Fractions of a bundle landing on physical pixel offset k - w (k = 0 .. 3w-1), per angle."""

    angles_deg: np.ndarray  # (A,)
    fractions: np.ndarray  # (A, 3w)
    width: int

    def lookup(self, angles_deg: np.ndarray) -> np.ndarray:
        i = np.clip(np.rint((angles_deg - self.angles_deg[0]) / (self.angles_deg[1] - self.angles_deg[0])).astype(int),
                    0, self.angles_deg.size - 1)
        return self.fractions[i]


_TABLES: dict[tuple, "LandingTable"] = {}


def landing_table(design: LensDesign, index: float, rays: int, voxels: tuple[float, float] | None = None) -> LandingTable:
    """Trace bundles from -F..F about the design's axis through ``design`` and histogram where they land (memoised)."""
    key = (design.spec.key(), design.width_mm, float(index), int(rays), voxels)
    if key not in _TABLES:
        if len(_TABLES) > 256:
            _TABLES.clear()
        _TABLES[key] = _landing_table(design, index, rays, voxels)
    return _TABLES[key]


def _landing_table(design: LensDesign, index: float, rays: int, voxels: tuple[float, float] | None) -> LandingTable:
    w = design.spec.views
    F = design.spec.fov_deg
    angles = np.linspace(-F, F, ANGLE_STEPS)
    surface = design.surface if voxels is None else voxel_surface(design, *voxels)
    tr = trace_lens(surface, design.image, design.half_width_mm, index, angles + design.rotation_deg, rays,
                    image_graph=image_graph(design))
    p = design.pixel_mm
    # the bundle continues past the aperture edge into the neighbours: extrapolate along x
    k = np.floor((tr.x_image + design.half_width_mm) / p).astype(int) + w
    ok = (tr.status == OK) & (k >= 0) & (k < 3 * w)
    frac = np.zeros((angles.size, 3 * w))
    for a in range(angles.size):
        np.add.at(frac[a], k[a][ok[a]], 1.0)
    return LandingTable(angles, frac / rays, w)


@dataclass
class Stages:
    """Which stages run, and their timings."""

    on: set[str]
    timings_s: dict[str, float] = field(default_factory=dict)

    def tick(self, name: str, t0: float) -> float:
        now = time.perf_counter()
        self.timings_s[name] = self.timings_s.get(name, 0.0) + now - t0
        return now


def element_angles(el: Elements, viewer_x_mm: float, distance_mm: float, tilt_deg: np.ndarray | None = None) -> np.ndarray:
    """(E,) angle (degrees) from each element to the viewer, measured from the element's axis:
    ``tilt_deg`` (E,) when the lenses are rotated (:meth:`LensRotation.tilt_deg`), else upright."""
    theta = np.degrees(np.arctan2(viewer_x_mm - el.x_centre_mm, distance_mm))
    return theta if tilt_deg is None else theta - tilt_deg


def gather(phys: np.ndarray, el: Elements, offsets: np.ndarray, overflow: bool, leak_value: float,
           owner_width: np.ndarray | None = None) -> np.ndarray:
    """Values (E, K, C) at physical pixel ``start + offsets`` of each element (offsets (E, K)).

    Offsets outside the element clamp to its edge, or with ``overflow`` read the neighbour's pixel
    when it is an element of the same width (same image depth), and the backlight elsewhere.
    ``owner_width`` (rows, n) is the width of the element holding each column (needed with overflow).
    """
    n = phys.shape[1]
    w = el.width[:, None]
    inside = (offsets >= 0) & (offsets < w)
    flat = phys.reshape(-1, phys.shape[2])
    if not overflow:
        cols = el.start[:, None] + np.clip(offsets, 0, w - 1)
        return flat[el.row[:, None] * n + cols]
    cols = el.start[:, None] + offsets
    valid = (cols >= 0) & (cols < n)
    colc = np.clip(cols, 0, n - 1)
    vals = flat[el.row[:, None] * n + colc]
    # width of the element holding each column of the same scanline
    owner_w = owner_width[el.row[:, None], colc]
    same = inside | (valid & (owner_w == w))
    return np.where(same[..., None], vals, leak_value)
