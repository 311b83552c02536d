"""The light a deeper neighbour's black absorbs at a width step (lenticad.simulation.crossing), and the solve that
charges it (optimize(crossing=True), the default)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import SAMPLES

from lenticad import load_lightfield, load_profile, optimize
from lenticad.simulation.crossing import (
    NEIGHBOUR_TRANSMITTANCE,
    cached_crossing_losses,
    crossing_losses,
    typical_black_mm,
)
from lenticad.solver.landing import transfer_matrix
from lenticad.solver.lenses import DesignSpec, design_lens

WIDTHS = (2, 3, 4, 6)
U = 15


@pytest.fixture(scope="module")
def designs():
    p = load_profile()
    spec = lambda w: DesignSpec(p.fov_deg, p.clear_refractive_index, w, "aspheric", "planar")  # noqa: E731
    return p, {w: design_lens(spec(w), w * p.pixel_pitch_mm) for w in WIDTHS}


@pytest.mark.smoke
def test_losses_are_physical_and_mirror_symmetric(designs):
    profile, ds = designs
    black = typical_black_mm(profile)
    assert 0 < black <= profile.black_max_thickness_mm
    losses = crossing_losses(ds, profile, U, black)
    for w in WIDTHS:
        left, right = losses[w]
        own = transfer_matrix(ds[w], U, profile.clear_refractive_index, 64).periodic
        assert left.shape == right.shape == (U, w)
        # a lens is symmetric: what its left neighbour takes at +theta its right one takes at -theta
        np.testing.assert_allclose(left, right[::-1, ::-1], atol=0.02)
        # absorbed light is at most the light that lands there, and never more than the neighbour's black absorbs
        assert np.all(left >= 0)
        assert np.all(left.sum(axis=1) <= own.sum(axis=1) * (1 - NEIGHBOUR_TRANSMITTANCE) + 0.03)
        # rays towards the left neighbour come from viewers on the right (theta > 0): the left half of the field
        # loses nothing on the left
        assert np.all(left[: U // 2] < 1e-9)
    deepest = max(WIDTHS)
    assert not np.any(losses[deepest][0]) and not np.any(losses[deepest][1])  # no deeper neighbour to cross
    assert losses[2][0].sum() > 0.5  # a shallow lens next to a deeper one loses much of its edge views
    # more black under the neighbour, more light absorbed
    thick = crossing_losses(ds, profile, U, 2 * black)
    assert thick[2][0].sum() > losses[2][0].sum()


def test_losses_are_measured_once_per_machine(designs, tmp_path, monkeypatch):
    """The losses come from the memo or the cache folder after the first measurement, equal to a fresh one, and a
    different neighbour black (or an emptied cache) measures them anew."""
    import importlib

    crossing = importlib.import_module("lenticad.simulation.crossing")
    profile, ds = designs
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(crossing, "_MEMO", {})
    measured = []
    real = crossing.crossing_losses
    monkeypatch.setattr(crossing, "crossing_losses", lambda *a, **k: measured.append(1) or real(*a, **k))
    black = typical_black_mm(profile)
    first = cached_crossing_losses(ds, profile, U, black)
    assert len(measured) == 1 and len(list(tmp_path.glob("crossing-*.npz"))) == 1
    first[2][0][:] = -1.0  # a caller's edit does not reach the cache
    again = cached_crossing_losses(ds, profile, U, black)
    monkeypatch.setattr(crossing, "_MEMO", {})  # a new process: from the folder
    from_disk = cached_crossing_losses(ds, profile, U, black)
    assert len(measured) == 1
    fresh = crossing_losses(ds, profile, U, black)
    for w in WIDTHS:
        for side in (0, 1):
            np.testing.assert_array_equal(again[w][side], fresh[w][side])
            np.testing.assert_array_equal(from_disk[w][side], fresh[w][side])
    cached_crossing_losses(ds, profile, U, 0.5 * black)
    assert len(measured) == 2
    from lenticad.solver.lenses import clear_cache

    clear_cache()
    assert not list(tmp_path.glob("crossing-*.npz"))


def test_the_solve_charges_steps_and_records_it():
    lf, profile = load_lightfield(SAMPLES / "layered_planes"), load_profile()
    charged, _ = optimize(lf, profile, width_mm=40.0, progress=False)
    plain, _ = optimize(lf, profile, width_mm=40.0, progress=False, crossing=False)
    assert charged.crossing_black_mm == pytest.approx(typical_black_mm(profile))
    assert plain.crossing_black_mm is None

    def steps(layout):
        return sum(int(np.count_nonzero(np.diff(layout.scanline_widths(r)))) for r in range(layout.rows))

    assert steps(charged) < steps(plain)  # width steps cost more, so the solve takes fewer
    # the DP stays optimal for what it charges: no regular lenticular does better under the same charges
    assert charged.error <= min(charged.regular_error.values()) * (1 + 1e-9)
    # a regular lenticular that tiles the print exactly has no inner step, and the print's ends border a clear
    # margin (no deeper neighbour there): the same error with and without the charge
    n = plain.sampling.columns
    tiling = [w for w in plain.regular_error if n % w == 0]
    assert tiling
    for w in tiling:
        assert charged.regular_error[w] == pytest.approx(plain.regular_error[w], rel=1e-12)
