"""cli/run: `lenticad run` on a shipped sample: every file the README lists, both error models' tables."""

from __future__ import annotations

import json

from helpers import SAMPLES
from helpers import cli_run as run


def test_run_on_sample(tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, _ = run(["run", SAMPLES / "wall_and_discs", "-o", out], capsys)
    assert code == 0
    for name in ("layout.json", "layout.npz", "psnr.json", "psnr.png", "epi_output.png", "epi_input_vs_output.png"):
        assert (out / name).is_file(), name
    table = json.loads((out / "psnr.json").read_text())
    assert table["adaptive_db"] >= max(table["regular_db"].values())
    # both error models' tables, the solved one (optics, the default) as the top level
    assert table["error_model"] == "optics"
    assert table["optics"] == {"adaptive_db": table["adaptive_db"], "regular_db": table["regular_db"]}
    assert set(table["pinhole"]) == {"adaptive_db", "regular_db"}
    assert set(table["pinhole"]["regular_db"]) == set(table["regular_db"])
    assert json.loads((out / "layout.json").read_text())["solver"]["error_model"] == "optics"
    assert "adaptive" in stdout and "optimised for the optics model" in stdout and "pinhole model" in stdout
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging folder left
