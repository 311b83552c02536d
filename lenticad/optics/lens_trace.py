"""A lens traced: orthographic bundles from given angles through a lens surface onto its image surface.

One tracer for the lens design (:mod:`lenticad.solver.lenses`, which scores the hits against each view's pixel)
and the landing tables (:mod:`lenticad.optics.landing`, which count them per pixel). Pixels are mirrored under
the lens: view ``j`` of ``v`` belongs to pixel ``v - 1 - j`` counted from the left (light from the left lands on
the right).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .raytrace import MISS, OK, Placed, intersect, refract


def view_angles_deg(fov_deg: float, views: int) -> np.ndarray:
    """(v,) centre angle of each view's bundle, from -F/2 to +F/2."""
    return -fov_deg / 2 + (np.arange(views) + 0.5) * fov_deg / views


def pixel_targets_mm(width_mm: float, views: int) -> np.ndarray:
    """(v,) x of the pixel centre each view belongs to (mirrored: view j -> pixel v-1-j)."""
    p = width_mm / views
    left_to_right = -width_mm / 2 + (np.arange(views) + 0.5) * p
    return left_to_right[::-1]


@dataclass
class Trace:
    """Rays of every view through a lens. Arrays shaped (v, N)."""

    x_surface: np.ndarray
    z_surface: np.ndarray
    x_image: np.ndarray
    z_image: np.ndarray
    status: np.ndarray
    origin_x: np.ndarray
    origin_z: np.ndarray


def trace_lens(
    surface,
    image,
    half_width: float,
    index: float,
    angles_deg: np.ndarray,
    rays_per_view: int,
    image_graph=None,
    column_only: bool = True,
) -> Trace:
    """Trace orthographic bundles arriving from ``angles_deg`` (world frame) through a lens.

    Bundles are sampled across the whole aperture (ray ``k`` aimed at ``x_k``, the midpoints of N
    equal parts of the aperture, on the lens surface); a ray shadowed by another part of the
    surface, or leaving through the side, has status MISS. ``surface`` is given over the aperture
    (x from its centre; a rotated lens passes its decentred surface); ``image`` is the design's image surface
    (:class:`~lenticad.solver.lens_types.ImageSurface`: its ``type`` and ``params``). ``image_graph`` (a Surface whose
    sag is the depth below the vertex) replaces the design's image surface for every bundle alike:
    the simulator's way to meet a stepped surface with rays from any angle. With ``column_only``
    a ray landing beyond the lens's own column is a MISS; without, it lands on the image surface
    continued past the column and is scored by its distance (how rotated lenses are designed: their
    outer views graze the column's edge, and a fixed penalty for a ray 0.1 px outside would dominate).
    """
    angles = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    v = angles.size
    N = int(rays_per_view)
    r = half_width
    xk = -r + (np.arange(N) + 0.5) * (2 * r / N)
    lens = Placed(surface, half_width=r)
    zk = lens.z(xk)
    sin_t, cos_t = np.sin(angles)[:, None], np.cos(angles)[:, None]
    dx = np.broadcast_to(-sin_t, (v, N)).ravel()
    dz = np.broadcast_to(-cos_t, (v, N)).ravel()
    _, ztop = lens.z_range()
    lift = (ztop - zk[None, :] + r) / cos_t  # back along the ray to above the lens
    ox = (xk[None, :] + lift * sin_t).ravel()
    oz = (zk[None, :] + lift * cos_t).ravel()
    _, hx, hz, st = intersect(lens, ox, oz, dx, dz)
    aimed = np.tile(xk, v)
    st = np.where(np.abs(hx - aimed) > 1e-9 * max(r, 1.0), MISS, st).astype(np.int8)
    nx, nz = lens.normal(hx)
    rx, rz, st2 = refract(dx, dz, nx, nz, 1.0, index)
    st = np.where(st == OK, st2, st)
    if image_graph is not None:  # any graph surface given as depths below the vertex (simulation),
        # reaching over both neighbours so light past the aperture lands on their pixels
        _, ix, iz, st3 = intersect(Placed(image_graph, half_width=3 * r), hx, hz, rx, rz)
        st = np.where(st == OK, st3, st)
    elif (depth := image.type.aim_depths(image.params, v, N)) is not None:  # flat: planar, or each view's patch
        t = (-depth - hz) / rz
        ok = np.isfinite(t) & (t > 0)
        ix, iz = hx + np.where(ok, t, 0.0) * rx, hz + np.where(ok, t, 0.0) * rz
        st = np.where((st == OK) & ~ok, MISS, st)
    else:
        placed = Placed(image.type.design_graph(image.params, r), half_width=r if column_only else 3 * r)
        _, ix, iz, st3 = intersect(placed, hx, hz, rx, rz)
        st = np.where(st == OK, st3, st)
    if image_graph is None and column_only:
        st = np.where((st == OK) & (np.abs(ix) > r * (1 + 1e-12)), MISS, st).astype(np.int8)
    failed = (st != OK) | ~np.isfinite(ix) | ~np.isfinite(iz)
    ix, iz = np.where(failed, hx, ix), np.where(failed, hz, iz)  # failed rays stop where they are
    st = np.where(failed & (st == OK), MISS, st).astype(np.int8)
    shape = (v, N)
    return Trace(
        hx.reshape(shape),
        hz.reshape(shape),
        ix.reshape(shape),
        iz.reshape(shape),
        st.reshape(shape),
        ox.reshape(shape),
        oz.reshape(shape),
    )
