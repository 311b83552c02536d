"""solver/lens_report: the model x image-surface comparison, its table, and the ray diagram PNG."""

from __future__ import annotations

import json

from lenticad.solver.lens_report import comparison, plot_ray_diagram, write_comparison
from lenticad.solver.lenses import DesignSpec, design_lens


def test_the_comparison_covers_every_model_and_surface_against_planar(tmp_path):
    rows = comparison(30.0, 1.47, 5, 2.5)
    from lenticad.solver.lenses import IMAGE_SURFACES, MODELS

    assert {(r["model"], r["image_surface"]) for r in rows} == {(m, s) for m in MODELS for s in IMAGE_SURFACES}
    assert all(r["reduction_vs_planar_percent"] == 0.0 for r in rows if r["image_surface"] == "planar")
    write_comparison(rows, tmp_path, "5 views")
    assert json.loads((tmp_path / "comparison.json").read_text()) == rows
    table = (tmp_path / "comparison.md").read_text()
    assert table.startswith("### 5 views") and table.count("\n| ") == len(rows) + 1


def test_the_ray_diagram_is_a_png(tmp_path):
    d = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric"), 2.5)
    plot_ray_diagram(d, tmp_path / "rays.png", rays_shown=5)
    assert (tmp_path / "rays.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
