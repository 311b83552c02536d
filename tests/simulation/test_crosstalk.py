"""crosstalk.png's numbers against a direct count of rays landing outside their own pixel."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lenticad import load_profile
from lenticad.optics.printed import PrintedSurfaceModel
from lenticad.optics.raytrace import OK
from lenticad.simulation.report import crosstalk_figures
from lenticad.solver.landing import image_graph, lens_surface
from lenticad.solver.lenses import DesignSpec, design_lens, focus_residuals_px, trace_lens


def direct_crosstalk_percent(design, index, rays, printed):
    """Per view: rays of the bundle at the view's centre angle that land (anywhere on the image
    plane) outside the view's pixel, over those inside it; pixels judged by the focus residual."""
    w = design.spec.views
    F = design.spec.fov_deg
    centres = -F / 2 + (np.arange(w) + 0.5) * F / w
    tr = trace_lens(
        lens_surface(design, printed),
        design.image,
        design.half_width_mm,
        index,
        centres,
        rays,
        image_graph=image_graph(design),
    )
    res = focus_residuals_px(tr, design.width_mm, w, np.nan, design.image)[..., 0]
    landed = (tr.status == OK) & np.isfinite(res)
    inside = landed & (np.abs(res) < 0.5)
    return 100.0 * (landed.sum(axis=1) - inside.sum(axis=1)) / np.maximum(inside.sum(axis=1), 1)


@pytest.mark.parametrize("printed", [False, True])
def test_crosstalk_figure_values_match_a_direct_ray_count(tmp_path, printed):
    profile = load_profile()
    model = PrintedSurfaceModel.from_profile(profile) if printed else None
    designs = {w: design_lens(DesignSpec(profile.fov_deg, profile.clear_refractive_index, w), w * 0.5) for w in (4, 10)}
    rays = 400
    # enough angle steps that the table's nearest angle is the view centre itself (F / w on its grid)
    data = crosstalk_figures(designs, [4, 10], profile.clear_refractive_index, rays, tmp_path, model, angle_steps=1201)
    for w, d in designs.items():
        got = np.array(data[str(w)]["crosstalk_percent"])
        want = direct_crosstalk_percent(d, profile.clear_refractive_index, rays, model)
        assert got == pytest.approx(want, abs=0.3, rel=0.02), (w, got, want)
    if printed:  # the printed surface leaks visibly more than the design: a readable figure shows it
        assert max(max(v["crosstalk_percent"]) for v in data.values()) > 0.01
    assert (tmp_path / "crosstalk.png").is_file() and (tmp_path / "viewing_angle.png").is_file()
    json.dumps(data)  # what scene.json stores
