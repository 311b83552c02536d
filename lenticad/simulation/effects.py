"""Physical effects of a real print, one stage each; only the stages a Scene asks for run.

Every stage works on the print's elements (one lens or bare pixel of one scanline) seen from one
viewer position: the world angle ``θ`` from the element's centre to the viewer decides which of its
pixels it shows.

* pinhole (always): the bin whose angular range holds ``θ``; outside the field of view the nearest
  edge bin (an ideal lens shows nothing else).
* ``lenses``: the designed lens is ray traced (:mod:`lenticad.solver.landing`, shared with the
  optics-aware solver); an element shows the mean of the pixels its bundle lands on (aberration
  blur, crosstalk). Landing tables are built once per lens width on a fine angle grid.
* ``fov_overflow``: beyond its field a lens images its neighbour's pixels; where the neighbour's
  image surface lies at another depth (aligned lens surfaces, Section 5) the backlight leaks.
* ``gray``: black-resin transmittance ``exp(-a t)`` of the printed, layer-quantised thickness over
  the backlight (white or the approximated-colour backlight).
* ``baffles``: a viewer above or below sees each scanline's image surface shifted by
  ``d tan(φ_resin)``; the part that leaves the scanline's slab meets the black baffle.
* ``rotation``: lenses turned towards a viewer at the scene's distance: each lens is the design
  for its tilt (rounded to the scene's step, as exported), its angles are taken from that tilt.
* ``dispersion``: one refractive index per colour channel (the paper used one).
* ``voxels``: the lens surface as printed (:mod:`lenticad.optics.printed`): the layer staircase over the
  printer's lateral voxels, levelled over the profile's ``surface_smoothing_mm``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..layout import NO_LENS_WIDTH, Layout, physical_pixels  # noqa: F401  (re-exported)
from ..optics.landing import landing_table  # noqa: F401  (re-exported: the one definition of what a lens does)
from ..solver.lenses import LensDesign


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
    """Every element of the layout as flat arrays (row, x centre and width in mm, lens depth), for the simulator."""
    width = layout.widths.astype(np.int64)
    counts = np.diff(layout.row_offsets)
    row = np.repeat(np.arange(layout.rows), counts)
    ends = np.cumsum(width)
    start = ends - width - np.repeat(ends[layout.row_offsets[:-1]] - width[layout.row_offsets[:-1]], counts)
    n, R = layout.sampling.columns, layout.rows
    xc = (start + width / 2) * pitch - n * pitch / 2
    yc = (row + 0.5) * scanline - R * scanline / 2
    # a lens's depth needs its design; without designs (a scene whose effects never look at depths) it is NaN
    depth_of = {
        w: (skin if w == NO_LENS_WIDTH else (designs[w].thickness_mm if w in designs else math.nan))
        for w in np.unique(width).tolist()
    }
    depth = np.vectorize(depth_of.get, otypes=[float])(width) if width.size else np.zeros(0)
    return Elements(row, start, width, xc, yc, depth)


@dataclass
class Stages:
    """Which stages run, and their timings."""

    on: set[str]
    timings_s: dict[str, float] = field(default_factory=dict)

    def tick(self, name: str, t0: float) -> float:
        """Record stage ``name`` as run since ``t0`` (perf_counter seconds); returns the time now."""
        now = time.perf_counter()
        self.timings_s[name] = self.timings_s.get(name, 0.0) + now - t0
        return now


def element_angles(
    el: Elements, viewer_x_mm: float, distance_mm: float, tilt_deg: np.ndarray | None = None
) -> np.ndarray:
    """(E,) angle (degrees) from each element to the viewer, measured from the element's axis:
    ``tilt_deg`` (E,) when the lenses are rotated (:meth:`LensRotation.tilt_deg`), else upright."""
    theta = np.degrees(np.arctan2(viewer_x_mm - el.x_centre_mm, distance_mm))
    return theta if tilt_deg is None else theta - tilt_deg


def gather(
    phys: np.ndarray,
    el: Elements,
    offsets: np.ndarray,
    overflow: bool,
    leak_value: float,
    owner_width: np.ndarray | None = None,
) -> np.ndarray:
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
