"""``optimize --regular-px W``: a regular lenticular whose pixels are solved exactly as the adaptive print's, saved
as an ordinary layout that ``simulate`` and ``export`` take."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import SAMPLES
from helpers import run_cli as run


@pytest.mark.parametrize("error_model", ["optics", "pinhole"])
def test_the_regular_layout_is_the_adaptive_solves_own_baseline(error_model):
    """Its widths are the regular pattern and its error is the baseline the adaptive solve reports for that width
    (the same lenses, viewer and pixel solve), under both error models."""
    from lenticad import load_lightfield, load_profile, optimize

    lf, profile = load_lightfield(SAMPLES / "layered_planes"), load_profile()
    kw = dict(width_mm=40.0, error_model=error_model)
    adaptive, _ = optimize(lf, profile, **kw)
    for w in (2, 5, 10):
        regular, _ = optimize(lf, profile, regular_px=w, **kw)
        n = regular.sampling.columns
        assert regular.regular_px == w and adaptive.regular_px is None
        for r in range(regular.rows):
            assert regular.scanline_widths(r).tolist() == [w] * (n // w) + [1] * (n % w)
        assert regular.error == pytest.approx(adaptive.regular_error[w], rel=1e-9)
        assert regular.error >= adaptive.error  # the adaptive solve could have chosen it
        assert regular.viewing == adaptive.viewing
        assert np.all((regular.pixels >= 0) & (regular.pixels <= 1))


def test_optimize_simulate_and_export_take_a_regular_layout(tmp_path, capsys):
    code, _, _ = run(
        ["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "r", "--regular-px", "5", "--width-mm", "30"], capsys
    )
    assert code == 0
    meta = json.loads((tmp_path / "r" / "layout.json").read_text())
    assert meta["solver"]["regular_px"] == 5 and meta["solver"]["candidate_widths_px"] == [1, 5]
    code, stdout, _ = run(["simulate", tmp_path / "r" / "layout.json", "-o", tmp_path / "s"], capsys)
    assert code == 0 and "regular, 5 px (this layout)" in stdout
    table = json.loads((tmp_path / "s" / "psnr.json").read_text())
    assert table["layout"] == "regular, 5 px (this layout)" and np.isfinite(table["adaptive_db"])
    code, _, _ = run(["export", tmp_path / "r" / "layout.json", "-o", tmp_path / "p", "--no-step"], capsys)
    assert code == 0
    manifest = json.loads((tmp_path / "p" / "manifest.json").read_text())
    assert set(manifest["lenses"]) == {"5"}  # one lens width, as laid out


@pytest.mark.parametrize("value, says", [("0", "whole lens width >= 1"), ("100000", "wider than the print")])
def test_a_bad_regular_width_is_one_line_and_writes_nothing(tmp_path, capsys, value, says):
    out = tmp_path / "r"
    code, _, err = run(["optimize", SAMPLES / "wall_and_discs", "-o", out, "--regular-px", value], capsys)
    assert code == 2 and "--regular-px" in err and says in err and "Traceback" not in err
    assert not out.exists()
