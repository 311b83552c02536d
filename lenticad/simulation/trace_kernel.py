"""The 2-D ray walk through a :class:`~lenticad.simulation.cross_section.CrossSection` (numba, float64).

A ray starts in air above the print and walks from boundary to boundary. At each hit the medium beyond
is found by looking straight up from a point just past the hit (the nearest segment above a point is
the upper boundary of the face holding it, or the lower boundary of a face above it: air). Between
media of equal index (clear and black resin) the ray goes straight on; elsewhere Snell's law refracts
it, or it is totally internally reflected. Inside a medium it is absorbed by Beer–Lambert,
``exp(-attenuation * path)``. A ray ends on the backlight (it leaves the print downwards over its
footprint), on the opaque image plane (a marker segment), or lost (it leaves upwards or sideways into
the dark room, or takes more than ``max_events`` boundaries). Fresnel losses are not modelled.
"""

from __future__ import annotations

import math

import numba

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)

LOST, BACKLIGHT, IMAGE = 0, 1, 2
#: Hits nearer than this (mm) along the ray are the boundary it starts on.
EPS_MM = 1e-9
#: How far past a hit (mm) the medium beyond is looked up.
PROBE_MM = 1e-6


@numba.njit(cache=True, nogil=True)
def _medium_at(x, z, seg, face, face_mat, bin_x0, bin_mm, bin_start, bin_seg):  # pragma: no cover - compiled
    b = int(math.floor((x - bin_x0) / bin_mm))
    if b < 0 or b >= bin_start.size - 1:
        return 0
    best = math.inf
    mat = 0
    for j in range(bin_start[b], bin_start[b + 1]):
        k = bin_seg[j]
        if face[k] < 0:
            continue
        x0, z0, x1, z1 = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
        lo, hi = min(x0, x1), max(x0, x1)
        if hi - lo < 1e-12 or x < lo or x >= hi:
            continue
        zs = z0 + (z1 - z0) * (x - x0) / (x1 - x0)
        if zs < z:
            continue
        up = x1 < x0  # CCW loop: right to left is a face's upper boundary (outward normal up)
        if zs < best - 1e-9:
            best = zs
            mat = face_mat[face[k]] if up else 0
        elif abs(zs - best) <= 1e-9 and up:  # coincident edges: the face below the point claims it
            mat = face_mat[face[k]]
    return mat


@numba.njit(cache=True, nogil=True)
def _next_hit(px, pz, dx, dz, seg, face, bin_x0, bin_mm, bin_start, bin_seg):  # pragma: no cover - compiled
    nb = bin_start.size - 1
    b = int(math.floor((px - bin_x0) / bin_mm))
    step = 1 if dx > 0 else -1
    while True:
        if 0 <= b < nb:
            xl = bin_x0 + b * bin_mm
            xr = xl + bin_mm
            best_t = math.inf
            best_k = -1
            best_s = 0.0
            for j in range(bin_start[b], bin_start[b + 1]):
                k = bin_seg[j]
                ex = seg[k, 2] - seg[k, 0]
                ez = seg[k, 3] - seg[k, 1]
                den = dx * ez - dz * ex
                if den == 0.0:
                    continue
                ax = seg[k, 0] - px
                az = seg[k, 1] - pz
                t = (ax * ez - az * ex) / den
                s = (ax * dz - az * dx) / den
                # a marker of the image plane wins over a boundary it coincides with
                nearer = t < best_t or (face[k] < 0 and t <= best_t + 1e-12)
                if t > EPS_MM and nearer and -1e-12 <= s <= 1.0 + 1e-12:
                    hx = px + t * dx
                    if xl - 1e-9 <= hx <= xr + 1e-9:
                        best_t, best_k, best_s = t, k, s
            if best_k >= 0:
                return best_k, best_t, min(max(best_s, 0.0), 1.0)
        elif (b < 0 and step < 0) or (b >= nb and step > 0):
            return -1, 0.0, 0.0
        if abs(dx) < 1e-15:
            return -1, 0.0, 0.0
        b += step


@numba.njit(cache=True, nogil=True)
def trace_rays(
    origin, direction, seg, normal, face, column, face_mat, index, attenuation, grid, box, max_events, out
):  # pragma: no cover - compiled
    """Walk rays ``origin`` (R, 2) along unit ``direction`` (R, 2) through the cross-section.

    ``index`` and ``attenuation`` (per mm) per material code; ``grid`` = (bin_x0_mm, bin_mm, bin_start,
    bin_segment); ``box`` = (width_mm, z_top_mm), the print's extent. Writes ``out`` (R, 4): status (LOST,
    BACKLIGHT, IMAGE), transmittance, exit x (mm; where it meets the backlight or the image plane), image column
    (-1 if none).
    """
    bin_x0, bin_mm, bin_start, bin_seg = grid
    width_mm, z_top = box
    for r in range(origin.shape[0]):
        px, pz = origin[r, 0], origin[r, 1]
        dx, dz = direction[r, 0], direction[r, 1]
        m = 0
        T = 1.0
        status = LOST
        xe = math.nan
        col = -1
        for _ in range(max_events):
            # in air below the print going down, or above it going up, nothing more is met
            done = m == 0 and ((pz <= 0.0 and dz < 0.0) or (pz >= z_top and dz >= 0.0))
            k, t, s = -1, 0.0, 0.0
            if not done:
                k, t, s = _next_hit(px, pz, dx, dz, seg, face, bin_x0, bin_mm, bin_start, bin_seg)
            if k < 0:
                if m == 0 and dz < 0.0:
                    xb = px + (0.0 - pz) / dz * dx if pz > 0.0 else px
                    if 0.0 <= xb <= width_mm:
                        status = BACKLIGHT
                        xe = xb
                break
            T *= math.exp(-attenuation[m] * t)
            qx = px + t * dx
            qz = pz + t * dz
            if face[k] < 0:  # the opaque image plane
                status = IMAGE
                xe = qx
                col = column[k]
                break
            ax, az = qx + dx * PROBE_MM, qz + dz * PROBE_MM
            m2 = _medium_at(ax, az, seg, face, face_mat, bin_x0, bin_mm, bin_start, bin_seg)
            if index[m2] != index[m]:
                # facet normal, against the ray: decides the side; the interpolated normal bends the ray
                fx, fz = seg[k, 3] - seg[k, 1], -(seg[k, 2] - seg[k, 0])
                fl = math.hypot(fx, fz)
                fx, fz = fx / fl, fz / fl
                if dx * fx + dz * fz > 0.0:
                    fx, fz = -fx, -fz
                nx = normal[k, 0] * (1.0 - s) + normal[k, 2] * s
                nz = normal[k, 1] * (1.0 - s) + normal[k, 3] * s
                nl = math.hypot(nx, nz)
                if nl < 1e-12:
                    nx, nz = fx, fz
                else:
                    nx, nz = nx / nl, nz / nl
                    if nx * fx + nz * fz < 0.0:
                        nx, nz = -nx, -nz
                eta = index[m] / index[m2]
                for attempt in range(2):
                    cos_i = -(dx * nx + dz * nz)
                    kk = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
                    if kk < 0.0:  # total internal reflection
                        ndx, ndz = dx + 2.0 * cos_i * nx, dz + 2.0 * cos_i * nz
                        ok = ndx * fx + ndz * fz > 0.0
                        new_m = m
                    else:
                        f = eta * cos_i - math.sqrt(kk)
                        ndx, ndz = eta * dx + f * nx, eta * dz + f * nz
                        ok = ndx * fx + ndz * fz < 0.0
                        new_m = m2
                    if ok or attempt == 1:
                        break
                    nx, nz = fx, fz  # the interpolated normal sent the ray to the wrong side: use the facet's
                nl = math.hypot(ndx, ndz)
                dx, dz = ndx / nl, ndz / nl
                m = new_m
            else:
                m = m2
            px, pz = qx, qz
        out[r, 0] = status
        out[r, 1] = T if status != LOST else 0.0
        out[r, 2] = xe
        out[r, 3] = col
