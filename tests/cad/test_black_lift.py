"""``export --black-lift F``: each lens pixel's black raised by a part F of its height into the lens body (shorter
columns below the image surface, crossed by fewer rays on their way to the backlight). The files hold it (closed
meshes, the manifest says it), a scene's ``[print] black_lift`` traces it, a bad value is one line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import SAMPLES
from helpers import run_cli as run

from lenticad.simulation.scene import SceneError, scene_from_dict

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "simulation"))
from oracle_tracer import read_stl  # noqa: E402


def _volume_mm3(path: Path) -> float:
    t = read_stl(path)
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _centroid_z_mm(path: Path) -> float:
    t = read_stl(path)
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])) / 6.0
    return float((vol * t[:, :, 2].sum(axis=1) / 4.0).sum() / vol.sum())


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    from lenticad.cli import main

    out = tmp_path_factory.mktemp("lift") / "solve"
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(out), "--width-mm", "20"]) == 0
    return out / "layout.json"


def test_lifted_black_is_in_the_files_and_the_meshes_stay_closed(solved, tmp_path, capsys):
    volumes = {}
    for lift in ("0", "1"):
        out = tmp_path / lift
        code, _, err = run(["export", solved, "-o", out, "--black-lift", lift, "--no-step"], capsys)
        assert code == 0, err
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["gray"]["black_lift"] == float(lift)
        assert manifest["strips"][0]["mesher"] == {"clear": "sweep", "black": "sweep", "print": "sweep"}
        v = {m: _volume_mm3(out / f"print_t00_{m}.stl") for m in ("clear", "black", "print")}
        assert v["clear"] + v["black"] == pytest.approx(v["print"], rel=1e-6)  # the two materials tile the print
        volumes[lift] = v
    # the same black, moved: its volume is kept (up to the lift's rounding to the grid), the outer shape too
    assert volumes["1"]["black"] == pytest.approx(volumes["0"]["black"], rel=1e-3)
    assert volumes["1"]["print"] == pytest.approx(volumes["0"]["print"], rel=1e-9)
    low, high = (_centroid_z_mm(tmp_path / lift / "print_t00_black.stl") for lift in ("0", "1"))
    assert high > low + 0.05  # the black sits higher, in the lens bodies


@pytest.mark.parametrize("value", ["2", "-0.1", "nan"])
def test_a_lift_outside_zero_to_one_is_one_line(solved, tmp_path, capsys, value):
    out = tmp_path / "o"
    code, _, err = run(["export", solved, "-o", out, "--black-lift", value], capsys)
    assert code == 2 and "--black-lift" in err and "Traceback" not in err and not out.exists()


def test_a_scene_traces_the_lifted_print():
    from helpers import make_layout

    from lenticad import load_profile
    from lenticad.simulation.simulator import simulate_views

    with pytest.raises(SceneError, match="black_lift"):
        scene_from_dict({"print": {"black_lift": 1.5}}, "s.toml")
    doc = {"print": {"black_lift": 1.0}, "viewer": {"views": 3}, "effects": {"rays_per_pixel": 4}}
    scene = scene_from_dict(doc, "s.toml")
    assert scene.black_lift == 1.0
    regular = make_layout([[5, 5, 5, 5]])  # one lens width (no depth steps), thin black: only the lift needs the trace
    regular.pixels[:] = 0.97
    profile = load_profile()
    lifted = simulate_views(regular, profile, scene)
    on = {d["effect"]: d for d in lifted.decisions}
    assert on["trace"]["on"] and "black_lift" in on["trace"]["reason"]
    flat = simulate_views(regular, profile, scene_from_dict({**doc, "print": {}}, "s.toml"))
    assert not {d["effect"]: d for d in flat.decisions}["trace"]["on"]
