"""Closed triangle meshes of solids swept along y, built directly from 2-D cross-sections: no 3-D boolean.

A strip of the print is, per material, a run of y-slabs, each an extrusion of a 2-D cross-section in
(x, z). The mesh of their union follows from 2-D work alone:

- every y interval between breakpoints has one cross-section ``C_k`` (the Clipper2 union of the pieces
  that cover it), whose loops give the side walls over the interval;
- every breakpoint plane ``Y_k`` gets caps: ``C_k - C_(k-1)`` where the solid starts (facing -y) and
  ``C_(k-1) - C_k`` where it ends (facing +y);
- every boundary edge on a plane (wall tops, wall bottoms, cap edges) is split at every point of that
  plane lying on it, so walls and caps share their edges exactly. Vertices keep the profiles' exact
  coordinates (Clipper2's fixed-point rounding, ~2e-9 mm, is undone by snapping back to them).

Where two parts of the solid touch only along an edge or at a point (a pinch), a notch
``notch_mm`` wide is cut from one interval's cross-section there, and the affected planes are redone.
:func:`closed_sweep` checks the result (every directed edge once and its reverse once, every vertex fan
one disk) and returns None when it is not a closed 2-manifold; the caller then falls back to the 3-D
boolean. This replaces unioning one extruded prism per slab in 3-D, whose long cap triangles made
manifold3d's boolean the export's largest cost (see benchmarks/RESULTS.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)

#: Clipper2 (manifold3d's CrossSection) moves points by ~2e-9 mm: output points within this of an exact
#: input point are put back on it, and points within this of an edge are on it (mm).
SNAP_MM = 1e-7


@dataclass(frozen=True)
class Piece:
    """A prism: the cross-section ``loops`` ((N, 2) arrays in (x, z), CCW outer loops, CW holes, non-zero
    fill) extruded over ``y0 .. y1`` (mm)."""

    y0: float
    y1: float
    loops: tuple


# --------------------------------------------------------------------------- compiled helpers


@numba.njit(cache=True)
def _slot(cx, cz, mask):  # pragma: no cover - compiled
    h = (np.uint64(cx) * np.uint64(0x9E3779B97F4A7C15)) ^ (np.uint64(cz) * np.uint64(0xC2B2AE3D27D4EB4F))
    h ^= h >> np.uint64(29)
    return np.int64(h & np.uint64(mask))


@numba.njit(cache=True)
def _grid(ref, h):  # pragma: no cover - compiled
    """A hash grid of cell size ``h`` over points ``ref`` (m, 2): per slot its cell and a linked list."""
    m = ref.shape[0]
    size = 16
    while size < 2 * m:
        size *= 2
    kx = np.zeros(size, np.int64)
    kz = np.zeros(size, np.int64)
    head = np.full(size, -1, np.int64)
    nxt = np.full(max(m, 1), -1, np.int64)
    for i in range(m):
        cx = np.int64(np.floor(ref[i, 0] / h))
        cz = np.int64(np.floor(ref[i, 1] / h))
        s = _slot(cx, cz, size - 1)
        while head[s] >= 0 and (kx[s] != cx or kz[s] != cz):
            s = (s + 1) & (size - 1)
        kx[s], kz[s] = cx, cz
        nxt[i] = head[s]
        head[s] = i
    return kx, kz, head, nxt


@numba.njit(cache=True)
def _snap_points(q, ref, kx, kz, head, nxt, h, tol):  # pragma: no cover - compiled
    """``q`` (n, 2) with each point within ``tol`` of a point of ``ref`` moved onto the nearest one, and
    which were moved."""
    n = q.shape[0]
    out = np.empty_like(q)
    moved = np.zeros(n, np.bool_)
    size = head.shape[0]
    for i in range(n):
        cx0 = np.int64(np.floor(q[i, 0] / h))
        cz0 = np.int64(np.floor(q[i, 1] / h))
        best, bd = -1, tol * tol
        for dx in range(-1, 2):
            for dz in range(-1, 2):
                cx, cz = cx0 + dx, cz0 + dz
                s = _slot(cx, cz, size - 1)
                while head[s] >= 0 and (kx[s] != cx or kz[s] != cz):
                    s = (s + 1) & (size - 1)
                j = head[s]
                while j >= 0:
                    ddx, ddz = q[i, 0] - ref[j, 0], q[i, 1] - ref[j, 1]
                    d2 = ddx * ddx + ddz * ddz
                    if d2 <= bd:
                        best, bd = j, d2
                    j = nxt[j]
        if best >= 0:
            out[i, 0], out[i, 1] = ref[best, 0] + 0.0, ref[best, 1] + 0.0
            moved[i] = True
        else:
            out[i, 0], out[i, 1] = q[i, 0] + 0.0, q[i, 1] + 0.0  # -0.0 -> 0.0: equal positions, equal bits
    return out, moved


@numba.njit(cache=True)
def _unique_rows(pts):  # pragma: no cover - compiled
    """Distinct rows of ``pts`` (n, 2) in order of first appearance, and each row's index among them."""
    n = pts.shape[0]
    bits = pts.view(np.uint64)
    size = 16
    while size < 2 * n:
        size *= 2
    table = np.full(size, -1, np.int64)
    inv = np.empty(n, np.int64)
    first = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        s = _slot(np.int64(bits[i, 0]), np.int64(bits[i, 1]), size - 1)
        while True:
            j = table[s]
            if j < 0:
                table[s] = m
                first[m] = i
                inv[i] = m
                m += 1
                break
            f = first[j]
            if bits[f, 0] == bits[i, 0] and bits[f, 1] == bits[i, 1]:
                inv[i] = j
                break
            s = (s + 1) & (size - 1)
    U = np.empty((m, 2))
    for j in range(m):
        U[j, 0], U[j, 1] = pts[first[j], 0], pts[first[j], 1]
    return U, inv


@numba.njit(cache=True)
def _clean_loops(pts, off):  # pragma: no cover - compiled
    """Loops (flat points, offsets) without consecutive repeats (wrapping), and without loops left under 3
    points."""
    keep = np.zeros(pts.shape[0], np.bool_)
    new_off = np.zeros(off.shape[0], np.int64)
    n_loops = 0
    total = 0
    for lp in range(off.shape[0] - 1):
        a, b = off[lp], off[lp + 1]
        cnt = 0
        for i in range(a, b):
            p = b - 1 if i == a else i - 1
            if pts[i, 0] != pts[p, 0] or pts[i, 1] != pts[p, 1]:
                cnt += 1
        if cnt >= 3:
            for i in range(a, b):
                p = b - 1 if i == a else i - 1
                if pts[i, 0] != pts[p, 0] or pts[i, 1] != pts[p, 1]:
                    keep[i] = True
            total += cnt
            n_loops += 1
            new_off[n_loops] = total
    return keep, new_off[: n_loops + 1]


@numba.njit(cache=True)
def _grown(a, n, size):  # pragma: no cover - compiled
    """A new array of ``size`` elements of ``a``'s type holding ``a[:n]`` first (the rest unset). Element by
    element: an array-to-slice copy compiles numba's shape-mismatch error formatting (seconds per kernel)."""
    out = np.empty(size, a.dtype)
    for i in range(n):
        out[i] = a[i]
    return out


@numba.njit(cache=True, inline="always")
def _edge_candidates(U, order, xs_sorted, pa, pb, eps, ts, ids):  # pragma: no cover - compiled
    """The plane's points near the edge ``pa`` -> ``pb`` (strictly between its ends, within 8 ``eps``) as their
    parameters along it into ``ts`` and indices into ``ids`` (grown where full): returns (ts, ids, count)."""
    ax, az = U[pa, 0], U[pa, 1]
    dx, dz = U[pb, 0] - ax, U[pb, 1] - az
    L2 = dx * dx + dz * dz
    lo = np.searchsorted(xs_sorted, min(ax, ax + dx) - eps)
    hi = np.searchsorted(xs_sorted, max(ax, ax + dx) + eps, side="right")
    k = 0
    for j in range(lo, hi):
        q = order[j]
        if q == pa or q == pb:
            continue
        qx, qz = U[q, 0] - ax, U[q, 1] - az
        t = (qx * dx + qz * dz) / L2
        if t <= 0.0 or t >= 1.0:
            continue
        cr = qx * dz - qz * dx
        if cr * cr > 64.0 * eps * eps * L2:  # candidates: near the edge; kept below if near its piece
            continue
        if k == ts.shape[0]:
            ts, ids = _grown(ts, k, 2 * k), _grown(ids, k, 2 * k)
        ts[k] = t
        ids[k] = q
        k += 1
    return ts, ids, k


@numba.njit(cache=True, inline="always")
def _points_on_edge(U, pa, pb, ts, ids, k, eps):  # pragma: no cover - compiled
    """Which of the ``k`` candidates (:func:`_edge_candidates`) lie on the edge ``pa`` -> ``pb``: within ``eps``
    of the piece of the edge (between the points already on it) where each falls, so that points on a gently
    bent run of the neighbour's boundary are found whichever of its points the edge passes closest to. Returns
    (the candidates' order along the edge, whether each in that order is on it)."""
    srt = np.argsort(ts[:k], kind="mergesort")
    sel = np.zeros(k, np.bool_)
    changed = True
    while changed:
        changed = False
        for r in range(k):
            if sel[r]:
                continue
            prev, nxt = pa, pb
            for r2 in range(r - 1, -1, -1):
                if sel[r2]:
                    prev = ids[srt[r2]]
                    break
            for r2 in range(r + 1, k):
                if sel[r2]:
                    nxt = ids[srt[r2]]
                    break
            q = ids[srt[r]]
            sx, sz = U[nxt, 0] - U[prev, 0], U[nxt, 1] - U[prev, 1]
            qx, qz = U[q, 0] - U[prev, 0], U[q, 1] - U[prev, 1]
            s2 = sx * sx + sz * sz
            tq = (qx * sx + qz * sz) / s2
            cq = qx * sz - qz * sx
            if 0.0 < tq < 1.0 and cq * cq <= eps * eps * s2:
                sel[r] = True
                changed = True
    return srt, sel


@numba.njit(cache=True)
def _refine(U, order, xs_sorted, loop_idx, loop_off, eps):  # pragma: no cover - compiled
    """Split every edge of every loop at the plane's points lying on it.

    ``U`` (m, 2) the plane's points, ``order`` their indices sorted by x (``xs_sorted`` those x values);
    loops as point indices ``loop_idx`` with offsets ``loop_off``. Returns the refined points (indices) and
    ``start``: the chain of edge ``i`` of loop ``lp`` is ``out[start[i + lp] : start[i + lp + 1] + 1]``
    (each loop has one more slot, where its first point is stored again)."""
    n_edges = loop_idx.shape[0]
    n_loops = loop_off.shape[0] - 1
    cap = n_edges * 2 + 16
    out = np.empty(cap, np.int64)
    start = np.empty(n_edges + n_loops, np.int64)
    n = 0
    e_out = 0
    ts = np.empty(64, np.float64)
    ids = np.empty(64, np.int64)
    for lp in range(n_loops):
        a0, a1 = loop_off[lp], loop_off[lp + 1]
        for i in range(a0, a1):
            pa = loop_idx[i]
            pb = loop_idx[a0 if i + 1 == a1 else i + 1]
            ts, ids, k = _edge_candidates(U, order, xs_sorted, pa, pb, eps, ts, ids)
            if n + k + 2 > cap:
                cap = 2 * (n + k + 2)
                out = _grown(out, n, cap)
            start[e_out] = n
            e_out += 1
            out[n] = pa
            n += 1
            if k > 0:  # the candidates on the edge, in their order along it
                srt, sel = _points_on_edge(U, pa, pb, ts, ids, k, eps)
                for r in range(k):
                    if sel[r]:
                        out[n] = ids[srt[r]]
                        n += 1
        start[e_out] = n  # the loop's closing point: its first point again
        e_out += 1
        if n + 1 > cap:
            cap = 2 * (n + 1)
            out = _grown(out, n, cap)
        out[n] = loop_idx[a0]
        n += 1
    return out[:n], start


@numba.njit(cache=True)
def _walls(U0, U1, r0, s0, r1, s1, loop_off, base0, base1):  # pragma: no cover - compiled
    """Triangles of the side walls over one interval: per loop edge, its chain on the lower plane (points
    ``U0``, refined ``r0``/``s0``) zipped to its chain on the upper plane (``U1``, ``r1``/``s1``) by
    position along the edge; vertex ids offset by ``base0`` / ``base1``. Wound outwards (interior left of
    a loop edge)."""
    n_loops = loop_off.shape[0] - 1
    total = 0
    for lp in range(n_loops):
        for i in range(loop_off[lp], loop_off[lp + 1]):
            e = i + lp
            total += (s0[e + 1] - s0[e]) + (s1[e + 1] - s1[e])
    tris = np.empty((total, 3), np.int64)
    t = 0
    for lp in range(n_loops):
        for i in range(loop_off[lp], loop_off[lp + 1]):
            e = i + lp
            b_lo, b_hi = s0[e], s0[e + 1]  # chain r0[b_lo .. b_hi], inclusive
            c_lo, c_hi = s1[e], s1[e + 1]
            ax, az = U0[r0[b_lo], 0], U0[r0[b_lo], 1]
            dx, dz = U0[r0[b_hi], 0] - ax, U0[r0[b_hi], 1] - az
            i0, i1 = b_lo, c_lo
            while i0 < b_hi or i1 < c_hi:
                adv_bottom = False
                if i1 == c_hi:
                    adv_bottom = True
                elif i0 < b_hi:
                    tb = (U0[r0[i0 + 1], 0] - ax) * dx + (U0[r0[i0 + 1], 1] - az) * dz
                    tt = (U1[r1[i1 + 1], 0] - ax) * dx + (U1[r1[i1 + 1], 1] - az) * dz
                    adv_bottom = tb <= tt
                if adv_bottom:  # (bottom i, top j, bottom i+1)
                    tris[t, 0], tris[t, 1], tris[t, 2] = base0 + r0[i0], base1 + r1[i1], base0 + r0[i0 + 1]
                    i0 += 1
                else:  # (bottom i, top j, top j+1)
                    tris[t, 0], tris[t, 1], tris[t, 2] = base0 + r0[i0], base1 + r1[i1], base1 + r1[i1 + 1]
                    i1 += 1
                t += 1
    return tris


@numba.njit(cache=True)
def _fan_counts(n_verts, tris):  # pragma: no cover - compiled
    """Per vertex, the number of separate triangle fans around it (1 on a closed 2-manifold, 0 when
    unused), from the link edges (for triangle (v, a, b): a -> b); -1 where the link is not cycles."""
    T = tris.shape[0]
    deg = np.zeros(n_verts + 1, np.int64)
    for t in range(T):
        for c in range(3):
            deg[tris[t, c] + 1] += 1
    for v in range(n_verts):
        deg[v + 1] += deg[v]
    la = np.empty(3 * T, np.int64)
    lb = np.empty(3 * T, np.int64)
    fill = deg[:-1].copy()
    for t in range(T):
        for c in range(3):
            v = tris[t, c]
            la[fill[v]] = tris[t, (c + 1) % 3]
            lb[fill[v]] = tris[t, (c + 2) % 3]
            fill[v] += 1
    fans = np.zeros(n_verts, np.int64)
    for v in range(n_verts):
        lo, hi = deg[v], deg[v + 1]
        m = hi - lo
        if m == 0:
            continue
        used = np.zeros(m, np.bool_)
        count = 0
        bad = False
        for s in range(m):
            if used[s]:
                continue
            count += 1
            cur = s
            while True:
                used[cur] = True
                nxt = -1
                for r in range(m):  # the link edge that starts where this one ends
                    if not used[r] and la[lo + r] == lb[lo + cur]:
                        nxt = r
                        break
                if nxt < 0:
                    break
                cur = nxt
            if la[lo + s] != lb[lo + cur]:
                bad = True
        fans[v] = -1 if bad else count
    return fans


# --------------------------------------------------------------------------- the sweep


#: Float32 steps (at the largest coordinate) between neighbouring grid points: lib3mf writes 3MF coordinates
#: as decimal text that is off by up to ~1 float32 step, so vertices are kept this many steps apart
MIN_STEPS_APART = 4


def mesh_grid_mm(max_coord_mm: float) -> float:
    """The grid mesh vertices are put on (mm): 4 float32 steps at the print's largest coordinate (1.2e-4 mm
    for a 490 mm print, 1.5e-5 mm for 60 mm). A power of two, so grid points are exact in float32 (STL),
    and distinct vertices stay distinct in lib3mf's 3MF text."""
    # at least 2**-18 mm (3.8 nm): lib3mf's default 6 decimals round to 1e-6 mm, which is coarser than
    # float32's step below 8 mm (benchmarks/lib3mf_text_error.py)
    return max(2.0**-18, MIN_STEPS_APART * float(np.spacing(np.float32(abs(max_coord_mm)))))


def on_grid(a, grid_mm: float):
    """Values rounded to the nearest multiple of ``grid_mm`` (a power of two: exact), -0.0 -> 0.0."""
    if np.isscalar(a):
        return float(np.round(a / grid_mm) * grid_mm) + 0.0
    return np.round(np.asarray(a, dtype=np.float64) / grid_mm) * grid_mm + 0.0


#: Cap triangles under this area (mm²) are slivers: the triangulator may join three collinear points
MIN_AREA_MM2 = 1e-10


def _flip_slivers(U: np.ndarray, tris: np.ndarray, rounds: int = 1000) -> np.ndarray:
    """A planar triangulation (points ``U`` (m, 2), CCW triangles (T, 3)) with each sliver's longest edge
    flipped: the sliver ``(e0, e1, m)`` and its neighbour ``(e1, e0, s)`` become ``(e1, m, s)`` and
    ``(m, e0, s)``, which keeps the outline and every other edge. A flip is made only where both new
    triangles are larger than the sliver; slivers left (none in practice) stay."""
    tris = tris.copy()

    def area(t):
        a, b, c = U[t[..., 0]], U[t[..., 1]], U[t[..., 2]]
        return 0.5 * (
            (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
        )

    tried: set = set()
    for _ in range(rounds):
        small = [int(t) for t in np.nonzero(area(tris) < MIN_AREA_MM2)[0] if int(t) not in tried]
        if not small:
            break
        owner = {(int(tris[t, i]), int(tris[t, (i + 1) % 3])): t for t in range(len(tris)) for i in range(3)}
        t = small[0]
        tried.add(t)
        v = [int(x) for x in tris[t]]
        lengths = [np.hypot(*(U[v[(i + 1) % 3]] - U[v[i]])) for i in range(3)]
        i = int(np.argmax(lengths))
        e0, e1, m = v[i], v[(i + 1) % 3], v[(i + 2) % 3]
        n = owner.get((e1, e0))
        if n is None:
            continue
        s = [int(x) for x in tris[n] if int(x) not in (e0, e1)][0]
        new = np.array([[e1, m, s], [m, e0, s]])
        if np.all(area(new) > area(tris[t])):
            tris[t], tris[n] = new
            tried.clear()  # the neighbourhood changed: slivers passed over may flip now
    return tris


def _flat(loops: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Loops as flat points (n, 2) and offsets (L + 1,)."""
    if not loops:
        return np.zeros((0, 2)), np.zeros(1, np.int64)
    pts = np.ascontiguousarray(np.concatenate(loops), dtype=np.float64)
    off = np.concatenate([[0], np.cumsum([len(p) for p in loops])]).astype(np.int64)
    return pts, off


def _split(pts: np.ndarray, off: np.ndarray) -> list[np.ndarray]:
    return [pts[off[i] : off[i + 1]] for i in range(len(off) - 1)]


def _cross_section(pts: np.ndarray, off: np.ndarray):
    from .regions import nonzero_section

    return nonzero_section(_split(pts, off))


@dataclass
class _Loops:
    pts: np.ndarray  # (n, 2)
    off: np.ndarray  # (L + 1,)
    new: np.ndarray | None = None  # the points that are no input point (intersections), (k, 2)

    @property
    def empty(self) -> bool:
        return len(self.off) == 1


_NONE = _Loops(np.zeros((0, 2)), np.zeros(1, np.int64))


class _WallEdges:
    """The wall edges on one plane (both cross-sections' loops, each edge split at the plane's points lying on
    it, as the walls are built), so that the caps' edges are split at the same points.

    A cap's boundary runs along the cross-sections' boundaries, but its edges are pieces of their edges (cut at
    the intersections), so deciding "this point lies on this edge" again for a cap edge can differ from the
    decision for the wall edge it lies along where two boundaries cross within a grid step of a vertex (a
    near-miss a train-scale print meets a few times per strip): the cap and the wall then split the same
    segment differently and the mesh has open edges. :meth:`follow` takes each cap edge's splits from the wall
    chain that holds both of its ends instead."""

    #: the most wall points between a cap edge's ends that are taken as its splits
    MAX_SPLITS = 8

    def __init__(self, U, order, xs, loop_sets, eps):
        self.m = np.int64(len(U))
        self.chains: list[np.ndarray] = []
        for idx, off in loop_sets:
            if len(off) < 2:
                continue
            r, s = _refine(U, order, xs, idx, off, eps)
            self.chains += [r[s[off[i] + i] : s[off[i + 1] + i]] for i in range(len(off) - 1)]
        if self.chains:
            heads = np.concatenate(self.chains)
            tails = np.concatenate([np.roll(c, -1) for c in self.chains])
            self.keys = np.unique(np.concatenate([heads * self.m + tails, tails * self.m + heads]))
        else:
            self.keys = np.zeros(0, np.int64)
        self._where: dict[int, list[tuple[int, int]]] | None = None

    def _positions(self) -> dict[int, list[tuple[int, int]]]:
        if self._where is None:
            self._where = {}
            for ci, c in enumerate(self.chains):
                for pos, v in enumerate(c.tolist()):
                    self._where.setdefault(v, []).append((ci, pos))
        return self._where

    def _path(self, u: int, v: int) -> list[int] | None:
        """The wall points strictly between ``u`` and ``v`` along a wall chain holding both (the shortest)."""
        best = None
        for ci, pos in self._positions().get(u, ()):
            c = self.chains[ci]
            n = len(c)
            for step in (1, -1):
                between = []
                for j in range(1, self.MAX_SPLITS + 2):
                    w = int(c[(pos + step * j) % n])
                    if w == v:
                        if best is None or len(between) < len(best):
                            best = between
                        break
                    between.append(w)
        return best

    def follow(self, chain: np.ndarray) -> np.ndarray:
        """A cap loop (point ids, cyclic) with every edge that is no wall edge replaced by the wall's splits."""
        if not len(self.keys) or len(chain) < 2:
            return chain
        nxt = np.roll(chain, -1)
        keys = chain * self.m + nxt
        pos = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        odd = np.nonzero(self.keys[pos] != keys)[0]
        if not len(odd):
            return chain
        out: list[int] = []
        todo = set(odd.tolist())
        for i, (u, v) in enumerate(zip(chain.tolist(), nxt.tolist())):
            out.append(u)
            if i in todo:
                out += self._path(u, v) or []
        return np.asarray(out, dtype=np.int64)


@dataclass
class _Plane:
    U: np.ndarray  # (m, 2) its distinct points
    order: np.ndarray  # their indices sorted by x
    xs: np.ndarray
    below: np.ndarray  # point indices of the lower interval's loops (its cross-section's points, in order)
    above: np.ndarray
    caps: np.ndarray  # (T, 3) local point indices, wound outwards
    eps: float  # a point this close to an edge (mm) splits it, on walls and caps alike


class Sweep:
    """The union of ``pieces`` (:class:`Piece`), meshed plane by plane; cross-sections and planes are kept,
    so that cutting notches into a few intervals redoes only their planes."""

    def __init__(self, pieces: list[Piece], grid_mm: float | None = None):
        # every coordinate on one grid (mesh_grid_mm): exact in float32, as the files hold them (STL, 3MF),
        # so what is checked here is what is written; curves closer than the grid coincide instead of
        # leaving slivers between them
        if grid_mm is None:
            top = max((float(np.max(np.abs(lp))) for p in pieces for lp in p.loops if len(lp)), default=1.0)
            grid_mm = mesh_grid_mm(max([top] + [abs(p.y0) for p in pieces] + [abs(p.y1) for p in pieces]))
        self.grid_mm = g = grid_mm
        self.pieces = [
            Piece(on_grid(p.y0, g), on_grid(p.y1, g), tuple(on_grid(lp, g) for lp in p.loops)) for p in pieces
        ]
        self.Y = np.array(sorted({float(p.y0) for p in self.pieces} | {float(p.y1) for p in self.pieces}))
        exact = np.concatenate([lp for p in self.pieces for lp in p.loops] + [np.zeros((0, 2))])
        self.exact = np.ascontiguousarray(exact, dtype=np.float64)
        self.cover = []
        for a, b in zip(self.Y[:-1], self.Y[1:]):
            self.cover.append(tuple(i for i, p in enumerate(self.pieces) if p.y0 <= a and p.y1 >= b))
        self._sections: dict = {}
        self._planes: dict = {}
        self.variant: dict[int, int] = {}  # plane index -> index into VARIANTS, where the first did not close
        self._union: dict = {}
        self.grid = _grid(self.exact, 4 * SNAP_MM)  # a hash grid of the exact points, to snap back to
        # points this close to an edge are on it: rounding an intersection to the grid moves it up to
        # 0.71 grid steps off the edges it lies on
        self.eps = g

    def _snap(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _snap_points(np.ascontiguousarray(pts, dtype=np.float64), self.exact, *self.grid, 4 * SNAP_MM, SNAP_MM)

    def _to_loops(self, cs, extra: tuple | None = None) -> _Loops:
        """A CrossSection's loops snapped back to exact points (and to the points of ``extra``: an
        earlier result's new points, so that both share them)."""
        pts, off = _flat([np.asarray(p, dtype=np.float64) for p in cs.to_polygons()])
        if len(pts) == 0:
            return _NONE
        pts, moved = self._snap(pts)
        if extra is not None and len(extra[0]) and not moved.all():
            pts[~moved] = _snap_points(np.ascontiguousarray(pts[~moved]), extra[0], *extra[1], 4 * SNAP_MM, SNAP_MM)[0]
        raw = pts[~moved]  # new points (intersections), before rounding: what a later result shares
        pts[~moved] = on_grid(raw, self.grid_mm)
        keep, off = _clean_loops(pts, off)
        return _Loops(np.ascontiguousarray(pts[keep]), off, np.ascontiguousarray(raw))

    #: How close (in grid steps) a point must be to an edge to split it, per try: the first closes all but a
    #: few planes of a train-scale strip; a plane whose edges do not pair up is rebuilt with the next
    #: (:func:`closed_sweep`). Where two boundaries cross at a shallow angle within a grid step of a vertex,
    #: the rounded crossing and the vertex are both about a grid step from both boundaries, so which of them
    #: splits which edge depends on this distance; in 300 seeded such crossings the first closed 294, the
    #: second 5 and the third 1 (tests/cad/test_sweep.py draws 120 of them).
    VARIANTS = (1.0, 0.5, 2.0, 0.25, 4.0)

    def section(self, k: int, cuts: tuple) -> _Loops:
        """Interval ``k``'s cross-section less the rectangles ``cuts`` ((x0, z0, x1, z1) each)."""
        key = (k, cuts)
        if key not in self._sections:
            cover = self.cover[k]
            if not cover:
                self._sections[key] = _NONE
            else:
                if cover not in self._union:
                    pts, off = _flat([lp for i in cover for lp in self.pieces[i].loops])
                    self._union = {cover: _cross_section(pts, off)}  # one kept: neighbours share covers
                cs = self._union[cover]
                if cuts:
                    rects = [np.array([[a, b], [c, b], [c, d], [a, d]], dtype=np.float64) for a, b, c, d in cuts]
                    cs = cs - _cross_section(*_flat(rects))
                self._sections[key] = self._to_loops(cs)
        return self._sections[key]

    def plane(self, k: int, below_key, above_key) -> _Plane:
        """Plane ``Y[k]`` between two cross-sections (keys for :meth:`section`, None: nothing), built with the
        plane's variant (:attr:`VARIANTS`, ``self.variant[k]``, default the first)."""
        v = self.variant.get(k, 0)
        key = (k, below_key, above_key, v)
        if key in self._planes:
            return self._planes[key]
        eps = self.VARIANTS[v] * self.eps
        below = self.section(*below_key) if below_key else _NONE
        above = self.section(*above_key) if above_key else _NONE
        import manifold3d as m3d

        if below.empty:
            starts, ends = above, _NONE
        elif above.empty:
            starts, ends = _NONE, below
        else:
            a, b = _cross_section(above.pts, above.off), _cross_section(below.pts, below.off)
            starts = self._to_loops(a - b)
            new = starts.new if starts.new is not None else np.zeros((0, 2))
            ends = self._to_loops(b - a, (new, _grid(new, 4 * SNAP_MM)) if len(new) else None)
        allp = np.concatenate([below.pts, above.pts, starts.pts, ends.pts])
        U, inv = _unique_rows(np.ascontiguousarray(allp))
        nb, na, ns = len(below.pts), len(above.pts), len(starts.pts)
        order = np.argsort(U[:, 0], kind="mergesort")
        xs = np.ascontiguousarray(U[order, 0])
        caps = []
        walls = None
        for loops, first, flip in ((starts, nb + na, False), (ends, nb + na + ns, True)):
            if loops.empty:
                continue
            idx = inv[first : first + len(loops.pts)]
            r, s = _refine(U, order, xs, idx, loops.off, eps)
            chains = [r[s[loops.off[i] + i] : s[loops.off[i + 1] + i]] for i in range(len(loops.off) - 1)]
            if walls is None:
                walls = _WallEdges(U, order, xs, [(inv[:nb], below.off), (inv[nb : nb + na], above.off)], eps)
            chains = [walls.follow(c) for c in chains]
            local = np.asarray(m3d.triangulate([U[c] for c in chains]), dtype=np.int64)
            ids = np.concatenate(chains)[local]
            # a loop touching itself (or another) at a point holds it twice: a triangle joining both copies
            # has no area; without it its two neighbours share the edge it had
            ids = ids[(ids[:, 0] != ids[:, 1]) & (ids[:, 1] != ids[:, 2]) & (ids[:, 0] != ids[:, 2])]
            ids = _flip_slivers(U, ids)
            caps.append(ids[:, ::-1] if flip else ids)  # starts face -y (CCW as given), ends +y
        pl = _Plane(
            U,
            order,
            xs,
            inv[:nb],
            inv[nb : nb + na],
            np.concatenate(caps) if caps else np.zeros((0, 3), np.int64),
            eps,
        )
        self._planes[key] = pl
        return pl

    def mesh(self, cuts: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(V, 3) float64 vertices, (T, 3) int64 triangles of the union less ``cuts`` (per interval, a tuple
        of (x0, z0, x1, z1) rectangles removed over its whole length)."""
        cuts = cuts or {}
        K = len(self.cover)
        keys = [(k, tuple(cuts.get(k, ()))) if self.cover[k] else None for k in range(K)]
        planes = [self.plane(k, keys[k - 1] if k > 0 else None, keys[k] if k < K else None) for k in range(K + 1)]
        base = np.concatenate([[0], np.cumsum([len(p.U) for p in planes])]).astype(np.int64)
        verts = np.empty((int(base[-1]), 3))
        for k, pl in enumerate(planes):
            verts[base[k] : base[k + 1], 0] = pl.U[:, 0]
            verts[base[k] : base[k + 1], 1] = self.Y[k]
            verts[base[k] : base[k + 1], 2] = pl.U[:, 1]
        tris = [pl.caps + base[k] for k, pl in enumerate(planes) if len(pl.caps)]
        for k in range(K):
            if keys[k] is None:
                continue
            sec = self.section(*keys[k])
            if sec.empty:
                continue
            p0, p1 = planes[k], planes[k + 1]
            r0, s0 = _refine(p0.U, p0.order, p0.xs, p0.above, sec.off, p0.eps)
            r1, s1 = _refine(p1.U, p1.order, p1.xs, p1.below, sec.off, p1.eps)
            tris.append(_walls(p0.U, p1.U, r0, s0, r1, s1, sec.off, base[k], base[k + 1]))
        if not tris:
            return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
        return verts, np.ascontiguousarray(np.concatenate(tris))


def check_closed(verts: np.ndarray, tris: np.ndarray) -> dict:
    """What keeps a mesh (V, 3), (T, 3) from being a closed oriented 2-manifold: directed edges used more
    than once (``repeated_edges``) or without their reverse (``open_edges``), vertices whose triangles form
    more than one fan (``pinched_vertex_ids``); and the pinch edges (each direction twice: two parts
    touching along the edge), (P, 2) vertex ids."""
    t = np.asarray(tris, dtype=np.int64)
    none = np.zeros(0, np.int64)
    if len(t) == 0:
        pe = np.zeros((0, 2), np.int64)
        return {"repeated_edges": 0, "open_edges": 0, "pinch_edges": pe, "pinched_vertex_ids": none}
    d = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = np.int64(len(verts))
    key = d[:, 0] * n + d[:, 1]
    rev = d[:, 1] * n + d[:, 0]
    uk, cnt = np.unique(key, return_counts=True)
    pos = np.minimum(np.searchsorted(uk, rev), len(uk) - 1)
    has_rev = uk[pos] == rev
    twice = uk[cnt > 1]
    twice_rev = (twice % n) * n + twice // n
    pinch = twice[np.isin(twice_rev, twice)]
    pe = np.stack([pinch // n, pinch % n], axis=1)
    pe = pe[pe[:, 0] < pe[:, 1]]
    fans = _fan_counts(len(verts), t)
    return {
        "repeated_edges": int((cnt > 1).sum()),
        "open_edges": int((~has_rev).sum()),
        "pinch_edges": pe,
        "pinched_vertex_ids": np.nonzero((fans != 1) & (fans != 0))[0],
    }


def mesh_volume(verts: np.ndarray, tris: np.ndarray) -> float:
    """Enclosed volume of a closed mesh (V, 3), (T, 3), wound outwards (mm³; float64 sums)."""
    if len(tris) == 0:
        return 0.0
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _interval_of(Y: np.ndarray, ys: np.ndarray, cover: list) -> int:
    """The interval to notch for a pinch at heights ``ys``: the one it spans; on a plane the shorter of the
    two beside it that has material (the notch runs along its whole length)."""
    lo, hi = float(ys.min()), float(ys.max())
    k = int(np.searchsorted(Y, lo))
    if hi > lo:
        return k
    beside = [j for j in (k - 1, k) if 0 <= j < len(cover) and cover[j]]
    return min(beside, key=lambda j: Y[j + 1] - Y[j]) if beside else min(k, len(cover) - 1)


def _bad_planes(Y: np.ndarray, verts: np.ndarray, tris: np.ndarray) -> set[int]:
    """The planes (indices into ``Y``) holding an end of a directed edge that has no reverse, or that is used
    more than once without being a pinch (both directions twice)."""
    t = np.asarray(tris, dtype=np.int64)
    d = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = np.int64(len(verts))
    key, rev = d[:, 0] * n + d[:, 1], d[:, 1] * n + d[:, 0]
    uk, cnt = np.unique(key, return_counts=True)
    pos = np.minimum(np.searchsorted(uk, rev), len(uk) - 1)
    has_rev = uk[pos] == rev
    fwd, back = cnt[np.searchsorted(uk, key)], np.where(has_rev, cnt[pos], 0)
    bad = ~has_rev | ((fwd > 1) & (fwd != back))
    ids = np.unique(d[bad].ravel())
    return {int(k) for k in np.searchsorted(Y, verts[ids, 1])}


def closed_sweep(
    pieces: list[Piece], notch_mm: float, rounds: int = 3, grid_mm: float | None = None, why: list | None = None
):
    """The closed mesh of the union of ``pieces``: ``(verts (V, 3), tris (T, 3) int64, notches,
    notch_volume_mm3)``, with a notch ``notch_mm`` wide cut where parts touch only along an edge or at a
    point (the volume they removed); None when no closed 2-manifold results (the caller falls back to a
    3-D boolean; ``why``, a list, then gets the reason). Vertices lie on ``grid_mm`` (default
    :func:`mesh_grid_mm` of the largest coordinate).

    A plane whose edges do not pair up is rebuilt with the next of :attr:`Sweep.VARIANTS` (the others are
    kept), until every plane closes or one has tried them all."""
    if not pieces:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), 0, 0.0
    sweep = Sweep(pieces, grid_mm)
    cuts: dict[int, list] = {}
    notches = 0
    unnotched = None
    for _ in range(rounds + 1):
        for _attempt in range(len(Sweep.VARIANTS)):
            verts, tris = sweep.mesh({k: tuple(v) for k, v in cuts.items()})
            report = check_closed(verts, tris)
            edges, points = report["pinch_edges"], report["pinched_vertex_ids"]
            if not report["open_edges"] and report["repeated_edges"] == 2 * len(edges):
                break
            bad = _bad_planes(sweep.Y, verts, tris)
            spent = [k for k in bad if sweep.variant.get(k, 0) + 1 >= len(Sweep.VARIANTS)]
            if spent or not bad:
                if why is not None:
                    y = ", ".join(f"{sweep.Y[k]:g}" for k in sorted(spent or bad)[:5])
                    why.append(
                        f"{report['open_edges']} open and {report['repeated_edges'] - 2 * len(edges)} repeated "
                        f"edges at y = {y} mm after every way of splitting edges ({len(Sweep.VARIANTS)})"
                    )
                return None
            for k in bad:
                sweep.variant[k] = sweep.variant.get(k, 0) + 1
        else:
            if why is not None:
                why.append(f"planes still open after {len(Sweep.VARIANTS)} rebuilds")
            return None
        volume = mesh_volume(verts, tris)
        unnotched = volume if unnotched is None else unnotched
        if not len(edges) and not len(points):
            return verts, tris, notches, unnotched - volume
        on_edge = set(edges.ravel().tolist())
        groups = [verts[list(e)] for e in edges] + [verts[[v]] for v in points if int(v) not in on_edge]
        for g in groups:
            k = _interval_of(sweep.Y, g[:, 1], sweep.cover)
            lo, hi = g.min(axis=0) - notch_mm, g.max(axis=0) + notch_mm
            cuts.setdefault(k, []).append((float(lo[0]), float(lo[2]), float(hi[0]), float(hi[2])))
            notches += 1
    if why is not None:
        why.append(f"pinches left after {rounds} rounds of notches")
    return None
