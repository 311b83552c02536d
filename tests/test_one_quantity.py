"""One quantity (issue 22, item 6): the error the optics solve reports for a layout is what the simulation
measures for it, seen by the viewer it was solved for through the effects the solve models.

The optics model solves each lens's pixels for the lens as printed (the profile's printed-surface model: the
simulation's ``voxels``), through the lens's ray-traced landing (``lenses``), with the light that a lens sends onto
its neighbour's pixels at a width step or the print's ends showing the backlight (``fov_overflow``), every angular
sample weighted by how much of the viewer's path sees it. The simulation of those effects with ideal colour pixels,
from many positions evenly spread over that path, measures the same thing: the PSNR of the mean squared error over
all views (not the mean of per-view PSNRs) equals the solve's PSNR within the simulation's own sampling of the
path (33 positions here; the solve integrates the path). So a layout that beats a regular lenticular in the solve
beats it in the simulation. What the solve cannot see (the crossing of deeper neighbours' black under the physical
trace) it charges separately (``crossing``, off here: its charge is not an effect of the per-lens model).
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import SAMPLES

from lenticad import load_lightfield, load_profile, optimize
from lenticad.layout import psnr_db
from lenticad.simulation.scene import Scene, validate_scene
from lenticad.simulation.simulator import reference_views, simulate_views
from lenticad.solver.lenses import lens_designs

MODELLED = ("lenses", "voxels", "fov_overflow")
ALL_EFFECTS = ("lenses", "fov_overflow", "gray", "baffles", "rotation", "dispersion", "voxels", "trace")
#: The simulation's sampling of the path (33 positions against the solve's integral over it), measured: the
#: agreement stays within 0.12 dB on these prints; a model difference (the printed surface left out) is 0.3-0.7 dB.
TOLERANCE_DB = 0.15


def _path_psnr(layout, grid, profile, effects, path_mm=(-120.0, 120.0), views=33):
    scene = validate_scene(
        Scene(viewer_distance_mm=600.0, path_mm=path_mm, views=views, appearance="ideal", simulate=effects)
    )
    decisions = [{"effect": e, "on": e in effects, "reason": "test"} for e in ALL_EFFECTS]
    sim = simulate_views(layout, profile, scene, lens_designs(layout, profile), decisions=decisions)
    ref = reference_views(grid, layout, profile, scene, False)
    return psnr_db(float(np.mean((sim.views.astype(np.float64) - ref) ** 2)))


@pytest.mark.parametrize(
    "sample, width_mm, path_mm",
    [
        ("wall_and_discs", 30.0, (-120.0, 120.0)),
        ("layered_planes", 30.0, (-120.0, 120.0)),
        ("wall_and_discs", 100.0, (-60.0, 60.0)),
    ],
)
def test_the_solve_reports_what_the_simulation_measures(sample, width_mm, path_mm):
    """Prints whose viewer stays inside every lens's field of view. Beyond it (a 100 mm print seen from -120..120 mm
    reaches 15.8 deg at its ends) light lands on the next lens's pixels, which the solve takes to be the lens's own
    (periodic): there it flatters a regular print by up to 0.5 dB (README, "One quantity")."""
    lf, profile = load_lightfield(SAMPLES / sample), load_profile()
    viewer = dict(viewer_distance_mm=600.0, viewer_path_mm=path_mm)
    solved, simulated = {}, {}
    for regular in (None, 2, 5):
        layout, grid = optimize(
            lf, profile, width_mm=width_mm, progress=False, crossing=False, regular_px=regular, **viewer
        )
        name = "adaptive" if regular is None else f"regular {regular} px"
        solved[name] = psnr_db(layout.mse(layout.error))
        simulated[name] = _path_psnr(layout, grid, profile, MODELLED, path_mm)
        assert abs(solved[name] - simulated[name]) <= TOLERANCE_DB, (name, solved[name], simulated[name])
    # the same ranking in both: adaptive first
    assert max(solved, key=solved.get) == max(simulated, key=simulated.get) == "adaptive"
    assert sorted(solved, key=solved.get) == sorted(simulated, key=simulated.get)


def test_leaving_out_a_modelled_effect_is_seen():
    """The agreement is not loose: simulating the lenses as designed instead of as printed (no ``voxels``) moves the
    simulation away from the solve by more than the tolerance."""
    lf, profile = load_lightfield(SAMPLES / "wall_and_discs"), load_profile()
    viewer = dict(viewer_distance_mm=600.0, viewer_path_mm=(-120.0, 120.0))  # the simulated path's viewer
    layout, grid = optimize(lf, profile, width_mm=30.0, progress=False, crossing=False, **viewer)
    solved = psnr_db(layout.mse(layout.error))
    assert abs(solved - _path_psnr(layout, grid, profile, MODELLED)) <= TOLERANCE_DB
    assert abs(solved - _path_psnr(layout, grid, profile, ("lenses", "fov_overflow"))) > 2 * TOLERANCE_DB
