"""cli/simulate: a solved layout simulated, its input found from any folder (or a warning where it is not)."""

from __future__ import annotations

import json

import pytest
from helpers import SAMPLES
from helpers import cli_run as run


@pytest.mark.slow
@pytest.mark.smoke
def test_optimize_then_simulate(tmp_path, capsys):
    code, _, _ = run(
        [
            "optimize",
            SAMPLES / "layered_planes",
            "-o",
            tmp_path / "a",
            "--widths-px",
            "1,2,5,10",
            "--weight",
            "0.5",
            "--window",
            "1",
            "--width-mm",
            "60",
        ],
        capsys,
    )
    assert code == 0
    meta = json.loads((tmp_path / "a" / "layout.json").read_text())
    assert meta["sampling"]["columns"] == 120 and meta["solver"]["candidate_widths_px"] == [1, 2, 5, 10]
    assert meta["solver"]["weight"] == 0.5 and meta["solver"]["window"] == 1
    code, _, _ = run(["simulate", tmp_path / "a" / "layout.json", "-o", tmp_path / "b"], capsys)
    assert code == 0 and (tmp_path / "b" / "psnr.json").is_file()


def test_simulate_finds_the_input_from_any_folder_and_says_when_it_cannot(tmp_path, capsys, monkeypatch):
    import shutil

    views = tmp_path / "shop" / "views"
    shutil.copytree(SAMPLES / "layered_planes", views)
    monkeypatch.chdir(tmp_path / "shop")
    code, _, _ = run(["optimize", "views", "-o", "solve", "--width-mm", "20"], capsys)  # a relative input
    assert code == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    code, _, err = run(["simulate", tmp_path / "shop" / "solve" / "layout.json", "-o", "sim"], capsys)
    assert code == 0 and "warning" not in err
    assert (elsewhere / "sim" / "epi_input_vs_output.png").is_file()  # the input was found, without --scene
    shutil.rmtree(views)
    code, _, err = run(["simulate", tmp_path / "shop" / "solve" / "layout.json", "-o", "sim2"], capsys)
    assert code == 0 and "not found" in err and "--lightfield" in err
    assert not (elsewhere / "sim2" / "epi_input_vs_output.png").exists()
