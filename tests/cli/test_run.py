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


def test_run_with_the_colour_profile_writes_the_colour_print(tmp_path, capsys):
    """The README's colour run, narrowed: a colour print's files (colour 3MF, slice stack, STEP) and its summary."""
    out = tmp_path / "colour"
    argv = ["run", SAMPLES / "wall_and_discs", "-o", out, "--profile", "polyjet_colour", "--width-mm", "12"]
    code, stdout, err = run([*argv, "--no-check-scanlines"], capsys)
    assert code == 0, err
    manifest = json.loads((out / "print" / "manifest.json").read_text())
    files = manifest["strips"][0]["files"]
    for key in ("colour_3mf", "slices", "step_clear", "step_black", "3mf", "stl_clear", "stl_black"):
        assert (out / "print" / files[key]["path"]).is_file(), key
    assert manifest["image_plane"]["kind"] == "colour" and "gray" not in manifest
    assert not list((out / "print").glob("backlight*"))  # an opaque colour image plane: no backlight
    assert not list((out / "print").glob("*slices-*"))  # the slice parts are joined
    assert "image plane + baffles" in stdout
    assert (out / "summary.png").is_file()
