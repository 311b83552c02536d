"""``--viewing-zone-mm NEAR-FAR``: the solve for a viewer anywhere in a range of distances (every distance alike),
recorded in layout.json and said in report.md."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import SAMPLES
from helpers import run_cli as run

from lenticad import load_profile
from lenticad.exceptions import ParameterError
from lenticad.layout import Sampling
from lenticad.solver.optics_model import ZONE_DISTANCES, Viewing, view_weight_table, viewing_for


def test_zone_weights_are_the_mean_of_its_distances():
    profile = load_profile()
    s = Sampling(60, 1, 15, 3, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.fov_deg)
    zone = viewing_for(s, profile, None, (-200.0, 200.0), zone_mm=(400.0, 2000.0))
    assert (
        zone.distances_mm()[0] > 400 and zone.distances_mm()[-1] < 2000 and len(zone.distances_mm()) == ZONE_DISTANCES
    )
    singles = [
        view_weight_table(Viewing(d, (-200.0, 200.0), 60, profile.pixel_pitch_mm, profile.fov_deg).as_array(), 15, 60)
        for d in zone.distances_mm()
    ]
    np.testing.assert_allclose(zone.weight_table(15), np.mean(singles, axis=0), rtol=1e-12)
    # a lens's weights sum to U times the share of the zone's viewers inside its field (those past it see a
    # neighbour, not this lens): the near distances' ends of the path are past the centre lens's 30 deg field
    table = zone.weight_table(15).reshape(15, 2 * 60 + 1)
    centre = 60  # a lens at the print's centre
    half = [d * math.tan(math.radians(profile.fov_deg / 2)) for d in zone.distances_mm()]
    inside = np.mean([min(200.0, h) / 200.0 for h in half])
    assert 0.5 < inside < 1.0
    assert table[:, centre].sum() == pytest.approx(15.0 * inside, rel=1e-9)
    # a viewer who sees every lens from past its field: no lens is seen, a clear error rather than a solve
    # that every layout ties
    with pytest.raises(ParameterError, match="outside its 30 deg field"):
        Viewing(300.0, (900.0, 1000.0), 60, profile.pixel_pitch_mm, profile.fov_deg).weight_table(15)
    with pytest.raises(ParameterError, match="`viewing_zone_mm`"):
        viewing_for(s, profile, 600.0, None, zone_mm=(400.0, 2000.0))
    with pytest.raises(ParameterError, match="`viewing_zone_mm`"):
        viewing_for(s, profile, None, None, zone_mm=(2000.0, 400.0))


def test_cli_solves_for_a_zone_and_the_report_says_where_the_scene_is(tmp_path, capsys):
    argv = ["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "z", "--width-mm", "30"]
    code, _, err = run([*argv, "--viewing-zone-mm", "400-2000", "--viewer-path-mm", "-300,300"], capsys)
    assert code == 0, err
    viewing = json.loads((tmp_path / "z" / "layout.json").read_text())["solver"]["viewing"]
    assert viewing["zone_mm"] == [400.0, 2000.0] and viewing["path_mm"] == [-300.0, 300.0]
    gallery = SAMPLES / "scenes" / "gallery.toml"
    code, _, err = run(["simulate", tmp_path / "z" / "layout.json", "--scene", gallery, "-o", tmp_path / "s"], capsys)
    assert code == 0, err
    report = (tmp_path / "s" / "report.md").read_text()
    assert "Solved for a viewing zone 400 .. 2000 mm away" in report and "(inside the zone)" in report
    out = tmp_path / "bad"
    code, _, err = run([*argv[:3], out, "--viewing-zone-mm", "2000-400"], capsys)
    assert code == 2 and "--viewing-zone-mm" in err and not out.exists()
    code, _, err = run([*argv[:3], out, "--viewing-zone-mm", "near-far"], capsys)
    assert code == 2 and "--viewing-zone-mm" in err and not out.exists()
    code, _, err = run([*argv[:3], out, "--viewing-zone-mm", "400-2000", "--error-model", "pinhole"], capsys)
    assert code == 2 and "pinhole" in err and not out.exists()
