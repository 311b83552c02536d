"""simulation/report: report.md says which viewer a layout was solved for and how far a scene's viewer is from it."""

from __future__ import annotations

import dataclasses

from helpers import make_layout

from lenticad.simulation.report import solved_viewer_line
from lenticad.simulation.scene import Scene


def _layout(**fields):
    return dataclasses.replace(make_layout([[2, 2]]), **fields)


def test_a_pinhole_layout_has_no_viewer():
    line = solved_viewer_line(_layout(error_model="pinhole"), Scene(viewer_distance_mm=600.0))
    assert line.startswith("Solved with the pinhole model (no viewer)") and "600 mm away" in line


def test_a_zone_says_whether_the_scenes_viewer_is_inside_it():
    viewing = {"distance_mm": 400.0, "path_mm": [-300.0, 300.0], "zone_mm": [400.0, 2000.0]}
    lay = _layout(error_model="optics", viewing=viewing)
    inside = solved_viewer_line(lay, Scene(viewer_distance_mm=600.0, path_mm=(-120.0, 120.0)))
    assert "viewing zone 400 .. 2000 mm" in inside and "(inside the zone)" in inside and "(0 mm of it outside" in inside
    near = solved_viewer_line(lay, Scene(viewer_distance_mm=300.0, path_mm=(-400.0, 300.0)))
    assert "(nearer than the zone)" in near and "(100 mm of it outside" in near


def test_a_single_viewer_is_named_and_compared():
    viewing = {"distance_mm": 600.0, "path_mm": [-120.0, 120.0]}
    lay = _layout(error_model="optics", viewing=viewing)
    same = solved_viewer_line(lay, Scene(viewer_distance_mm=600.0, path_mm=(-120.0, 120.0)))
    assert same == "Solved for this scene's viewer: 600 mm away, path -120 .. 120 mm."
    far = solved_viewer_line(lay, Scene(viewer_distance_mm=1500.0, path_mm=(-120.0, 120.0)))
    assert "2.50x the solve's distance" in far and "--scene SCENE.toml" in far
