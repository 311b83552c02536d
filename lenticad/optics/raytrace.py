"""2-D ray tracing in the scanline plane, vectorised over ray bundles, float64.

A ray is an origin ``(x, z)`` and a unit direction ``(dx, dz)``. A surface placed in the scene is
a :class:`Placed` graph: ``z(x) = z_vertex - sag(x - x_centre)`` over ``|x - x_centre| <= half_width``.

Every ray carries a status instead of NaN: :data:`OK`, :data:`MISS` (left the aperture, or never
reached the surface), :data:`TIR` (total internal reflection). Failed rays keep finite coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .surfaces import Surface

OK, MISS, TIR = 0, 1, 2
STATUS_NAMES = {OK: "ok", MISS: "miss", TIR: "tir"}


@dataclass(frozen=True)
class Placed:
    """A surface in the scene: vertex at ``(x_centre, z_vertex)``, aperture ``|x - x_centre| <= half_width``."""

    surface: Surface
    half_width: float
    x_centre: float = 0.0
    z_vertex: float = 0.0

    def z(self, x: np.ndarray) -> np.ndarray:
        """Height (mm) of the placed surface at ``x`` (mm), same shape as ``x``."""
        return self.z_vertex - self.surface.sag(np.asarray(x) - self.x_centre)

    def normal(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit normal pointing up (+z side) at ``x``."""
        local = np.clip(np.asarray(x, dtype=np.float64) - self.x_centre, -self.half_width, self.half_width)
        s = self.surface.slope(local)
        # z = z_vertex - sag(x): the upward normal is (sag', 1) normalised; a vertical tangent gives (±1, 0)
        steep = ~np.isfinite(s)
        s_safe = np.where(steep, 0.0, s)
        norm = np.hypot(s_safe, 1.0)
        return np.where(steep, np.sign(s), s_safe / norm), np.where(steep, 0.0, 1.0 / norm)

    def z_range(self, samples: int = 257) -> tuple[float, float]:
        """(lowest, highest) z over the aperture (dense sampling plus the vertex and rims)."""
        x = self.x_centre + np.linspace(-self.half_width, self.half_width, samples)
        z = self.z(x)
        return float(z.min()), float(max(z.max(), self.z_vertex))


def intersect(
    placed: Placed,
    ox: np.ndarray,
    oz: np.ndarray,
    dx: np.ndarray,
    dz: np.ndarray,
    *,
    tol: float = 1e-13,
    max_iter: int = 100,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First crossing of each ray with a placed graph surface, by bracketed Newton on the sag.

    The ray is restricted to the parameter interval where it is inside the aperture and between the
    surface's lowest and highest points; the first sign change of ``g(t) = z_ray(t) - z_surf(x_ray(t))``
    on a fine scan brackets the root, which safeguarded Newton then polishes (bisection whenever a
    Newton step leaves the bracket), so steep rims keep their digits.

    Returns
    -------
    t, x, z : (N,) float64 hit parameter and point (origin for failed rays)
    status : (N,) int8, OK or MISS
    """
    ox, oz, dx, dz = (np.asarray(a, dtype=np.float64) for a in np.broadcast_arrays(ox, oz, dx, dz))
    n = ox.shape[0]
    zlo, zhi = placed.z_range()
    margin = 1e-9 * max(1.0, placed.half_width)
    zlo, zhi = zlo - margin, zhi + margin
    lo_x, hi_x = placed.x_centre - placed.half_width, placed.x_centre + placed.half_width

    # parameter interval inside the z slab and the aperture
    def slab(o, d, lo, hi):
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / d, (hi - o) / d
        inside = (o >= lo) & (o <= hi)
        enter = np.where(d != 0, np.minimum(t1, t2), np.where(inside, -np.inf, np.inf))
        leave = np.where(d != 0, np.maximum(t1, t2), np.where(inside, np.inf, -np.inf))
        return enter, leave

    ez, lz = slab(oz, dz, zlo, zhi)
    ex, lx = slab(ox, dx, lo_x, hi_x)
    t0 = np.maximum.reduce([ez, ex, np.zeros(n)])
    t1 = np.minimum(lz, lx)
    valid = np.isfinite(t0) & np.isfinite(t1) & (t1 >= t0)
    t0 = np.where(valid, t0, 0.0)
    t1 = np.where(valid, t1, 0.0)

    def g(t):
        x = ox + t * dx
        return oz + t * dz - placed.z(np.clip(x, lo_x, hi_x))

    # scan for the first sign change of g (from either side: rays may leave the resin upwards)
    steps = 16
    a = t0.copy()
    b = t1.copy()
    ga = g(t0)
    found = valid & (ga == 0.0)
    prev_t, prev_g = t0, ga
    for i in range(1, steps + 1):
        ti = t0 + (t1 - t0) * (i / steps)
        gi = g(ti)
        new = valid & ~found & (prev_g != 0) & (np.sign(gi) != np.sign(prev_g))
        a = np.where(new, prev_t, a)
        b = np.where(new, ti, b)
        found |= new
        prev_t, prev_g = ti, gi
    exact = valid & (ga == 0.0)
    a = np.where(exact, t0, a)
    b = np.where(exact, t0, b)
    side = np.sign(g(a))  # sign of g at the bracket's near end

    # safeguarded Newton inside [a, b], g(a) and g(b) of opposite signs
    t = 0.5 * (a + b)
    scale = max(1.0, placed.half_width)
    for _ in range(max_iter):
        x = ox + t * dx
        gt = g(t)
        dg = dz + placed.surface.slope(np.clip(x, lo_x, hi_x) - placed.x_centre) * dx
        near = np.sign(gt) == side
        a = np.where(found & near, t, a)
        b = np.where(found & ~near, t, b)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = t - gt / dg
        bad = ~np.isfinite(tn) | (tn <= np.minimum(a, b)) | (tn >= np.maximum(a, b))
        tn = np.where(bad, 0.5 * (a + b), tn)
        tn = np.where(gt == 0.0, t, tn)
        done = np.abs(tn - t) <= tol * scale
        t = np.where(found, tn, t)
        if np.all(done | ~found):
            break
    x = ox + t * dx
    z = oz + t * dz
    status = np.where(found, OK, MISS).astype(np.int8)
    t = np.where(found, t, 0.0)
    return t, np.where(found, x, ox), np.where(found, z, oz), status


def refract(
    dx: np.ndarray, dz: np.ndarray, nx: np.ndarray, nz: np.ndarray, n1: float | np.ndarray, n2: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Snell refraction of unit directions at unit normals (either orientation).

    Returns the refracted unit direction and a status (OK or TIR; a TIR ray keeps its direction).
    """
    dx, dz, nx, nz = (np.asarray(a, dtype=np.float64) for a in (dx, dz, nx, nz))
    cos_i = -(dx * nx + dz * nz)
    flip = cos_i < 0  # normal on the far side: turn it towards the incoming ray
    nx = np.where(flip, -nx, nx)
    nz = np.where(flip, -nz, nz)
    cos_i = np.abs(cos_i)
    eta = np.asarray(n1, dtype=np.float64) / np.asarray(n2, dtype=np.float64)
    k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
    tir = k < 0
    cos_t = np.sqrt(np.maximum(k, 0.0))
    rx = eta * dx + (eta * cos_i - cos_t) * nx
    rz = eta * dz + (eta * cos_i - cos_t) * nz
    norm = np.hypot(rx, rz)
    rx, rz = rx / norm, rz / norm
    status = np.where(tir, TIR, OK).astype(np.int8)
    return np.where(tir, dx, rx), np.where(tir, dz, rz), status


def intersect_plane_z(ox, oz, dx, dz, z_plane: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crossing of rays with the horizontal plane ``z = z_plane``: (x, t, status)."""
    ox, oz, dx, dz = (np.asarray(a, dtype=np.float64) for a in (ox, oz, dx, dz))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (z_plane - oz) / dz
    ok = np.isfinite(t) & (t >= 0)
    t = np.where(ok, t, 0.0)
    return ox + t * dx, t, np.where(ok, OK, MISS).astype(np.int8)
