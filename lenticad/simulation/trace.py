"""The physical trace: what a viewer sees through the print as the export builds it.

Rays leave the viewer's eye (a point ``distance_mm`` in front of the print's top plane) through
``rays_per_pixel`` stratified points across every pixel column of every scanline, and walk through the
scanline's cross-section at its centre (:mod:`lenticad.simulation.cross_section`: the same
:mod:`lenticad.cad.geometry` profiles the STEP and the meshes are made of) with refraction at every
clear–air boundary, total internal reflection, Beer–Lambert absorption along the whole path through
every black column below (a deeper neighbour's included), side walls and the print's ends
(:mod:`lenticad.simulation.trace_kernel`). What a ray brings back:

* ``printed``: its transmittance times the backlight where it leaves the print's bottom (white, or the
  colour backlight image under that pixel column); nothing (a dark room) where it leaves otherwise;
* ``ideal``: the colour of the pixel where it meets the opaque image plane (each lens's image surface),
  the paper's "opaque colored image plane"; the black columns are not printed.

A view pixel is the mean of its rays in linear light, encoded like the layout's values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..color import to_linear
from ..layout import Layout, physical_pixels
from .cross_section import AIR, BLACK_M, CLEAR_M, cross_section

#: Boundaries a ray may cross before it is counted lost.
MAX_EVENTS = 256


@dataclass
class TraceResult:
    """Traced views (V, rows, n, C) in linear light, and what became of the rays."""

    views_linear: np.ndarray
    rays: int
    lost_fraction: float
    arc_deviation_mm: float


def printed_geometry(
    layout: Layout,
    profile,
    designs: dict,
    *,
    gray: str,
    printed: bool,
    rotation=None,
    align: str = "lenses",
    black_lift: float = 0.0,
):
    """The print's geometry as the export builds it (``printed``: the black of ``--gray gray``; else none;
    ``align`` as :func:`~lenticad.cad.geometry.build_geometry`'s)."""
    from ..cad.geometry import build_geometry
    from ..fabricate.gray import print_thickness_mm

    if printed:
        _, t, report = print_thickness_mm(layout.pixels, layout.values, profile, method=gray)
        max_black = report.max_thickness_mm
    else:
        t, max_black = np.zeros((layout.rows, layout.sampling.columns)), 0.0
    return build_geometry(
        layout, designs, t, profile, max_black_mm=max_black, rotation=rotation, align=align, black_lift=black_lift
    )


def trace_section(cs, origin: np.ndarray, direction: np.ndarray, n_resin: float, attenuation_per_mm: float):
    """(R, 4) what became of rays ``origin`` (R, 2) along unit ``direction`` (R, 2) in the cross-section ``cs``
    (:func:`~lenticad.simulation.trace_kernel.trace_rays`' columns), both resins of index ``n_resin``, the black
    absorbing ``attenuation_per_mm``."""
    from .trace_kernel import trace_rays

    index = np.zeros(3)
    index[AIR], index[CLEAR_M], index[BLACK_M] = 1.0, n_resin, n_resin
    atten = np.zeros(3)
    atten[BLACK_M] = attenuation_per_mm
    out = np.empty((origin.shape[0], 4))
    grid = (cs.bin_x0_mm, cs.bin_mm, cs.bin_start, cs.bin_segment)
    box = (cs.width_mm, cs.z_top_mm)
    trace_rays(
        origin,
        direction,
        cs.segments,
        cs.normals,
        cs.face,
        cs.column,
        cs.face_material,
        index,
        atten,
        grid,
        box,
        MAX_EVENTS,
        out,
    )
    return out


def eye_rays(cs, sample_x: np.ndarray, eye_x_mm: float, distance_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(origin (R, 2), unit direction (R, 2)) of the rays from an eye ``distance_mm`` above the cross-section's
    top plane at ``eye_x_mm`` through the points ``sample_x`` (R,) of that plane, each starting just above the
    print on its line from the eye (nothing lies above the top plane)."""
    eye = np.array([eye_x_mm, cs.z_top_mm + distance_mm])
    d = np.stack([sample_x - eye[0], np.full(sample_x.size, cs.z_top_mm) - eye[1]], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    z_start = cs.z_top_mm + 1e-3
    origin = eye[None, :] + d * ((eye[1] - z_start) / -d[:, 1])[:, None]
    return origin, d


@dataclass(frozen=True)
class TraceSettings:
    """How :func:`trace_views` builds and traces the print.

    Attributes
    ----------
    rotation : LensRotation, optional
        Lenses turned towards a viewer (as exported).
    indices : tuple of float, optional
        The clear (and black) resin's refractive index per colour channel (one for all by default: the profile's).
    printed : bool
        The print as printed: black resin over the backlight (else an ideal image plane of the layout's colours).
    exact : bool
        Exact lens arcs, or the export's facets at ``tolerance_mm``.
    tolerance_mm : float
        The export's chordal tolerance, for the facets.
    align : "lenses" or "image"
        The print's alignment (``"lenses"``: vertices on one plane, the export's; ``"image"``: image surfaces on
        one plane).
    black_lift : float
        The part of each black column raised into the lens body (as exported).
    printed_surface : PrintedSurfaceModel, optional
        Every lens surface as the printer builds it (the ``voxels`` effect; ``exact`` and ``tolerance_mm`` then
        do not apply).
    image_colour : ndarray (rows, m, 3), optional
        The opaque image plane's linear colour at a finer pitch than the pixels (``image_pitch_mm`` from the print's
        left edge; a colour printer's voxel columns, :mod:`lenticad.fabricate.colour_plane`), instead of one
        colour per pixel; an unprinted (``printed = False``) print only.
    image_pitch_mm : float, optional
        The pitch of ``image_colour``'s columns.
    """

    rotation: Any = None
    indices: tuple[float, ...] | None = None
    printed: bool = True
    exact: bool = True
    tolerance_mm: float = 1e-3
    align: str = "lenses"
    black_lift: float = 0.0
    printed_surface: Any = None
    image_colour: Any = None
    image_pitch_mm: float | None = None


def trace_views(
    layout: Layout,
    profile,
    scene,
    designs: dict,
    settings: TraceSettings | None = None,
    *,
    backlight: np.ndarray | None = None,
    progress=None,
    **fields: Any,
) -> TraceResult:
    """Trace every scanline of ``layout`` from each of ``scene``'s viewer positions.

    ``settings`` (:class:`TraceSettings`; ``fields`` naming its fields are applied on top) say how the print is
    built and traced; ``backlight`` (rows, n, 3) is the linear light under each physical pixel (white if None);
    ``progress(done, total)`` is called per scanline.
    """
    from dataclasses import replace

    settings = replace(settings or TraceSettings(), **fields) if fields else (settings or TraceSettings())
    geom = printed_geometry(
        layout,
        profile,
        designs,
        gray=scene.gray,
        printed=settings.printed,
        rotation=settings.rotation,
        align=settings.align,
        black_lift=settings.black_lift,
    )
    rows, n = layout.rows, layout.sampling.columns
    C = 3 if settings.printed else layout.sampling.channels  # a printed view is light through resin: RGB
    R = int(scene.rays_per_pixel)
    idx = tuple(settings.indices) if settings.indices else (profile.clear_refractive_index,)
    colour = None if settings.printed else to_linear(physical_pixels(layout, layout.pixels), layout.values)
    colour_pitch = profile.pixel_pitch_mm
    if settings.image_colour is not None and not settings.printed:
        colour, colour_pitch = np.asarray(settings.image_colour, dtype=np.float64), float(settings.image_pitch_mm)
    positions = scene.positions_mm()
    out = np.zeros((positions.size, rows, n, C))
    pitch = profile.pixel_pitch_mm
    sample_x = geom.x_pixels + ((np.arange(n)[:, None] + (np.arange(R)[None, :] + 0.5) / R) * pitch).ravel()
    lighting = _Lighting(
        idx, C, profile.black_attenuation_per_mm, geom.x_pixels, pitch, R, backlight, colour, colour_pitch
    )
    lost = 0
    worst = 0.0
    for r in range(rows):
        cs = cross_section(
            geom,
            r,
            tolerance_mm=settings.tolerance_mm,
            exact=settings.exact,
            image_plane=not settings.printed,
            printed=settings.printed_surface,
        )
        worst = max(worst, cs.arc_deviation_mm)
        for vi, xv in enumerate(positions):
            origin, d = eye_rays(cs, sample_x, geom.width_mm / 2 + xv, scene.viewer_distance_mm)
            out[vi, r], row_lost = _row_light(cs, origin, d, r, lighting)
            lost += row_lost
        if progress is not None:
            progress(r + 1, rows)
    total = rows * n * R * positions.size
    return TraceResult(out, total, lost / max(1, total), worst)


@dataclass(frozen=True)
class _Lighting:
    """What a traced ray's light is made of: per channel the index ``idx`` (one for all, or C), the black's
    ``attenuation_per_mm``, the pixel grid (``x_pixels``, ``pitch_mm``, ``rays`` per pixel), the ``backlight``
    (rows, n, 3) or white (None) and the image plane's ``colour`` (rows, n, C) or none (the print as printed)."""

    idx: tuple[float, ...]
    channels: int
    attenuation_per_mm: float
    x_pixels: float
    pitch_mm: float
    rays: int
    backlight: np.ndarray | None
    colour: np.ndarray | None
    colour_pitch_mm: float = 0.0  # of ``colour``'s columns: the pixel pitch, or finer (found by the landing x)


def _row_light(cs, origin: np.ndarray, d: np.ndarray, r: int, lighting: _Lighting) -> tuple[np.ndarray, int]:
    """((n, C) light each pixel of scanline ``r`` sends along the rays ``origin``/``d`` (R per pixel, averaged),
    rays lost) through cross-section ``cs``, per colour channel with its refractive index: the backlight (or
    white) where a ray reaches it, the image plane's colour where it meets that."""
    from .trace_kernel import BACKLIGHT, IMAGE

    idx, C, pitch = lighting.idx, lighting.channels, lighting.pitch_mm
    backlight, colour = lighting.backlight, lighting.colour
    n = origin.shape[0] // lighting.rays
    out = np.zeros((n, C))
    lost = 0
    per_index: dict[float, np.ndarray] = {}
    for ci in range(C):
        n_c = idx[ci] if len(idx) == C else idx[0]
        if n_c not in per_index:
            per_index[n_c] = trace_section(cs, origin, d, n_c, lighting.attenuation_per_mm)
        res = per_index[n_c]
        status, T, xe, col = res[:, 0], res[:, 1], res[:, 2], res[:, 3].astype(np.int64)
        if ci == 0:
            lost += int(np.count_nonzero(status == 0))
        value = np.zeros(origin.shape[0])
        on_back = status == BACKLIGHT
        if backlight is None:
            value[on_back] = T[on_back]
        else:
            bc = np.clip(np.floor((xe[on_back] - lighting.x_pixels) / pitch).astype(np.int64), 0, n - 1)
            value[on_back] = T[on_back] * backlight[r, bc, min(ci, backlight.shape[2] - 1)]
        if colour is not None:
            on_img = status == IMAGE
            at = col[on_img]
            if colour.shape[1] != n:  # a finer plane: the column under the landing point
                m = colour.shape[1]
                at = np.clip(np.floor((xe[on_img] - lighting.x_pixels) / lighting.colour_pitch_mm), 0, m - 1)
                at = at.astype(np.int64)
            value[on_img] = T[on_img] * colour[r, at, min(ci, colour.shape[2] - 1)]
        out[:, ci] = value.reshape(n, lighting.rays).mean(axis=1)
    return out, lost
