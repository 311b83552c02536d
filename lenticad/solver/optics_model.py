"""The optics-aware error of a lens: what a viewer sees through the lens that will be built.

The paper's (pinhole) model lets bin ``j`` of a lens show exactly the mean of its rays. A real lens
blurs: a viewer in angular sample ``u`` receives from the lens the blend ``(M p)[u]`` of its pixel
values ``p`` (bin order), with ``M`` the lens's transfer matrix (U × w) traced by
:func:`lenticad.solver.landing.transfer_matrix` (aberrations, crosstalk between the views inside the
lens, light lost at the rim, and with a printer model the printed surface). The error of a lens
over columns ``[s, s+w)`` of an EPI ``x`` (U × n × C) is that of the pixels that will be printed:

    err(s, w) = sum_col sum_u sum_c (x[u, col, c] - (M p_c)[u])**2
              = spatial(s, w) + w * sum_u sum_c (xbar[u, c] - (M p_c)[u])**2

with ``xbar`` the mean over the lens's columns and ``spatial`` the spread of the rays about it (the
part no pixel value can remove). The pixels ``p`` minimise

    ||xbar_c - M p_c||**2 + lam * ||p_c - m_c||**2     subject to 0 <= p <= 1

(``m`` the pinhole bin means, ``lam = regularisation * trace(MᵀM) / w``): a small pull towards the
pinhole values keeps the solve well posed where two views land almost identically, and the bound
is the printable range. Where the unconstrained minimiser ``A xbar`` (``A`` precomputed per width)
lies inside the box it is the answer; otherwise a primal active-set solve of the box QP
(:func:`box_qp`, through the precomputed ``H⁻¹``: each step solves only for the multipliers of the
pixels held at a bound) finds the bounded minimiser exactly. The DP cost is the error (without the
regulariser) of exactly these pixels, so the layout's reported error equals the sum of the DP's
costs and the DP stays exactly optimal for the printed pixels.

With a perfect lens and bins aligned to the samples (``U`` a multiple of ``w``) ``M`` is the bin
indicator, ``p = m`` and the error equals the pinhole error. With fractional bins the pinhole model
charges each sample by its overlap with each bin, while here a sample straddling two pixels sees
their blend: the errors differ by design.

A bare ("no lens") pixel has ``M = 1``: it shows its value at every angle, as in the pinhole model.

With a viewer (:class:`Viewing`; :func:`viewing_for` gives the default scene's) each sample's terms of
the error are weighted by the share of the viewer's path that sees the lens in that direction, scaled
so that the weights of a lens sum to ``U`` (even viewing of every direction gives weight 1 each).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from .. import kernel_cache  # noqa: F401  (first: keys the cache of the kernels below on their sources)
from ..optics.landing import LensTransfer
from .errors import angular_bins, column_prefix

#: Lens positions solved together by :func:`optics_error_table` (the vectorised inner length). Its three
#: (U, BLOCK) float64 work matrices stay in the core's L2; on the 2-core machine 128 was faster than 64
#: and 32 (one paper-scale scanline timed alone, 2026-12-15; the solve's time is bench_solver.py's).
BLOCK = 128
#: Default pull of the pixel solve towards the pinhole bin means (relative to the lens's light).
REGULARISATION = 1e-2


@dataclass(frozen=True)
class Viewing:
    """Where the viewer will be: ``distance_mm`` in front of the print centre, moving evenly over
    ``path_mm`` (from, to) across it. The print is ``columns`` pixels of ``pitch_mm``, field ``fov_deg``.

    Without it every direction in a lens's field counts alike (the light reaching a neighbour at the
    field's edges included); with it, every angular sample of a lens counts by how much of the path
    sees the lens in that direction (viewers past the field of view count on none: they see a neighbour): its
    spatial spread, its angular residual and the backlight a width step shows there alike, so what
    nobody looks at costs nothing. The pixels stay the lens's own bounded solve (they do not depend on
    where the lens sits); the DP cost is the weighted error of exactly those pixels.

    With ``far_mm`` the viewer is anywhere in a zone from ``distance_mm`` to ``far_mm`` away (every distance
    alike, each on the same path): the weights are the mean of :data:`ZONE_DISTANCES` distances' spread evenly
    over the zone (:meth:`distances_mm`).
    """

    distance_mm: float
    path_mm: tuple[float, float]
    columns: int
    pitch_mm: float
    fov_deg: float
    far_mm: float | None = None

    def __post_init__(self):
        d, (a, b) = self.distance_mm, self.path_mm
        if not (math.isfinite(d) and d > 0):
            raise ValueError(f"viewer distance: expected a finite distance > 0 mm, got {d:g} mm")
        if not (math.isfinite(a) and math.isfinite(b) and a <= b):
            raise ValueError(f"viewer path: expected finite positions from <= to (mm), got {a:g} .. {b:g}")
        if not (math.isfinite(self.pitch_mm) and math.isfinite(self.fov_deg)):
            raise ValueError(
                f"viewing: the pixel pitch and field of view must be finite, got {self.pitch_mm:g} mm, "
                f"{self.fov_deg:g} deg"
            )
        if self.far_mm is not None and not (math.isfinite(self.far_mm) and self.far_mm > d):
            raise ValueError(
                f"viewing zone: expected a finite far distance > the near one ({d:g} mm), got {self.far_mm:g} mm"
            )

    def distances_mm(self) -> tuple[float, ...]:
        """The viewer distances the weights average: the one distance, or the zone's midpoints."""
        if self.far_mm is None:
            return (self.distance_mm,)
        step = (self.far_mm - self.distance_mm) / ZONE_DISTANCES
        return tuple(self.distance_mm + (k + 0.5) * step for k in range(ZONE_DISTANCES))

    def weight_table(self, angular_samples: int) -> np.ndarray:
        """:func:`view_weight_table` of this viewing (averaged over a zone's distances)."""
        tables = []
        for d in self.distances_mm():
            view = self.as_array()
            view[1] = d
            tables.append(view_weight_table(view, int(angular_samples), int(self.columns)))
        table = tables[0] if len(tables) == 1 else np.mean(tables, axis=0)
        if not np.any(table > 0.0):
            from ..exceptions import ParameterError

            where = f"{self.distance_mm:g}" + ("" if self.far_mm is None else f"-{self.far_mm:g}")
            raise ParameterError(
                f"viewer: from {where} mm away on {self.path_mm[0]:g}..{self.path_mm[1]:g} mm every lens is seen "
                f"from outside its {self.fov_deg:g} deg field of view, so no lens's own pixels are seen; give a "
                "viewer in front of the print (`viewer_distance_mm`, `viewer_path_mm`)"
            )
        return table

    def as_array(self) -> np.ndarray:
        """The viewing weights as a float64 array for the kernels."""
        return np.asarray(
            [
                1.0,
                self.distance_mm,
                self.path_mm[0],
                self.path_mm[1],
                -self.columns * self.pitch_mm / 2,
                self.pitch_mm,
                self.fov_deg,
            ]
        )


#: Distances a viewing zone's weights average (evenly spread over the zone).
ZONE_DISTANCES = 8

#: The default scene's viewer (:class:`lenticad.simulation.scene.Scene`): 600 mm in front of the print centre,
#: moving from 120 mm left to 120 mm right of it; inside the default viewing zone.
DEFAULT_VIEWER_DISTANCE_MM = 600.0
DEFAULT_VIEWER_PATH_MM = (-120.0, 120.0)
#: The viewers the optics solve assumes unless told: a wall print's passers-by, anywhere from 400 mm to 2 m in
#: front of it, walking from 300 mm left to 300 mm right of its centre (every distance alike). Chosen by
#: measurement under the physical trace (``benchmarks/bench_scene_gain.py``, ``bench_trace_gain.py``).
DEFAULT_VIEWING_ZONE_MM = (400.0, 2000.0)
DEFAULT_ZONE_PATH_MM = (-300.0, 300.0)
#: ``Layout.viewing`` of an optics layout solved with every direction of each lens's field alike.
EVERY_DIRECTION = {"every_direction": True}


def viewing_for(sampling, profile, distance_mm: float | None, path_mm, zone_mm=None) -> Viewing | None:
    """The :class:`Viewing` of a print's ``sampling`` and ``profile``.

    Nothing given: the default viewing zone (:data:`DEFAULT_VIEWING_ZONE_MM` on :data:`DEFAULT_ZONE_PATH_MM`);
    ``distance_mm = inf`` (no path): None, every direction of each lens's field alike (a viewer
    infinitely far away, sweeping the whole field); otherwise both are needed. ``zone_mm`` (near, far)
    instead of ``distance_mm``: a viewer anywhere from near to far away, on ``path_mm`` (default: the default
    zone's path).
    """
    from ..exceptions import ParameterError

    if zone_mm is None and distance_mm is None and path_mm is None:
        zone_mm = DEFAULT_VIEWING_ZONE_MM

    if zone_mm is not None:
        if distance_mm is not None:
            raise ParameterError("`viewing_zone_mm`: give it instead of `viewer_distance_mm`, not with it")
        try:
            near, far = (float(v) for v in zone_mm)
            path = DEFAULT_ZONE_PATH_MM if path_mm is None else (float(path_mm[0]), float(path_mm[1]))
            return Viewing(
                near, path, int(sampling.columns), float(profile.pixel_pitch_mm), float(profile.fov_deg), far_mm=far
            )
        except (TypeError, ValueError, IndexError) as exc:
            raise ParameterError(f"`viewing_zone_mm`: expected NEAR-FAR in mm with 0 < NEAR < FAR ({exc})") from None

    if distance_mm is not None and math.isinf(float(distance_mm)) and float(distance_mm) > 0:
        if path_mm is not None:
            raise ParameterError(
                "`viewer_path_mm`: not used with `viewer_distance_mm` inf (every direction alike); leave it out"
            )
        return None
    if distance_mm is None or path_mm is None:
        raise ParameterError(
            "viewer: give both the distance (`viewer_distance_mm`) and the path (`viewer_path_mm`), "
            "or `viewer_distance_mm` inf for every direction alike"
        )
    try:
        return Viewing(
            float(distance_mm),
            (float(path_mm[0]), float(path_mm[1])),
            int(sampling.columns),
            float(profile.pixel_pitch_mm),
            float(profile.fov_deg),
        )
    except (TypeError, ValueError, IndexError) as exc:
        raise ParameterError(str(exc)) from None


def check_viewer_model(error_model: str, distance_mm, path_mm) -> None:
    """Refuse a viewer with the pinhole model (the viewer weights the optics model only)."""
    from ..exceptions import ParameterError

    if error_model == "pinhole" and (distance_mm is not None or path_mm is not None):
        raise ParameterError(
            "`viewer_distance_mm`/`viewer_path_mm`: they weight the optics model; not used with `error_model` pinhole"
        )


def viewing_record(viewing: Viewing | None) -> dict:
    """What ``Layout.viewing`` records of an optics solve's ``viewing`` (JSON: no infinities)."""
    if viewing is None:
        return dict(EVERY_DIRECTION)
    out = {"distance_mm": viewing.distance_mm, "path_mm": list(viewing.path_mm)}
    if viewing.far_mm is not None:
        out["zone_mm"] = [viewing.distance_mm, viewing.far_mm]
    return out


def recorded_viewer(record: dict | None) -> dict:
    """The viewer keywords of :func:`viewing_for` (``distance_mm``, ``path_mm``, ``zone_mm``) that give the
    viewer a layout records (:func:`viewing_record`); none recorded (an optics layout from before the default
    viewer existed): every direction alike."""
    v = record or EVERY_DIRECTION
    if v.get("every_direction"):
        return {"distance_mm": math.inf, "path_mm": None}
    if v.get("zone_mm"):
        return {"distance_mm": None, "path_mm": tuple(v["path_mm"]), "zone_mm": tuple(v["zone_mm"])}
    return {"distance_mm": v["distance_mm"], "path_mm": tuple(v["path_mm"])}


def layout_viewing(layout, profile) -> Viewing | None:
    """The viewer to score ``layout`` (and its regular baselines) for under the optics model: the one it
    was solved for; the default viewer for a pinhole layout (like the default optics solve). An optics
    layout that records none was solved before the default viewer existed: every direction alike."""
    if layout.viewing is None and layout.error_model == "pinhole":
        return viewing_for(layout.sampling, profile, None, None)
    return viewing_for(layout.sampling, profile, **recorded_viewer(layout.viewing))


@numba.njit(cache=True, nogil=True)
def sample_weight(view, U, u, x_mm):  # pragma: no cover - compiled
    """How much angular sample ``u`` of a lens centred at ``x_mm`` is looked at along the viewer's path,
    relative to even viewing of all ``U`` samples (1). A viewer past the lens's field counts on no sample:
    what they see there is a neighbour's pixel, not this lens's edge sample (the weights of a lens sum to
    less than ``U`` when part of the path is past its field). ``view`` as :meth:`Viewing.as_array` (weight 1
    when ``view[0] == 0``)."""
    if view[0] == 0.0:
        return 1.0
    d = view[1]
    a = view[2]
    b = view[3]
    F = view[6]
    lo = -F / 2 + u * F / U
    hi = lo + F / U
    x_lo = x_mm + d * math.tan(math.radians(lo))
    x_hi = x_mm + d * math.tan(math.radians(hi))
    if b > a:
        overlap = min(b, x_hi) - max(a, x_lo)
        return U * overlap / (b - a) if overlap > 0.0 else 0.0
    return float(U) if x_lo <= a < x_hi else 0.0


@numba.njit(cache=True)
def view_weight_table(view, U, columns):  # pragma: no cover - compiled
    """``out[u * (2 columns + 1) + h]``: :func:`sample_weight` of sample ``u`` for a lens centred at
    ``h / 2`` columns from the print's left edge (``h = 2 s + w`` for the lens over ``[s, s + w)``)."""
    H = 2 * columns + 1
    out = np.empty(U * H)
    for u in range(U):
        for h in range(H):
            out[u * H + h] = sample_weight(view, U, u, view[4] + 0.5 * h * view[5])
    return out


class TransferTables(NamedTuple):
    """Per-width matrices of the optics model, flattened row-major (width index ``k`` as in the DP).

    ``M[mat_ptr[k]:mat_ptr[k+1]]`` is M_kᵀ (w, U); ``A`` holds Aᵀ (U, w) at the same offsets
    (unconstrained solve ``p = A xbar``); the transposes make the compiled loops run along contiguous
    memory (axpy form, which vectorises). ``Hinv[sq_ptr[k]:sq_ptr[k+1]]`` is the (w, w) inverse of the
    Hessian ``MᵀM + lam I`` (the bounded solve, :func:`box_qp`). ``SL`` and ``SR`` hold the
    (w, U) transposes of the parts of M landing on the left / right neighbour (zero without spill
    information); ``steps`` is 1 when some lens spills, so the DP charges width steps. The spill is
    also kept sparse (``sp_*``: light reaches a neighbour only near the field's edges), which is what
    the compiled code reads: at a left step sample ``u``'s residual grows by ``sp_l * p_j - sp_lb``
    (``sp_lb`` the spilled light, now backlight; ``sp_l`` that plus the light the deeper neighbour's black
    absorbs, :attr:`LensTransfer.cross_left`), and likewise on the right.
    """

    mat_ptr: np.ndarray
    M: np.ndarray
    A: np.ndarray
    sq_ptr: np.ndarray
    Hinv: np.ndarray
    SL: np.ndarray
    SR: np.ndarray
    steps: np.ndarray  # (1,) int64
    sp_ptr: np.ndarray  # (K+1,) spill entries of width k: sp_ptr[k] .. sp_ptr[k+1]-1
    sp_u: np.ndarray  # angular sample of each entry
    sp_j: np.ndarray  # bin of each entry
    sp_l: np.ndarray  # left-neighbour fraction
    sp_r: np.ndarray  # right-neighbour fraction
    viewer: np.ndarray  # (7,) [on, distance_mm, path_from_mm, path_to_mm, x of column 0 (mm), pitch_mm, fov_deg]
    view_wt: np.ndarray  # (U * (2 columns + 1),) sample_weight of sample u for a lens centred at half-column h
    sp_lb: np.ndarray  # backlight part of each entry at a left step (sp_l less the crossing loss)
    sp_rb: np.ndarray  # the same at a right step


def ideal_transfer(angular_samples: int, width: int) -> np.ndarray:
    """(U, w) transfer of a perfect lens: sample ``u`` sees bin ``j`` in proportion to their overlap."""
    _, bin_ptr, bin_u, bin_wt = angular_bins(angular_samples, np.asarray([width]))
    M = np.zeros((angular_samples, width))
    for j in range(width):
        for e in range(bin_ptr[j], bin_ptr[j + 1]):
            M[bin_u[e], j] = bin_wt[e]  # overlap in samples, already a fraction of one sample
    return M


def _bin_means(angular_samples: int, width: int) -> np.ndarray:
    """(w, U) matrix of the pinhole bin means: ``m = B xbar``."""
    return ideal_transfer(angular_samples, width).T * (width / angular_samples)


def build_tables(
    widths: np.ndarray,
    angular_samples: int,
    transfer: Mapping[int, np.ndarray | LensTransfer] | None,
    regularisation: float = REGULARISATION,
    viewing: Viewing | None = None,
) -> TransferTables:
    """Tables for every width of ``widths``: ``transfer[w]`` (U, w), the ideal lens where absent
    (and ``ones((U, 1))`` for the bare pixel, width 1). ``viewing`` weights the light reaching the
    neighbours by where the viewer will be (:class:`Viewing`)."""
    U = int(angular_samples)
    mats, As, Hinvs, SLs, SRs, CLs, CRs = [], [], [], [], [], [], []
    mat_ptr, sq_ptr = [0], [0]
    for w in (int(v) for v in widths):
        M, SL, SR, CL, CR = _width_matrices(transfer, U, w)
        A, Hinv = _pixel_solve(M, U, w, regularisation)
        mats.append(np.ascontiguousarray(M.T).ravel())
        SLs.append(np.ascontiguousarray(SL.T).ravel())
        SRs.append(np.ascontiguousarray(SR.T).ravel())
        CLs.append(np.ascontiguousarray(CL.T).ravel())
        CRs.append(np.ascontiguousarray(CR.T).ravel())
        As.append(np.ascontiguousarray(A.T).ravel())
        Hinvs.append(Hinv.ravel())
        mat_ptr.append(mat_ptr[-1] + U * w)
        sq_ptr.append(sq_ptr[-1] + w * w)
    cat = lambda xs: np.ascontiguousarray(np.concatenate(xs)) if xs else np.zeros(0)  # noqa: E731
    steps = int(any(np.any(a > 0) for a in SLs + SRs + CLs + CRs))
    sp_ptr, sp_u, sp_j, sp_l, sp_r, sp_lb, sp_rb = [0], [], [], [], [], [], []
    for SLt, SRt, CLt, CRt, w in zip(SLs, SRs, CLs, CRs, (int(v) for v in widths)):
        a, b = SLt.reshape(w, U), SRt.reshape(w, U)
        ca, cb = CLt.reshape(w, U), CRt.reshape(w, U)
        jj, uu = np.nonzero((a > 0) | (b > 0) | (ca > 0) | (cb > 0))
        order = np.lexsort((jj, uu))
        jo, uo = jj[order], uu[order]
        sp_u += uo.tolist()
        sp_j += jo.tolist()
        sp_l += (a[jo, uo] + ca[jo, uo]).tolist()
        sp_r += (b[jo, uo] + cb[jo, uo]).tolist()
        sp_lb += a[jo, uo].tolist()
        sp_rb += b[jo, uo].tolist()
        sp_ptr.append(len(sp_u))
    arr = lambda xs, dt: np.asarray(xs, dtype=dt) if xs else np.zeros(1, dt)  # noqa: E731
    view = np.zeros(7) if viewing is None else viewing.as_array()
    view_wt = np.ones(1) if viewing is None else viewing.weight_table(U)
    return TransferTables(
        np.asarray(mat_ptr, np.int64),
        cat(mats),
        cat(As),
        np.asarray(sq_ptr, np.int64),
        cat(Hinvs),
        cat(SLs),
        cat(SRs),
        np.asarray([steps], np.int64),
        np.asarray(sp_ptr, np.int64),
        arr(sp_u, np.int64),
        arr(sp_j, np.int64),
        arr(sp_l, np.float64),
        arr(sp_r, np.float64),
        view,
        view_wt,
        arr(sp_lb, np.float64),
        arr(sp_rb, np.float64),
    )


def _width_matrices(transfer, U: int, w: int) -> tuple[np.ndarray, ...]:
    """(M, left spill, right spill, left cross, right cross), each (U, w), of width ``w``: ``transfer[w]`` (a
    matrix, or a LensTransfer with its spill), the bare pixel's ones, or the ideal lens; refused unless finite and
    non-negative."""
    SL = SR = CL = CR = np.zeros((U, w))
    if transfer is not None and w in transfer:
        t = transfer[w]
        if hasattr(t, "periodic"):  # a LensTransfer: the spill onto the neighbours too
            M, SL, SR = (np.asarray(a, dtype=np.float64) for a in (t.periodic, t.left, t.right))
            if t.cross_left is not None:
                CL, CR = (np.asarray(a, dtype=np.float64) for a in (t.cross_left, t.cross_right))
        else:
            M = np.asarray(t, dtype=np.float64)
    elif w == 1:
        M = np.ones((U, 1))
    else:
        M = ideal_transfer(U, w)
    for name, a in (
        ("transfer", M),
        ("left spill", SL),
        ("right spill", SR),
        ("left cross", CL),
        ("right cross", CR),
    ):
        if a.shape != (U, w) or not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"{name} matrix of width {w}: expected finite non-negative ({U}, {w}), got {a.shape}")
    return M, SL, SR, CL, CR


def _pixel_solve(M: np.ndarray, U: int, w: int, regularisation: float) -> tuple[np.ndarray, np.ndarray]:
    """(A (w, U), Hinv (w, w)) of the regularised pixel solve through ``M`` (U, w): ``p = A xbar`` unconstrained,
    ``Hinv`` the inverse of its normal matrix (exactly symmetric)."""
    from scipy.linalg import cho_factor, cho_solve

    MtM = M.T @ M
    lam = regularisation * max(float(np.trace(MtM)) / w, 1e-12)
    H = MtM + lam * np.eye(w)
    G = M.T + lam * _bin_means(U, w)
    factor = cho_factor(H)
    A = cho_solve(factor, G)
    Hinv = cho_solve(factor, np.eye(w))
    Hinv = 0.5 * (Hinv + Hinv.T)  # exactly symmetric
    return A, Hinv


def empty_tables() -> TransferTables:
    """Placeholder tables for the pinhole model (the compiled solver takes the arguments either way)."""
    z = np.zeros(1)
    zi = np.zeros(1, np.int64)
    return TransferTables(zi, z, z, zi, z, z, z, zi, np.zeros(2, np.int64), zi, zi, z, z, np.zeros(7), np.ones(1), z, z)


@numba.njit(cache=True)
def scratch_size(max_width: int, angular_samples: int) -> int:
    """Length of the float scratch :func:`lens_solve` needs."""
    return angular_samples + max_width * max_width + 7 * max_width


@numba.njit(cache=True, nogil=True)
def box_qp(Hinv, h0, w, pstar, p, work, bound, warm):  # pragma: no cover - compiled
    """Minimise ``1/2 pᵀHp - gᵀp`` over ``0 <= p <= 1`` in place, from its unconstrained minimiser
    ``pstar`` (w,) ``= H⁻¹g`` and ``Hinv = H⁻¹`` (``Hinv[h0:h0+w*w]``, (w, w) SPD).

    Primal active-set method. With the variables ``B`` held at their bounds ``v``, the minimiser is
    ``z = pstar + H⁻¹[:, B] lam`` with ``H⁻¹[B, B] lam = v - pstar[B]``, and ``lam`` is the gradient on
    ``B`` (the KKT multipliers): each step costs a ``|B|``-sized solve, not a factorisation of the
    free block. From the bound set ``warm`` (w,: -1 at 0, +1 at 1, 0 free; the lens one column to the left's, or
    zeros: the clipped start): step to the first bound ``z`` crosses and hold it there, or at
    ``z`` release the bound variable whose multiplier has the wrong sign; stop at the KKT point (finite
    for a strictly convex QP; capped, then clipped). ``work`` holds at least ``w*w + 6w`` floats and
    ``bound`` ``w`` int64; ``warm`` receives the final bound set. The result depends only on the final bound set.
    """
    L = work[: w * w]
    rhs = work[w * w : w * w + w]
    lam = work[w * w + w : w * w + 2 * w]
    state = work[w * w + 2 * w : w * w + 3 * w]  # -1 at 0, +1 at 1, 0 free
    z = work[w * w + 4 * w : w * w + 5 * w]
    _start_bounds(pstar, p, state, warm, w)
    for _ in range(4 * w + 10):
        nb = 0
        for j in range(w):
            if state[j] != 0.0:
                bound[nb] = j
                nb += 1
        _held_minimiser(Hinv, h0, w, pstar, state, bound, nb, L, rhs, lam, z)
        if _step_to_first_bound(p, z, state, w):
            continue
        for j in range(w):  # z itself: the result depends on the final set only
            p[j] = z[j]
        aw = _most_wrong_multiplier(lam, bound, state, nb)
        if aw < 0:
            for j in range(w):
                warm[j] = state[j]
            return
        state[bound[aw]] = 0.0
    for j in range(w):  # not reached for a strictly convex QP; a safe finish all the same
        p[j] = 0.0 if not (p[j] > 0.0) else (1.0 if p[j] > 1.0 else p[j])
        warm[j] = 0.0


@numba.njit(cache=True, nogil=True, inline="always")
def _start_bounds(pstar, p, state, warm, w):  # pragma: no cover - compiled
    """:func:`box_qp`'s start: the bound set ``warm`` where it holds one, else ``pstar`` clipped into the box
    (NaN at 0), into ``p`` (w,) and ``state`` (w,: -1 at 0, +1 at 1, 0 free)."""
    for j in range(w):
        v = pstar[j]
        if warm[j] != 0.0:
            state[j] = warm[j]
            p[j] = 0.0 if warm[j] < 0.0 else 1.0
        elif not (v > 0.0):  # also NaN
            p[j] = 0.0
            state[j] = -1.0
        elif v >= 1.0:
            p[j] = 1.0
            state[j] = 1.0
        else:
            p[j] = v
            state[j] = 0.0


@numba.njit(cache=True, nogil=True, inline="always")
def _held_minimiser(Hinv, h0, w, pstar, state, bound, nb, L, rhs, lam, z):  # pragma: no cover - compiled
    """The minimiser ``z`` (w,) with the ``nb`` variables ``bound[:nb]`` held at their bounds, and their
    multipliers ``lam`` (nb,): ``H⁻¹[B, B] lam = v - pstar[B]`` by Cholesky (``L``, ``rhs`` scratch)."""
    for a in range(nb):
        ja = bound[a]
        rhs[a] = (0.0 if state[ja] < 0.0 else 1.0) - pstar[ja]
        for b in range(a + 1):  # Cholesky of Hinv[B, B]
            jb = bound[b]
            acc = Hinv[h0 + ja * w + jb]
            for q in range(b):
                acc -= L[a * w + q] * L[b * w + q]
            if a == b:
                L[a * w + a] = np.sqrt(acc if acc > 1e-300 else 1e-300)
            else:
                L[a * w + b] = acc / L[b * w + b]
    for a in range(nb):  # forward, then back substitution
        acc = rhs[a]
        for q in range(a):
            acc -= L[a * w + q] * lam[q]
        lam[a] = acc / L[a * w + a]
    for a in range(nb - 1, -1, -1):
        acc = lam[a]
        for q in range(a + 1, nb):
            acc -= L[q * w + a] * lam[q]
        lam[a] = acc / L[a * w + a]
    for j in range(w):
        acc = pstar[j]
        for a in range(nb):
            acc += Hinv[h0 + j * w + bound[a]] * lam[a]
        z[j] = acc
    for a in range(nb):  # exactly at its bound
        ja = bound[a]
        z[ja] = 0.0 if state[ja] < 0.0 else 1.0


@numba.njit(cache=True, nogil=True, inline="always")
def _step_to_first_bound(p, z, state, w):  # pragma: no cover - compiled
    """Step the free variables of ``p`` towards ``z`` up to the first bound one crosses and hold that one there
    (``state``); returns False, changing nothing, when ``z`` is inside the box."""
    alpha = 1.0
    hit = -1
    for j in range(w):
        if state[j] != 0.0:
            continue
        if z[j] < 0.0:
            t = p[j] / (p[j] - z[j])
            if t < alpha:
                alpha, hit = t, j
        elif z[j] > 1.0:
            t = (1.0 - p[j]) / (z[j] - p[j])
            if t < alpha:
                alpha, hit = t, j
    if hit < 0:
        return False
    for j in range(w):
        if state[j] == 0.0:
            p[j] += alpha * (z[j] - p[j])
    if z[hit] < 0.0:
        p[hit] = 0.0
        state[hit] = -1.0
    else:
        p[hit] = 1.0
        state[hit] = 1.0
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _most_wrong_multiplier(lam, bound, state, nb):  # pragma: no cover - compiled
    """Index into ``bound`` of the held variable whose multiplier has the most wrong sign (at 0 it must be
    >= 0, at 1 <= 0; beyond a relative 1e-12), or -1 at the KKT point."""
    worst = 0.0
    aw = -1
    scale = 0.0
    for a in range(nb):
        scale = max(scale, abs(lam[a]))
    for a in range(nb):
        ja = bound[a]
        wrong = -lam[a] if state[ja] < 0.0 else lam[a]
        if wrong > worst and wrong > 1e-12 * scale + 1e-15:
            worst = wrong
            aw = a
    return aw


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def lens_solve(
    xbar,
    k,
    w,
    tt,
    p,
    g,
    warm,
):  # pragma: no cover - compiled
    """Bounded pixel values ``p`` (C, >= w) of one lens of width index ``k`` from its column mean ``xbar`` (C, U),
    through the :class:`TransferTables` ``tt``.

    Returns ``sum_c sum_u (xbar - M p)**2``, the angular residual of one column (the pixel path; the error
    tables, step costs included, are :func:`optics_error_table`'s batched form of the same arithmetic).
    ``g`` (:func:`scratch_size`) is scratch; ``warm`` (C, >= w) the active sets to start from (:func:`box_qp`;
    zeros: the clipped start), overwritten with the final ones.
    """
    C, U = xbar.shape
    m0 = tt.mat_ptr[k]
    h0 = tt.sq_ptr[k]
    total = 0.0
    r0 = w
    for c in range(C):
        # slices indexed by range() variables: no wrap-around checks, so LLVM can vectorise the axpys
        pc = p[c, :w]
        xc_ = xbar[c]
        pc[:] = 0.0
        for u in range(U):  # p += Aᵀ[u] * xbar[u]  (axpy along contiguous rows of Aᵀ)
            x = xc_[u]
            arow = tt.A[m0 + u * w : m0 + (u + 1) * w]
            for j in range(w):
                pc[j] += arow[j] * x
        inside = True
        for j in range(w):
            if not (0.0 <= p[c, j] <= 1.0):
                inside = False
        if not inside:
            pst = g[:w]
            for j in range(w):
                pst[j] = pc[j]
            box_qp(tt.Hinv, h0, w, pst, pc, g[w + U :], np.empty(w, np.int64), warm[c])
        res = g[r0 : r0 + U]
        for u in range(U):
            res[u] = xc_[u]
        for j in range(w):  # r -= Mᵀ[j] * p[j]  (axpy along contiguous rows of Mᵀ)
            pj = pc[j]
            mrow = tt.M[m0 + j * U : m0 + (j + 1) * U]
            for u in range(U):
                res[u] -= mrow[u] * pj
        for u in range(U):
            total += res[u] * res[u]
    return total


class BlockScratch(NamedTuple):
    """:func:`optics_error_table`'s scratch for one block of ``BLOCK`` lens positions ``t``: the column means
    ``X`` (U, BLOCK), the pixels ``P`` (max w, BLOCK), the residuals ``R`` (U, BLOCK), the per-position sums
    ``acc`` (11, BLOCK; rows :data:`SPAT` .. :data:`ARP`), the viewer's weights ``wtu`` (U, BLOCK) and which
    samples anyone sees ``live`` (U,), and the bounded solve's ``pst``, ``pcol``, ``work`` and ``ibound``."""

    X: np.ndarray
    P: np.ndarray
    R: np.ndarray
    acc: np.ndarray
    wtu: np.ndarray
    live: np.ndarray
    pst: np.ndarray
    pcol: np.ndarray
    work: np.ndarray
    ibound: np.ndarray


#: Rows of :attr:`BlockScratch.acc`: the spatial spread, which positions leave the box, the angular residual, the
#: step costs beside a deeper (``DLB``, ``DRB``) and a shallower (``DLP``, ``DRP``) neighbour, and their
#: residuals in progress (``AL`` .. ``ARP``).
SPAT, OUTSIDE, ANG, DLB, DRB, DLP, DRP, AL, AR, ALP, ARP = range(11)


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def optics_error_table(
    xc,
    ref,
    widths,
    tt,
    pe,
    pu,
    xbar,
    p,
    g,
    out,
    weighted,
    spatial_weight,
    wout,
    lout,
    rout,
):  # pragma: no cover
    """Optics-model error of every lens (width index ``k``, start ``s``) into ``out`` (K, n), through the
    :class:`TransferTables` ``tt``.

    ``xc`` (C, U, n) is the centred scanline and ``ref`` (C,) its centring values; ``pe`` its
    :func:`~lenticad.solver.errors.energy_prefix`. Scratch: ``pu`` (C, U, n+1), ``xbar`` (C, U),
    ``p`` (C, max w), ``g`` (:func:`scratch_size`). With ``weighted`` also ``wout`` (K, n) =
    ``2a * spatial + 2(1 - a) * angular`` (``a = 0.5`` is the plain error). With spill tables ``lout`` /
    ``rout`` (2K, n) receive what the lens's error grows by when its left / right neighbour has another
    width or is the print's edge (:func:`lens_solve`; zero for bare pixels): rows ``k`` beside a deeper (wider)
    neighbour, the spill's backlight and the crossing losses (:attr:`TransferTables.sp_l`); rows ``K + k``
    beside a shallower (narrower) one, the spill's backlight only (its black hangs above the lens's pixels);
    at the print's edge (``[k, 0]``, ``[k, n - w]``, both rows: a clear margin) the backlight only.

    With a viewer (``tt.viewer``) every sample ``u`` of a lens counts by :func:`sample_weight` (how much of
    the path sees the lens in that direction, ``tt.view_wt``): its spatial spread, its angular residual
    and the backlight at steps alike; without one every sample counts 1.

    Positions are taken ``BLOCK`` at a time: the column means ``X`` (U, block), pixels ``P = A X``
    (w, block) and residuals ``R = X - M P`` (U, block) are small matrix products whose innermost loop
    runs along the block (contiguous, vectorised), and all three stay in the L1 cache.
    """
    C, U, n = xc.shape
    max_w = p.shape[1]
    warm = np.zeros((C, max_w))
    blk = BlockScratch(
        np.empty((U, BLOCK)),
        np.empty((max_w, BLOCK)),
        np.empty((U, BLOCK)),
        np.empty((11, BLOCK)),
        np.ones((U, BLOCK)),  # the viewer's weight of each sample and position
        np.ones(U, dtype=np.bool_),  # whether any lens of the block is seen in sample u
        np.empty(max_w),
        np.empty(max_w),
        np.empty(max_w * max_w + 6 * max_w),
        np.empty(max_w, np.int64),
    )
    K = widths.shape[0]
    viewer = tt.viewer[0] != 0.0
    vwt = tt.view_wt
    if viewer and tt.view_wt.shape[0] != U * (2 * n + 1):  # a viewing of another print width: its table here
        vwt = view_weight_table(tt.viewer, U, n)
    column_prefix(xc, pu)
    peu = np.zeros((U if viewer else 0, n + 1))  # energy prefix of each sample's row (weighted spread)
    if viewer:
        _sample_energy_prefix(xc, peu)
    ends = np.zeros(2)  # a block's step costs of the lenses at the print's ends: (left, right)
    for k in range(widths.shape[0]):
        w = widths[k]
        for s in range(n):
            out[k, s] = np.inf
            if weighted:
                wout[k, s] = np.inf
            if tt.steps[0]:
                lout[k, s] = 0.0
                rout[k, s] = 0.0
                lout[K + k, s] = 0.0
                rout[K + k, s] = 0.0
        if w > n:
            continue
        warm[:, :] = 0.0
        m = n - w + 1
        for s0 in range(0, m, BLOCK):
            nb = min(BLOCK, m - s0)
            _block_spread(viewer, vwt, peu, pe, blk, s0, nb, w)
            # the print's ends (the lens at s = 0, the lens ending at n) border a clear margin: the spilled
            # light shows the backlight there, but no deeper neighbour absorbs anything
            tl = 0 if s0 == 0 else -1
            tr = n - w - s0 if n - w - s0 < nb else -1
            ends[0] = 0.0
            ends[1] = 0.0
            for c in range(C):
                _block_residuals(pu[c], ref[c], tt, k, w, s0, nb, viewer, blk, warm[c])
                if tt.steps[0]:
                    _block_step_costs(tt, k, nb, tl, tr, blk, ends)
            _write_block(
                out, wout, lout, rout, k, K, w, U, s0, nb, tl, tr, blk, ends, tt.steps[0] != 0, weighted, spatial_weight
            )


@numba.njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")
def _sample_energy_prefix(xc, peu):  # pragma: no cover - compiled
    """``peu`` (U, n+1) receives the energy prefix of each angular sample's row of ``xc`` (C, U, n), summed over
    channels (``peu[:, 0]`` stays as it is: zero)."""
    C, U, n = xc.shape
    energy = np.zeros(n)
    for u in range(U):
        energy[:] = 0.0
        for c in range(C):  # vectorised along the row
            line = xc[c, u]
            for col in range(n):
                energy[col] += line[col] * line[col]
        run = 0.0
        pu_row = peu[u]
        for col in range(n):
            run += energy[col]
            pu_row[col + 1] = run


@numba.njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")
def _block_spread(viewer, vwt, peu, pe, blk, s0, nb, w):  # pragma: no cover - compiled
    """Start a block of lenses of width ``w`` at ``s0 .. s0+nb-1``: the viewer's weights ``blk.wtu`` and
    ``blk.live`` (with a viewer), the energy term of the spatial spread into ``acc[SPAT]`` and the other sums
    zeroed."""
    acc = blk.acc
    spat = acc[SPAT]
    if viewer:
        U = blk.wtu.shape[0]
        H = peu.shape[1] * 2 - 1
        for u in range(U):
            wu = blk.wtu[u]
            src = vwt[u * H + 2 * s0 + w : u * H + 2 * (s0 + nb) + w : 2]
            seen = 0.0
            for t in range(nb):
                wu[t] = src[t]
                seen += src[t]
            blk.live[u] = seen > 0.0
        for t in range(nb):
            spat[t] = 0.0
        for u in range(U):
            hi = peu[u, s0 + w : s0 + w + nb]
            lo = peu[u, s0 : s0 + nb]
            wu = blk.wtu[u]
            for t in range(nb):
                spat[t] += wu[t] * (hi[t] - lo[t])
    else:
        hi = pe[s0 + w : s0 + w + nb]  # slices indexed by range() variables: contiguous, vectorised
        lo = pe[s0 : s0 + nb]
        for t in range(nb):
            spat[t] = hi[t] - lo[t]
    for row in (ANG, DLB, DRB, DLP, DRP):
        a = acc[row]
        for t in range(nb):
            a[t] = 0.0


@numba.njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")
def _block_residuals(puc, rc, tt, k, w, s0, nb, viewer, blk, warm):  # pragma: no cover - compiled
    """One channel of a block: the column means ``X`` of the lenses from the channel's column prefix ``puc``
    (U, n+1) and centring value ``rc`` (their spread taken from ``acc[SPAT]``), the pixels ``P = A X`` (the
    bounded solve where they leave the box, from the active sets ``warm``), the residuals ``R = X - M P`` and
    their weighted squares added to ``acc[ANG]``."""
    U = blk.X.shape[0]
    X, P, R, wtu = blk.X, blk.P, blk.R, blk.wtu
    spat, outside, ang = blk.acc[SPAT], blk.acc[OUTSIDE], blk.acc[ANG]
    inv_w = 1.0 / w
    m0 = tt.mat_ptr[k]
    for u in range(U):  # X[u] = column means of the lenses at s0 .. s0+nb-1
        hi = puc[u, s0 + w : s0 + w + nb]
        lo = puc[u, s0 : s0 + nb]
        xu = X[u, :nb]
        if viewer:
            wu = wtu[u]
            for t in range(nb):
                S = hi[t] - lo[t]
                spat[t] -= wu[t] * S * S * inv_w
                xu[t] = S * inv_w + rc
        else:
            for t in range(nb):
                S = hi[t] - lo[t]
                spat[t] -= S * S * inv_w
                xu[t] = S * inv_w + rc
    for j in range(w):  # P[j] = sum_u A[j, u] X[u]
        pj = P[j, :nb]
        for t in range(nb):
            pj[t] = 0.0
        for u in range(U):
            av = tt.A[m0 + u * w + j]
            xu = X[u, :nb]
            for t in range(nb):
                pj[t] += av * xu[t]
    for t in range(nb):
        outside[t] = 0.0
    for j in range(w):  # which positions leave the box (vectorised along the block)
        pj = P[j, :nb]
        for t in range(nb):
            v = pj[t]
            outside[t] += 0.0 if (v >= 0.0 and v <= 1.0) else 1.0
    for t in range(nb):
        if outside[t] != 0.0:  # the exact bounded solve for this position (NaN counts as outside)
            for j in range(w):
                blk.pst[j] = P[j, t]
            box_qp(tt.Hinv, tt.sq_ptr[k], w, blk.pst, blk.pcol, blk.work, blk.ibound, warm)
            for j in range(w):
                P[j, t] = blk.pcol[j]
    for u in range(U):  # R[u] = X[u] - sum_j M[u, j] P[j]
        ru = R[u, :nb]
        if not blk.live[u]:  # nobody on the path sees these lenses in this direction: it costs nothing
            for t in range(nb):
                ru[t] = 0.0
            continue
        xu = X[u, :nb]
        for t in range(nb):
            ru[t] = xu[t]
        for j in range(w):
            mv = tt.M[m0 + j * U + u]
            if mv != 0.0:  # most of a lens's light comes from a few pixels per direction
                pj = P[j, :nb]
                for t in range(nb):
                    ru[t] -= mv * pj[t]
        if viewer:
            wu = wtu[u]
            for t in range(nb):
                ang[t] += wu[t] * ru[t] * ru[t]
        else:
            for t in range(nb):
                ang[t] += ru[t] * ru[t]


@numba.njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")
def _block_step_costs(tt, k, nb, tl, tr, blk, ends):  # pragma: no cover - compiled
    """One channel's step costs of a block (after :func:`_block_residuals`): what each lens's squared residual
    grows by beside a deeper neighbour (``acc[DLB]``, ``acc[DRB]``: its spill and crossing losses) and a
    shallower one (``acc[DLP]``, ``acc[DRP]``: the backlight only); the lenses at the print's ends (block
    positions ``tl`` / ``tr``, -1 where none) add theirs to ``ends`` (2,)."""
    R, P, wtu, acc = blk.R, blk.P, blk.wtu, blk.acc
    al, ar, alp, arp = acc[AL], acc[AR], acc[ALP], acc[ARP]
    dlb, drb, dlp, drp = acc[DLB], acc[DRB], acc[DLP], acc[DRP]
    dle = ends[0]
    dre = ends[1]
    e = tt.sp_ptr[k]
    end = tt.sp_ptr[k + 1]
    while e < end:
        u = tt.sp_u[e]
        ru = R[u, :nb]
        for t in range(nb):
            al[t] = ru[t]
            ar[t] = ru[t]
            alp[t] = ru[t]
            arp[t] = ru[t]
        ale = ru[tl] if tl >= 0 else 0.0
        are = ru[tr] if tr >= 0 else 0.0
        while e < end and tt.sp_u[e] == u:
            pj = P[tt.sp_j[e], :nb]
            lv = tt.sp_l[e]
            rv = tt.sp_r[e]
            lb = tt.sp_lb[e]
            rb = tt.sp_rb[e]
            for t in range(nb):
                al[t] += lv * pj[t] - lb
                ar[t] += rv * pj[t] - rb
                alp[t] += lb * (pj[t] - 1.0)
                arp[t] += rb * (pj[t] - 1.0)
            if tl >= 0:
                ale += lb * (pj[tl] - 1.0)
            if tr >= 0:
                are += rb * (pj[tr] - 1.0)
            e += 1
        wts = wtu[u, :nb]
        for t in range(nb):
            r2 = ru[t] * ru[t]
            dlb[t] += wts[t] * (al[t] * al[t] - r2)
            drb[t] += wts[t] * (ar[t] * ar[t] - r2)
            dlp[t] += wts[t] * (alp[t] * alp[t] - r2)
            drp[t] += wts[t] * (arp[t] * arp[t] - r2)
        if tl >= 0:
            dle += wts[tl] * (ale * ale - ru[tl] * ru[tl])
        if tr >= 0:
            dre += wts[tr] * (are * are - ru[tr] * ru[tr])
    ends[0] = dle
    ends[1] = dre


@numba.njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")
def _write_block(
    out, wout, lout, rout, k, K, w, U, s0, nb, tl, tr, blk, ends, steps, weighted, spatial_weight
):  # pragma: no cover - compiled
    """A block's errors into the tables (see :func:`optics_error_table`): ``out`` (and ``wout`` with
    ``weighted``) from its spread and residual, with ``steps`` the step costs ``lout`` / ``rout``."""
    acc = blk.acc
    spat, ang = acc[SPAT], acc[ANG]
    dlb, drb, dlp, drp = acc[DLB], acc[DRB], acc[DLP], acc[DRP]
    dle = ends[0]
    dre = ends[1]
    row_b = out[k, s0 : s0 + nb]
    lout_b = lout[k, s0 : s0 + nb]
    rout_b = rout[k, s0 : s0 + nb]
    loutp_b = lout[K + k, s0 : s0 + nb]
    routp_b = rout[K + k, s0 : s0 + nb]
    wout_b = wout[k, s0 : s0 + nb]
    for t in range(nb):
        spatial = spat[t] if spat[t] > 0.0 and w > 1 else 0.0  # one column has no spatial spread
        angular = w * ang[t] if (w > 1 or U > 1) else 0.0  # one sample, one pixel: shown exactly
        row_b[t] = spatial + angular
        if steps:
            lout_b[t] = w * (dle if t == tl else dlb[t])
            rout_b[t] = w * (dre if t == tr else drb[t])
            loutp_b[t] = w * (dle if t == tl else dlp[t])
            routp_b[t] = w * (dre if t == tr else drp[t])
        if weighted:
            wout_b[t] = 2.0 * spatial_weight * spatial + 2.0 * (1.0 - spatial_weight) * angular


@numba.njit(cache=True, nogil=True, inline="always")
def optics_lens_pixels(
    pu,
    ref,
    start,
    w,
    k,
    tt,
    xbar,
    p,
    g,
    out,
):  # pragma: no cover - compiled
    """Bounded pixel values of the lens ``[start, start+w)`` into ``out[start + j, c]`` (bin order),
    from the column prefix ``pu`` (:func:`column_prefix`) through the :class:`TransferTables` ``tt``: the same
    arithmetic as the error table."""
    C, U = xbar.shape
    inv_w = 1.0 / w
    for c in range(C):
        for u in range(U):
            xbar[c, u] = (pu[c, u, start + w] - pu[c, u, start]) * inv_w + ref[c]
    warm = np.zeros((C, w))
    lens_solve(
        xbar,
        k,
        w,
        tt,
        p,
        g,
        warm,
    )
    for j in range(w):
        for c in range(C):
            out[start + j, c] = p[c, j]
