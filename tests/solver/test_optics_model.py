"""The optics-aware error model: brute force, the pinhole limit, bounded pixels, hard cases, pinhole unchanged."""

from __future__ import annotations

import hashlib
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from lenticad.exceptions import ParameterError
from lenticad.solver import distribute, distribute_scanline
from lenticad.solver.distribution import layout_model_error, regular_layout
from lenticad.solver.optics_model import REGULARISATION, _bin_means, ideal_transfer


def blur_transfer(U: int, w: int, rng, loss: float = 0.1) -> np.ndarray:
    """A blurring, lossy transfer: the ideal lens mixed with random neighbours."""
    M = 0.6 * ideal_transfer(U, w) + 0.4 * rng.random((U, w)) / w
    return M * (1 - loss * rng.random((U, 1)))


def lens_error_reference(L: np.ndarray, M: np.ndarray) -> tuple[float, np.ndarray]:
    """Independent error of one lens: L (U, w_cols, C) through M (U, w), pixels from scipy's bounded
    least squares of the regularised problem; the error is that of these pixels (no regulariser)."""
    U, w = M.shape
    xbar = L.mean(axis=1)  # (U, C)
    lam = REGULARISATION * max(np.trace(M.T @ M) / w, 1e-12)
    B = _bin_means(U, w) if w > 1 else np.full((1, U), 1.0 / U)
    P = np.empty((w, L.shape[2]))
    for c in range(L.shape[2]):
        A = np.vstack([M, np.sqrt(lam) * np.eye(w)])
        b = np.concatenate([xbar[:, c], np.sqrt(lam) * (B @ xbar[:, c])])
        P[:, c] = lsq_linear(A, b, bounds=(0.0, 1.0), method="bvls", tol=1e-14).x  # active set: exact
    seen = M @ P  # (U, C)
    return float(np.sum((L - seen[:, None, :]) ** 2)), P


def tilings(widths, n: int):
    """Every sequence of ``widths`` that sums to ``n`` (brute force over the DP's choices)."""
    for count in range(1, n + 1):
        for combo in itertools.product(widths, repeat=count):
            if sum(combo) == n:
                yield combo


def brute_force(epi: np.ndarray, widths, transfer) -> float:
    U, n, _ = epi.shape
    best = np.inf
    for combo in tilings(widths, n):
        s, total = 0, 0.0
        for w in combo:
            M = np.ones((U, 1)) if w == 1 else transfer[w]
            total += lens_error_reference(epi[:, s : s + w], M)[0]
            s += w
        best = min(best, total)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_dp_equals_brute_force_through_its_own_transfer_matrices(seed):
    rng = np.random.default_rng(seed)
    U, n = 6, 7
    epi = rng.random((U, n, 2))
    widths = (1, 2, 3)
    transfer = {w: blur_transfer(U, w, rng) for w in (2, 3)}
    res = distribute_scanline(epi, widths, error_model="optics", transfer=transfer)
    assert res.error == pytest.approx(brute_force(epi, widths, transfer), rel=1e-7, abs=1e-10)


def test_aligned_perfect_lens_equals_the_pinhole_model():
    rng = np.random.default_rng(3)
    grid = rng.random((12, 5, 50, 3))  # U = 12: every width below divides it
    widths = (1, 2, 3, 4, 6, 12)
    a = distribute(grid, widths, progress=False)
    b = distribute(grid, widths, progress=False, error_model="optics")  # no transfer: perfect lenses
    assert np.array_equal(a.widths, b.widths)
    assert np.allclose(a.row_error, b.row_error, rtol=1e-12, atol=1e-12)
    assert np.allclose(a.pixels, b.pixels, rtol=0, atol=1e-12)
    aligned = [w for w in a.regular_error if 12 % w == 0]  # the paper's 5, 10 and 20 px baselines straddle
    assert aligned and all(a.regular_error[w] == pytest.approx(b.regular_error[w], rel=1e-12) for w in aligned)


def test_fractional_bins_differ_from_the_pinhole_model_by_a_bounded_amount():
    """U = 15 and w = 2: the middle sample straddles both bins. The pinhole model charges it by its
    overlap with each bin mean; the optics model lets the viewer see the blend of both pixels and solves
    the pixels for that, so its error is never larger here and differs by a few percent."""
    rng = np.random.default_rng(5)
    grid = rng.random((15, 4, 60, 3))
    for w in (2, 4):
        pin = regular_layout(grid, w).error
        opt = regular_layout(grid, w, error_model="optics").error
        assert opt <= pin
        assert (pin - opt) / pin < 0.05


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.5))
def test_pixels_stay_printable_and_the_dp_cost_is_their_error(seed, loss):
    rng = np.random.default_rng(seed)
    U = 5
    grid = np.clip(rng.normal(0.5, 0.45, (U, 2, 13, 3)), 0, 1)
    transfer = {w: blur_transfer(U, w, rng, loss) for w in (2, 3, 5)}
    lay = distribute(grid, (1, 2, 3, 5), progress=False, error_model="optics", transfer=transfer)
    assert np.all(lay.pixels >= 0.0) and np.all(lay.pixels <= 1.0)
    # the reported error, recomputed from the layout's printed pixels (bin order) through M
    total = 0.0
    for r in range(lay.rows):
        s = 0
        for w in lay.scanline_widths(r):
            M = np.ones((U, 1)) if w == 1 else transfer[int(w)]
            seen = M @ lay.pixels[r, s : s + w]  # (U, C)
            total += float(np.sum((grid[:, r, s : s + w] - seen[:, None, :]) ** 2))
            s += w
    assert total == pytest.approx(lay.error, rel=1e-9, abs=1e-12)


@pytest.mark.smoke
def test_bounded_pixels_are_scipy_bounded_least_squares():
    rng = np.random.default_rng(11)
    U, w = 8, 4
    M = blur_transfer(U, w, rng, loss=0.4)  # lossy: bright content needs pixels above 1
    L = np.clip(rng.normal(0.8, 0.3, (U, w, 1)), 0, 1)
    lay = regular_layout(L[:, None], w, error_model="optics", transfer={w: M})
    err, P = lens_error_reference(L, M)
    assert np.allclose(lay.pixels[0, :w, 0], P[:, 0], atol=1e-7)
    assert lay.error == pytest.approx(err, rel=1e-8)
    assert np.any(lay.pixels == 1.0)  # the bound is active


def test_layout_model_error_scores_a_layout_under_the_other_model():
    rng = np.random.default_rng(2)
    grid = rng.random((10, 3, 40, 3))
    transfer = {w: blur_transfer(10, w, rng) for w in (2, 5, 10, 20)}
    opt = distribute(grid, (1, 2, 5), progress=False, error_model="optics", transfer=transfer)
    pin = distribute(grid, (1, 2, 5), progress=False)
    # the pinhole score of the pinhole layout is its own error; the optics layout is worse there, better here
    assert layout_model_error(grid, pin)[0] == pytest.approx(pin.error, rel=1e-12)
    assert layout_model_error(grid, opt)[0] >= pin.error - 1e-9
    pin_in_optics, regular = layout_model_error(grid, pin, error_model="optics", transfer=transfer)
    assert pin_in_optics >= opt.error - 1e-9
    assert all(regular[w] == pytest.approx(opt.regular_error[w], rel=1e-12) for w in regular)


# --- hard cases ---------------------------------------------------------------------------------------


def test_constant_field_is_reproduced_exactly_by_perfect_lenses_and_finitely_by_lossy_ones():
    grid = np.full((6, 3, 30, 3), 0.37)
    lay = distribute(grid, (1, 2, 3, 6), progress=False, error_model="optics")
    assert lay.error < 1e-20 and np.allclose(lay.pixels, 0.37, atol=1e-13)
    rng = np.random.default_rng(0)
    transfer = {w: blur_transfer(6, w, rng, loss=0.3) for w in (2, 3, 6)}
    lossy = distribute(grid, (1, 2, 3, 6), progress=False, error_model="optics", transfer=transfer)
    assert np.isfinite(lossy.error) and np.all((lossy.pixels >= 0) & (lossy.pixels <= 1))


def test_nearly_dependent_columns_stay_stable():
    """Two views landing almost identically: the regularised solve stays finite, bounded, deterministic."""
    rng = np.random.default_rng(4)
    U, w = 8, 4
    M = ideal_transfer(U, w)
    M[:, 2] = M[:, 1] * (1 + 1e-12)
    M[:, 1] *= 1 - 1e-12
    grid = rng.random((U, 3, 24, 3))
    runs = [distribute(grid, (1, 4), progress=False, error_model="optics", transfer={4: M}) for _ in range(2)]
    assert np.array_equal(runs[0].pixels, runs[1].pixels) and runs[0].error == runs[1].error
    assert np.all(np.isfinite(runs[0].pixels)) and np.all((runs[0].pixels >= 0) & (runs[0].pixels <= 1))


def test_float32_input_matches_float64():
    rng = np.random.default_rng(8)
    grid = rng.random((9, 3, 36, 3))
    transfer = {w: blur_transfer(9, w, rng) for w in (3, 9, 2, 5, 10, 20)}
    a = distribute(grid, (1, 3, 9), progress=False, error_model="optics", transfer=transfer)
    b = distribute(grid.astype(np.float32), (1, 3, 9), progress=False, error_model="optics", transfer=transfer)
    assert np.array_equal(a.widths, b.widths)
    assert b.error == pytest.approx(a.error, rel=1e-5)


def test_one_view():
    grid = np.random.default_rng(1).random((1, 2, 10, 3))
    lay = distribute(grid, (1, 2), progress=False, error_model="optics")
    assert np.isfinite(lay.error) and lay.error >= 0


def test_bad_transfer_and_model_are_refused():
    grid = np.random.default_rng(1).random((4, 2, 10, 1))
    with pytest.raises(ParameterError, match="error_model"):
        distribute(grid, (1, 2), progress=False, error_model="lens")
    with pytest.raises(ParameterError, match="transfer"):
        distribute(grid, (1, 2), progress=False, transfer={2: np.ones((4, 2))})
    with pytest.raises(ParameterError, match="transfer"):
        distribute(grid, (1, 2), progress=False, error_model="optics", transfer={2: np.full((4, 2), np.nan)})
    with pytest.raises(ParameterError, match="transfer"):
        distribute(grid, (1, 2), progress=False, error_model="optics", transfer={2: np.ones((3, 2))})


@pytest.mark.slow
def test_pinhole_outputs_are_unchanged_bit_for_bit():
    """Hashes recorded with the solver before the optics model existed (commit 482f0b5)."""
    expected = [
        "28b0aec3008e2681bcc7e3cb9daa230a8234f58774de6d7b3cd0f20211518ef2",
        "64cb279963fd2f0d1d5027d5c3476becf31a3e72f6a9d65152cd368ae5afb1dd",
    ]
    for (seed, kw), want in zip(((0, {}), (1, {"weight": 0.3, "window": 1})), expected, strict=True):
        g = np.random.default_rng(seed).random((7, 6, 40, 3))
        lay = distribute(g, (1, 2, 3, 5, 7), progress=False, error_model="pinhole", **kw)
        h = hashlib.sha256()
        for a in (lay.widths, lay.row_offsets, lay.pixels, lay.row_error, lay.row_objective):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr(sorted(lay.regular_error.items())).encode())
        assert h.hexdigest() == want


def spill_transfer(U: int, w: int, rng):
    """A LensTransfer whose light reaches the right neighbour in sample 0 and the left one in sample U-1."""
    from lenticad.solver.landing import LensTransfer

    own = blur_transfer(U, w, rng, loss=0.05)
    left, right = np.zeros((U, w)), np.zeros((U, w))
    left[U - 1] = 0.3 * rng.random(w) / w
    right[0] = 0.3 * rng.random(w) / w
    return LensTransfer(own + left + right, left, right)


def viewer_weights_reference(view, U: int, start: int, w: int) -> np.ndarray:
    """Independent of the solver: the share of a viewer's path (``view`` a Viewing) that sees the lens over
    columns [start, start+w) in each angular sample (viewers past the field count on none), times U."""
    x_lens = -view.columns * view.pitch_mm / 2 + (start + w / 2) * view.pitch_mm
    xv = np.linspace(*view.path_mm, 200001)  # the path, densely
    theta = np.degrees(np.arctan2(xv - x_lens, view.distance_mm))
    u = np.floor((theta + view.fov_deg / 2) / view.fov_deg * U).astype(int)
    return U * np.bincount(u[(u >= 0) & (u < U)], minlength=U) / len(xv)


def tiling_error_with_steps(epi, combo, transfer, view=None) -> float:
    """Independent error of one tiling: each lens's bounded pixels (scipy) through its periodic transfer, and
    where a neighbour has another width (or is the print's edge) the light that reaches it is the backlight.
    With ``view`` (a Viewing) every sample counts by the viewer's share of it (viewer_weights_reference)."""
    U = epi.shape[0]
    total, s = 0.0, 0
    for i, w in enumerate(combo):
        L = epi[:, s : s + w]
        wt = np.ones(U) if view is None else viewer_weights_reference(view, U, s, w)
        if w == 1:
            _, P = lens_error_reference(L, np.ones((U, 1)))
            seen = np.ones((U, 1)) @ P
        else:
            t = transfer[w]
            _, P = lens_error_reference(L, t.periodic)
            seen = t.periodic @ P  # (U, C)
            if i == 0 or combo[i - 1] != w:
                seen = seen - t.left @ P + t.left.sum(axis=1, keepdims=True)
            if i == len(combo) - 1 or combo[i + 1] != w:
                seen = seen - t.right @ P + t.right.sum(axis=1, keepdims=True)
        total += float(np.sum(wt[:, None, None] * (L - seen[:, None, :]) ** 2))
        s += w
    return total


def small_spill_case(seed: int):
    """A 6-sample, 7-column, 2-channel EPI, widths 1-3, and spilling transfers for 2 and 3 (rng ``seed``)."""
    rng = np.random.default_rng(seed)
    U, n = 6, 7
    epi = rng.random((U, n, 2))
    return epi, (1, 2, 3), {w: spill_transfer(U, w, rng) for w in (2, 3)}


@pytest.mark.parametrize("seed", range(3))
def test_step_aware_dp_equals_brute_force_with_the_backlight_at_steps(seed):
    epi, widths, transfer = small_spill_case(100 + seed)
    best = min(tiling_error_with_steps(epi, combo, transfer) for combo in tilings(widths, epi.shape[1]))
    res = distribute_scanline(epi, widths, error_model="optics", transfer=transfer)
    assert res.error == pytest.approx(best, rel=1e-7, abs=1e-10)
    assert res.error == pytest.approx(
        tiling_error_with_steps(epi, tuple(int(w) for w in res.widths), transfer), rel=1e-7, abs=1e-10
    )


def test_regular_and_layout_errors_charge_the_same_steps():
    rng = np.random.default_rng(7)
    U = 6
    grid = rng.random((U, 2, 11, 3))
    transfer = {w: spill_transfer(U, w, rng) for w in (2, 3, 5, 10)}
    lay = distribute(grid, (1, 2, 3), progress=False, error_model="optics", transfer=transfer)
    for w in (2, 3):
        reg = regular_layout(grid, w, error_model="optics", transfer=transfer)
        expect = sum(
            tiling_error_with_steps(grid[:, r], tuple([w] * (11 // w) + [1] * (11 % w)), transfer) for r in range(2)
        )
        assert reg.error == pytest.approx(expect, rel=1e-7)
        assert lay.regular_error[w] == pytest.approx(expect, rel=1e-7)
    again = layout_model_error(grid, lay, error_model="optics", transfer=transfer)[0]
    assert again == pytest.approx(lay.error, rel=1e-9)


def test_viewer_weights_cover_the_path_and_switch_off_unseen_steps():
    from lenticad.solver.optics_model import Viewing, sample_weight

    U = 9
    view = Viewing(600.0, (-120.0, 120.0), 200, 0.5, 30.0).as_array()
    half_mm = 600.0 * math.tan(math.radians(15.0))  # the path seen inside a lens's field: x +- half_mm
    for x in (-50.0, 0.0, 37.0, 50.0):  # a viewer inside the field counts on one sample, one past it on none
        inside = min(120.0, x + half_mm) - max(-120.0, x - half_mm)
        assert sum(sample_weight(view, U, u, x) for u in range(U)) == pytest.approx(U * inside / 240.0, rel=1e-12)
    assert sum(sample_weight(view, U, u, 0.0) for u in range(U)) == pytest.approx(U, rel=1e-12)
    assert all(sample_weight(view, U, u, 300.0) == 0.0 for u in range(U))  # the whole path past the field
    assert sample_weight(np.zeros(7), U, 0, 0.0) == 1.0
    # a viewer far away straight ahead sees every lens at its middle samples only: nobody sees a width
    # step's backlight (U even: the spill lands in the edge samples), so charging steps changes nothing
    rng = np.random.default_rng(12)
    U = 6
    grid = rng.random((U, 2, 15, 3))
    transfer = {w: spill_transfer(U, w, rng) for w in (2, 3, 5, 10)}
    far = Viewing(1e6, (-1.0, 1.0), 15, 0.5, 30.0)
    a = distribute(grid, (1, 2, 3), progress=False, error_model="optics", transfer=transfer, viewing=far)
    b = distribute(
        grid,
        (1, 2, 3),
        progress=False,
        error_model="optics",
        transfer={w: t.periodic for w, t in transfer.items()},
        viewing=far,
    )
    assert np.array_equal(a.widths, b.widths) and a.error == pytest.approx(b.error, rel=1e-12)
    assert a.viewing == {"distance_mm": 1e6, "path_mm": [-1.0, 1.0]}
    b = distribute(
        grid, (1, 2, 3), progress=False, error_model="optics", transfer={w: t.periodic for w, t in transfer.items()}
    )
    assert b.viewing == {"every_direction": True}
    near = distribute(
        grid,
        (1, 2, 3),
        progress=False,
        error_model="optics",
        transfer=transfer,
        viewing=Viewing(100.0, (-200.0, 200.0), 15, 0.5, 30.0),
    )
    near_no_steps = distribute(
        grid,
        (1, 2, 3),
        progress=False,
        error_model="optics",
        transfer={w: t.periodic for w, t in transfer.items()},
        viewing=Viewing(100.0, (-200.0, 200.0), 15, 0.5, 30.0),
    )
    assert near.error > near_no_steps.error  # steps seen from steep angles cost backlight


@settings(max_examples=60, deadline=None)
@given(
    w=st.integers(1, 12),
    seed=st.integers(0, 2**31 - 1),
    spread=st.floats(0.5, 3.0),
    warm_kind=st.sampled_from(["none", "random", "all_low", "all_high"]),
)
def test_box_qp_finds_the_kkt_point_from_any_warm_start(w, seed, spread, warm_kind):
    # the bounded pixel solve through H⁻¹ (bound-set Schur complements): feasible, KKT to rounding, the
    # same answer from every starting bound set, and scipy's bounded least squares
    from lenticad.solver.optics_model import box_qp

    rng = np.random.default_rng(seed)
    U = 3 * w + 1
    M = blur_transfer(U, w, rng)
    lam = REGULARISATION * np.trace(M.T @ M) / w
    H = M.T @ M + lam * np.eye(w)
    xbar = 0.5 + spread * (rng.random(U) - 0.5)  # beyond [0, 1]: bounds active
    g = M.T @ xbar
    Hinv = np.linalg.inv(H)
    Hinv = 0.5 * (Hinv + Hinv.T)
    pstar = Hinv @ g
    warm = {
        "none": np.zeros(w),
        "random": rng.integers(-1, 2, w).astype(float),
        "all_low": -np.ones(w),
        "all_high": np.ones(w),
    }[warm_kind]
    results = []
    for start in (np.zeros(w), warm.copy()):  # the clipped start, then the warm bound set
        p = np.empty(w)
        box_qp(Hinv.ravel(), 0, w, pstar, p, np.empty(w * w + 6 * w), np.empty(w, np.int64), start)
        assert np.all((p >= 0) & (p <= 1))
        grad = H @ p - g
        scale = np.abs(g).max() + 1.0
        free = (p > 0) & (p < 1)
        assert np.all(np.abs(grad[free]) <= 1e-9 * scale)
        assert np.all(grad[p == 0] >= -1e-9 * scale) and np.all(grad[p == 1] <= 1e-9 * scale)
        results.append(p)
    assert np.allclose(results[0], results[1], atol=1e-10)
    # scipy's active-set solver (bvls) is exact to rounding; its default (trf) stops at ~1e-6 on some cases
    A, b = np.vstack([M, np.sqrt(lam) * np.eye(w)]), np.concatenate([xbar, np.zeros(w)])
    ref = lsq_linear(A, b, bounds=(0, 1), method="bvls", tol=1e-14)
    assert np.allclose(results[0], ref.x, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_viewer_weighted_dp_equals_brute_force_as_the_viewer_sees_it(seed):
    # with a viewer every sample of a lens counts by the share of the path that sees it: spread, angular
    # residual and backlight at steps alike; the DP is still exactly optimal for that error
    from lenticad.solver.optics_model import Viewing

    epi, widths, transfer = small_spill_case(300 + seed)
    n = epi.shape[1]
    view = Viewing(60.0, (-30.0 + 10 * seed, 25.0), n, 2.0, 30.0)  # close: each lens sees other directions
    res = distribute(epi[:, None], widths, progress=False, error_model="optics", transfer=transfer, viewing=view)
    best = min(tiling_error_with_steps(epi, combo, transfer, view) for combo in tilings(widths, n))
    got = tuple(int(w) for w in res.widths)
    assert res.error == pytest.approx(best, rel=2e-4)  # the reference samples the path at 2e5 points
    assert res.error == pytest.approx(tiling_error_with_steps(epi, got, transfer, view), rel=2e-4)
    plain = distribute(epi[:, None], widths, progress=False, error_model="optics", transfer=transfer)
    assert plain.error != pytest.approx(res.error, rel=1e-3)  # the weights matter here


def crossing_transfer(U: int, w: int, rng):
    """A spilling LensTransfer that also loses light to a deeper neighbour's black near the field's edges
    (``cross_left``/``cross_right``, as :mod:`lenticad.simulation.crossing` measures); the bare pixel (w = 1) too."""
    from lenticad.solver.landing import LensTransfer

    if w == 1:
        own, left, right = np.ones((U, 1)), np.zeros((U, 1)), np.zeros((U, 1))
    else:
        t = spill_transfer(U, w, rng)
        own, left, right = t.periodic, t.left, t.right
    cl, cr = np.zeros((U, w)), np.zeros((U, w))
    cl[U - 2 :] = 0.2 * rng.random((2, w)) / w
    cr[:2] = 0.2 * rng.random((2, w)) / w
    return LensTransfer(own, left, right, cl, cr)


def tiling_error_with_crossing(epi, combo, transfer) -> float:
    """Independent error of one tiling under the pairwise charge: at every step the light reaching the neighbour
    shows the backlight; beside a wider (deeper) neighbour the lens also loses what that neighbour's black takes
    (``cross_*`` @ p); at the print's edges the backlight only."""
    total, s = 0.0, 0
    for i, w in enumerate(combo):
        L = epi[:, s : s + w]
        t = transfer[w]
        _, P = lens_error_reference(L, t.periodic)
        seen = t.periodic @ P
        if i == 0 or combo[i - 1] != w:
            seen = seen - t.left @ P + t.left.sum(axis=1, keepdims=True)
            if i > 0 and combo[i - 1] > w:
                seen = seen - t.cross_left @ P
        if i == len(combo) - 1 or combo[i + 1] != w:
            seen = seen - t.right @ P + t.right.sum(axis=1, keepdims=True)
            if i < len(combo) - 1 and combo[i + 1] > w:
                seen = seen - t.cross_right @ P
        total += float(np.sum((L - seen[:, None, :]) ** 2))
        s += w
    return total


@pytest.mark.parametrize("seed", range(4))
def test_pairwise_crossing_dp_equals_brute_force(seed):
    """The DP charges each width step by the pair it joins (a deeper neighbour's black only beside a wider lens):
    its optimum and its reported error are the brute force's over every tiling, computed independently."""
    rng = np.random.default_rng(300 + seed)
    U, n = 6, 8
    epi = rng.random((U, n, 2))
    widths = (1, 2, 3)
    transfer = {w: crossing_transfer(U, w, rng) for w in widths}
    errors = {combo: tiling_error_with_crossing(epi, combo, transfer) for combo in tilings(widths, n)}
    res = distribute_scanline(epi, widths, error_model="optics", transfer=transfer)
    chosen = tuple(int(w) for w in res.widths)
    assert res.error == pytest.approx(min(errors.values()), rel=1e-7, abs=1e-10)
    assert res.error == pytest.approx(errors[chosen], rel=1e-7, abs=1e-10)


def test_regular_and_layout_errors_charge_the_same_pairs():
    rng = np.random.default_rng(17)
    U = 6
    grid = rng.random((U, 2, 11, 3))
    transfer = {w: crossing_transfer(U, w, rng) for w in (1, 2, 3, 5, 10)}
    lay = distribute(grid, (1, 2, 3), progress=False, error_model="optics", transfer=transfer)
    for w in (2, 3):
        line = tuple([w] * (11 // w) + [1] * (11 % w))
        expect = sum(tiling_error_with_crossing(grid[:, r], line, transfer) for r in range(2))
        assert regular_layout(grid, w, error_model="optics", transfer=transfer).error == pytest.approx(expect, rel=1e-7)
        assert lay.regular_error[w] == pytest.approx(expect, rel=1e-7)
    layout_rows = [tuple(int(v) for v in lay.scanline_widths(r)) for r in range(2)]
    expect = sum(tiling_error_with_crossing(grid[:, r], layout_rows[r], transfer) for r in range(2))
    assert lay.error == pytest.approx(expect, rel=1e-7)
    assert layout_model_error(grid, lay, error_model="optics", transfer=transfer)[0] == pytest.approx(expect, rel=1e-9)
