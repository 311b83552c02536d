"""An independent 2-D tracer of a lenticular print's cross-section, for the tests only.

It shares no code with :mod:`lenticad.simulation.trace` and walks rays another way: fixed small steps
along the ray (not boundary to boundary), black absorption by the midpoint rule over each step, and a
boundary found by bisection on "is this point in resin". The print is a height field: a top surface
``top(x)`` tabulated on a fine grid (lens arcs, flat tops, vertical steps where neighbouring rims
differ), resin from z = 0 up to it over 0 <= x <= width, and per pixel column one black interval
``[image - thickness, image]``. Two ways to build it: from the documented geometry (lens vertices on one
plane, each lens's planar image surface at its design's depth, pixels mirrored under their lens) or
from slices of the exported STL meshes.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GRID_STEP_MM = 1e-4  # the top surface's table
WALL_MM = 1e-3  # a jump of the table larger than this between grid points is a vertical wall


@dataclass
class HeightField:
    x_mm: np.ndarray  # (G,) table of the top surface
    top_mm: np.ndarray  # (G,)
    width_mm: float
    x_pixels_mm: float
    pitch_mm: float
    image_mm: np.ndarray  # (n,) z of each pixel column's image surface (its black's top)
    black_mm: np.ndarray  # (n,) black thickness below it

    def top(self, x):
        """The top surface at ``x``, linear between the table's points (a uniform grid), its end values beyond."""
        step = self.x_mm[1] - self.x_mm[0]
        f = np.clip((np.asarray(x, dtype=np.float64) - self.x_mm[0]) / step, 0.0, self.x_mm.size - 1.0)
        i = np.minimum(f.astype(np.int64), self.x_mm.size - 2)
        t = f - i
        return self.top_mm[i] * (1.0 - t) + self.top_mm[i + 1] * t

    def inside(self, x, z):
        return (x >= 0) & (x <= self.width_mm) & (z >= 0) & (z <= self.top(x))

    def black(self, x, z):
        col = np.floor((x - self.x_pixels_mm) / self.pitch_mm).astype(np.int64)
        ok = (col >= 0) & (col < self.image_mm.size)
        c = np.clip(col, 0, self.image_mm.size - 1)
        hi = self.image_mm[c]
        return ok & (z <= hi) & (z >= hi - self.black_mm[c]) & (self.black_mm[c] > 0)

    def outward_normal(self, x, z):
        """Outward normal of the resin at a boundary point (x, z)."""
        eps = 1e-7
        if abs(z) < eps:
            return np.array([0.0, -1.0])
        if abs(x) < eps:
            return np.array([-1.0, 0.0])
        if abs(x - self.width_mm) < eps:
            return np.array([1.0, 0.0])
        i = int(np.clip(np.searchsorted(self.x_mm, x) - 1, 0, self.x_mm.size - 2))
        za, zb = self.top_mm[i], self.top_mm[i + 1]
        if abs(zb - za) > WALL_MM:  # a vertical step: outward towards the lower side
            return np.array([1.0, 0.0]) if zb < za else np.array([-1.0, 0.0])
        slope = (zb - za) / (self.x_mm[i + 1] - self.x_mm[i])
        nrm = np.array([-slope, 1.0])
        return nrm / np.linalg.norm(nrm)


def from_designs(layout, designs, thickness_bins, profile, z_top_mm) -> HeightField:
    """The documented geometry: lens vertices at ``z_top_mm``, each lens's planar image surface at its design's
    depth, a bare pixel's under the profile's skin, black of bin ``j`` of a lens at ``s`` in column s + w - 1 - j."""
    pitch, m = profile.pixel_pitch_mm, profile.margin_mm
    n = layout.sampling.columns
    width = 2 * m + n * pitch
    x = np.arange(0.0, width + GRID_STEP_MM / 2, GRID_STEP_MM)
    top = np.full(x.size, z_top_mm)
    image = np.empty(n)
    black = np.empty(n)
    s = 0
    for w in layout.scanline_widths(0).tolist():
        x0, x1 = m + s * pitch, m + (s + w) * pitch
        if w == 1:
            image[s] = z_top_mm - profile.no_lens_skin_mm
        else:
            d = designs[w]
            sel = (x >= x0) & (x < x1)
            top[sel] = z_top_mm - d.base_surface.sag(x[sel] - 0.5 * (x0 + x1))
            image[s : s + w] = z_top_mm - d.image.params[0]
        for c in range(s, s + w):
            black[c] = thickness_bins[0, 2 * s + w - 1 - c]
        s += w
    return HeightField(x, top, width, m, pitch, image, black)


def read_stl(path: Path) -> np.ndarray:
    """(T, 3, 3) triangles of a binary or ASCII STL."""
    data = Path(path).read_bytes()
    if data[:5] == b"solid" and b"facet" in data[:400]:
        v = [list(map(float, ln.split()[1:4])) for ln in data.decode().splitlines() if ln.strip().startswith("vertex")]
        return np.asarray(v).reshape(-1, 3, 3)
    (count,) = struct.unpack("<I", data[80:84])
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec = np.frombuffer(data[84 : 84 + 50 * count], dtype=record)
    return rec["v"].astype(np.float64)


def slice_stl(tris: np.ndarray, y: float) -> np.ndarray:
    """(S, 4) segments x0, z0, x1, z1 where the plane ``y`` cuts the triangles (those with two crossed edges)."""
    d = tris[:, :, 1] - y  # (T, 3)
    pts, crossed = [], []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        c = (d[:, a] < 0) != (d[:, b] < 0)
        f = np.where(c, d[:, a] / np.where(c, d[:, a] - d[:, b], 1.0), 0.0)
        p = tris[:, a] + f[:, None] * (tris[:, b] - tris[:, a])
        pts.append(p[:, [0, 2]])
        crossed.append(c)
    crossed = np.stack(crossed, axis=1)  # (T, 3)
    keep = crossed.sum(axis=1) == 2
    pts = np.stack(pts, axis=1)[keep]  # (K, 3 edges, 2)
    order = np.argsort(~crossed[keep], axis=1, kind="stable")[:, :2]  # the two crossed edges, in edge order
    first = np.take_along_axis(pts, order[:, :1, None], axis=1)[:, 0]
    second = np.take_along_axis(pts, order[:, 1:, None], axis=1)[:, 0]
    return np.concatenate([first, second], axis=1).reshape(-1, 4)


def from_stl(clear: Path, black: Path, y_mm: float, profile, n: int) -> HeightField:
    """The print as the meshes hold it at ``y_mm``: the top is the highest clear (or black) surface over each x,
    each pixel column's black the z range of the black slice at its centre."""
    cs = slice_stl(read_stl(clear), y_mm)
    bs = slice_stl(read_stl(black), y_mm)
    allseg = np.concatenate([cs, bs])
    width = float(max(allseg[:, 0].max(), allseg[:, 2].max()))
    x = np.arange(0.0, width + GRID_STEP_MM / 2, GRID_STEP_MM)
    top = np.full(x.size, -np.inf)
    for x0, z0, x1, z1 in allseg:
        lo, hi = min(x0, x1), max(x0, x1)
        if hi - lo < 1e-9:
            continue
        i0, i1 = np.searchsorted(x, lo), np.searchsorted(x, hi, side="right")
        zz = z0 + (z1 - z0) * (x[i0:i1] - x0) / (x1 - x0)
        top[i0:i1] = np.maximum(top[i0:i1], zz)
    top[~np.isfinite(top)] = 0.0
    m, pitch = profile.margin_mm, profile.pixel_pitch_mm
    image, thick = np.zeros(n), np.zeros(n)
    lo, hi = np.minimum(bs[:, 0], bs[:, 2]), np.maximum(bs[:, 0], bs[:, 2])
    for c in range(n):
        xc = m + (c + 0.5) * pitch
        sel = (lo <= xc) & (xc <= hi) & (hi - lo > 1e-9)
        if np.any(sel):
            x0, z0, x1, z1 = bs[sel].T
            zs = z0 + (z1 - z0) * (xc - x0) / (x1 - x0)
            image[c], thick[c] = zs.max(), zs.max() - zs.min()
    return HeightField(x, top, width, m, pitch, image, thick)


def _refract(d, nrm, n1, n2):
    """New direction and whether it crossed (False: total internal reflection). ``nrm`` faces the ray's side."""
    cos_i = -float(d @ nrm)
    eta = n1 / n2
    k = 1 - eta * eta * (1 - cos_i * cos_i)
    if k < 0:
        return d + 2 * cos_i * nrm, False
    out = eta * d + (eta * cos_i - math.sqrt(k)) * nrm
    return out / np.linalg.norm(out), True


def trace(
    hf: HeightField, eye, targets, n_resin: float, attenuation: float, step_mm: float = 1e-3, max_steps: int = 200000
):
    """Transmittance to a white backlight of rays from ``eye`` (x, z), or one eye per ray (R, 2), through
    ``targets`` (R, 2). A ray still inside after ``max_steps`` steps (trapped in the base by total internal
    reflection) brings back nothing."""
    eye = np.broadcast_to(np.asarray(eye, dtype=np.float64), targets.shape)
    d = targets - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    z0 = hf.top_mm.max() + 1e-3
    p = eye + d * ((eye[:, 1] - z0) / -d[:, 1])[:, None]
    R = len(p)
    inres = np.zeros(R, dtype=bool)
    T = np.ones(R)
    value = np.zeros(R)
    active = np.ones(R, dtype=bool)
    for _ in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        q = p[idx] + step_mm * d[idx]
        now = hf.inside(q[:, 0], q[:, 1])
        # rays that leave without an event
        air = ~inres[idx]
        below = air & ~now & (q[:, 1] < 0) & (d[idx, 1] < 0)
        escaped = air & ~now & (((q[:, 1] > z0) & (d[idx, 1] >= 0)) | (q[:, 0] < -5) | (q[:, 0] > hf.width_mm + 5))
        for j in idx[below]:
            x_b = p[j, 0] + (0 - p[j, 1]) / d[j, 1] * d[j, 0] if p[j, 1] > 0 else p[j, 0]
            value[j] = T[j] if 0 <= x_b <= hf.width_mm else 0.0
            active[j] = False
        active[idx[escaped]] = False
        event = (now != inres[idx]) & ~below & ~escaped
        plain = ~event & ~below & ~escaped
        pi = idx[plain]
        mid = p[pi] + 0.5 * step_mm * d[pi]
        T[pi] *= np.where(inres[pi] & hf.black(mid[:, 0], mid[:, 1]), math.exp(-attenuation * step_mm), 1.0)
        p[pi] = p[pi] + step_mm * d[pi]
        ev = idx[event]
        if ev.size:
            # bisection, all event rays at once: inside(p + a d) == inres, inside(p + b d) != inres
            a, b = np.zeros(ev.size), np.full(ev.size, step_mm)
            for _ in range(45):  # 2e-3 mm / 2**45: below a double's resolution at 100 mm
                c = 0.5 * (a + b)
                pc = p[ev] + c[:, None] * d[ev]
                same = hf.inside(pc[:, 0], pc[:, 1]) == inres[ev]
                a, b = np.where(same, c, a), np.where(same, b, c)
            for j, aj in zip(ev.tolist(), a.tolist()):
                hit = p[j] + aj * d[j]
                if inres[j]:
                    nb = max(1, int(round(aj / 1e-4)))
                    ts = (np.arange(nb) + 0.5) / nb * aj
                    pts = p[j] + ts[:, None] * d[j]
                    T[j] *= math.exp(-attenuation * (aj / nb) * np.count_nonzero(hf.black(pts[:, 0], pts[:, 1])))
                nrm = hf.outward_normal(*hit)
                if float(d[j] @ nrm) > 0:
                    nrm = -nrm
                n1, n2 = (n_resin, 1.0) if inres[j] else (1.0, n_resin)
                d[j], crossed = _refract(d[j], nrm, n1, n2)
                if crossed:
                    inres[j] = not inres[j]
                p[j] = hit + 1e-8 * d[j]
    return value
