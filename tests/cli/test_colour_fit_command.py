"""`lenticad fit-colour`: a measured chart (sRGB or CIELAB) gives the profile lines; bad files exit 2 by name."""

from __future__ import annotations

import numpy as np
from helpers import cli_run
from helpers import colour_chart_patches as patches
from helpers import known_colour_model as known_model

from lenticad.color import linear_to_srgb


def _write(path, ids, values):
    path.write_text("patch,v1,v2,v3\n" + "".join(f"{i},{a:.6f},{b:.6f},{c:.6f}\n" for i, (a, b, c) in zip(ids, values)))
    return path


def test_fit_colour_prints_the_fitted_profile_lines_from_srgb_and_lab(tmp_path, capsys):
    from skimage.color import rgb2lab

    truth = known_model()
    _, linear = patches(truth)
    srgb = linear_to_srgb(linear)
    code, out, err = cli_run(
        ["fit-colour", _write(tmp_path / "m.csv", range(70), srgb), "--profile", "polyjet_colour"], capsys
    )
    assert code == 0, err
    cyan = truth.halftone_materials[0].absorption_per_mm
    assert f"absorption_per_mm = [{cyan[0]:.4f}, {cyan[1]:.4f}, {cyan[2]:.4f}]" in out
    lab = rgb2lab(srgb[None], illuminant="D65")[0]
    argv = ["fit-colour", _write(tmp_path / "lab.csv", range(70), lab), "--profile", "polyjet_colour"]
    code, out, err = cli_run([*argv, "--space", "lab"], capsys)
    assert code == 0, err
    assert "white_reflectance = [0.8000, 0.7600, 0.7200]" in out


def test_fit_colour_refuses_bad_files_and_a_gray_profile(tmp_path, capsys):
    _, linear = patches(known_model())
    good = _write(tmp_path / "m.csv", range(70), linear_to_srgb(linear))
    code, _, err = cli_run(["fit-colour", good], capsys)  # the default profile has no colour printer
    assert code == 2 and "no [colour] section" in err
    bad = _write(tmp_path / "bad.csv", [0, 1, 99], np.full((3, 3), 0.5))
    code, _, err = cli_run(["fit-colour", bad, "--profile", "polyjet_colour"], capsys)
    assert code == 2 and "bad.csv" in err and "0..69" in err
    (tmp_path / "text.csv").write_text("patch,r,g,b\n0,red,0,0\n")
    code, _, err = cli_run(["fit-colour", tmp_path / "text.csv", "--profile", "polyjet_colour"], capsys)
    assert code == 2 and "text.csv" in err
    few = _write(tmp_path / "few.csv", [69, 68], np.full((2, 3), 0.5))
    code, _, err = cli_run(["fit-colour", few, "--profile", "polyjet_colour"], capsys)
    assert code == 2 and "do not determine" in err
