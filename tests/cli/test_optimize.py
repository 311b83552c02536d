"""cli/optimize: the solve a shop asks for: the paper's pinhole solve exactly, and the default viewing zone."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import SAMPLES
from helpers import cli_run as run


def test_pinhole_error_model_is_the_papers_solve(tmp_path, capsys):
    """`--error-model pinhole` writes exactly what the paper's solver gives for the same grid."""
    from lenticad import load_lightfield, load_profile
    from lenticad.layout import load_layout
    from lenticad.pipeline import prepare
    from lenticad.solver import distribute

    code, _, _ = run(
        ["optimize", SAMPLES / "layered_planes", "-o", tmp_path / "p", "--width-mm", "40", "--error-model", "pinhole"],
        capsys,
    )
    assert code == 0
    lay = load_layout(tmp_path / "p")
    problem = prepare(load_lightfield(SAMPLES / "layered_planes"), load_profile(), width_mm=40.0)
    ref = distribute(problem.grid, problem.widths, progress=False)
    assert lay.error_model == "pinhole" and np.array_equal(lay.widths, ref.widths)
    assert np.array_equal(lay.pixels, ref.pixels) and np.array_equal(lay.row_error, ref.row_error)
    code, _, err = run(["optimize", SAMPLES / "layered_planes", "-o", tmp_path / "q", "--error-model", "lens"], capsys)
    assert code == 2 and "--error-model" in err and not (tmp_path / "q").exists()


def test_the_solve_assumes_the_default_viewing_zone_unless_told(tmp_path, capsys):
    # optimize's default is a wall print's passers-by (a zone of distances and a path) that holds the viewer
    # `simulate --scene` simulates by default; 'inf' counts every direction alike; the layout says which, the
    # console too, and streaming (--block-rows) solves the same way
    from lenticad.layout import load_layout
    from lenticad.simulation.scene import Scene
    from lenticad.solver.optics_model import DEFAULT_VIEWING_ZONE_MM, DEFAULT_ZONE_PATH_MM

    (near, far), (a, b) = DEFAULT_VIEWING_ZONE_MM, DEFAULT_ZONE_PATH_MM
    scene = Scene()
    assert near <= scene.viewer_distance_mm <= far and a <= scene.path_mm[0] < scene.path_mm[1] <= b
    layouts = {}
    for name, extra in (("default", []), ("every", ["--viewer-distance-mm", "inf"]), ("stream", ["--block-rows", "8"])):
        code, _, err = run(
            ["optimize", SAMPLES / "layered_planes", "-o", tmp_path / name, "--width-mm", "30", *extra], capsys
        )
        assert code == 0, err
        layouts[name] = load_layout(tmp_path / name / "layout.json")
        if name == "default":
            assert f"viewer {near:g}..{far:g} mm away, {a:g}..{b:g} mm" in err
        if name == "every":
            assert "every direction alike" in err
    want = {"distance_mm": near, "path_mm": [a, b], "zone_mm": [near, far]}
    assert layouts["default"].viewing == want and layouts["stream"].viewing == want
    assert layouts["every"].viewing == {"every_direction": True}
    assert np.array_equal(layouts["default"].widths, layouts["stream"].widths)
    assert layouts["default"].error == pytest.approx(layouts["stream"].error, rel=1e-12)
    assert layouts["default"].error != pytest.approx(layouts["every"].error, rel=1e-6)  # a different weighting
