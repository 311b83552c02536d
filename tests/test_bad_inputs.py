"""Bad inputs and faults as a user produces them: one line, exit 2, no traceback, nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import SAMPLES, make_layout

from lenticad.cli import main
from lenticad.layout import save_layout


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _npy(tmp_path, shape, dtype=np.float32):
    path = tmp_path / "lf.npy"
    data = np.random.default_rng(0).random(shape)
    np.save(path, data.astype(dtype) if dtype is not bool else data > 0.5)
    return path


def _embedded_profile_edit(tmp_path, key, value):
    layout = make_layout([[1, 2, 5, 2]], seed=1)
    save_layout(layout, tmp_path / "solve")
    meta = json.loads((tmp_path / "solve" / "layout.json").read_text())
    from lenticad import load_profile

    meta["profile"] = {**load_profile().to_dict(), key: value}
    (tmp_path / "solve" / "layout.json").write_text(json.dumps(meta))
    return tmp_path / "solve" / "layout.json"


CASES = {
    "run: float npy with 2 channels": (lambda t: ["run", _npy(t, (4, 8, 10, 2)), "--no-export"], "2 channels"),
    "optimize: float npy with 5 channels": (lambda t: ["optimize", _npy(t, (4, 8, 10, 5))], "5 channels"),
    "streaming: 5 channels": (lambda t: ["optimize", _npy(t, (4, 8, 10, 5)), "--block-rows", "2"], "5 channels"),
    "streaming: bool npy": (lambda t: ["optimize", _npy(t, (4, 8, 10, 3), bool), "--block-rows", "2"], "bool"),
    "export: embedded profile with layer_mm = 0": (
        lambda t: ["export", _embedded_profile_edit(t, "layer_mm", 0.0)],
        "layer_mm",
    ),
    "export: embedded profile with a negative pitch": (
        lambda t: ["export", _embedded_profile_edit(t, "pixel_pitch_mm", -0.5)],
        "pixel_pitch_mm",
    ),
    "dask: not an address": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--block-rows", "4", "--dask", "not-a-scheduler"],
        "--dask",
    ),
    "viewer path without distance": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--viewer-path-mm", "-100,100"],
        "--viewer-distance-mm",
    ),
    "viewer path not two numbers": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--viewer-distance-mm", "600", "--viewer-path-mm", "a"],
        "--viewer-path-mm",
    ),
    "viewer with the pinhole model": (
        lambda t: [
            "optimize",
            SAMPLES / "layered_planes",
            "--error-model",
            "pinhole",
            "--viewer-distance-mm",
            "600",
            "--viewer-path-mm",
            "-100,100",
        ],
        "pinhole",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, case):
    make_argv, message = CASES[case]
    work = tmp_path / "work"
    work.mkdir()
    argv = [str(a) for a in make_argv(work)]
    before = _files(tmp_path)
    out = tmp_path / "out"
    code = main([*argv, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists() and not (tmp_path / "out.blocks").exists()
    assert _files(tmp_path) == before  # no staging folder or partial file anywhere
