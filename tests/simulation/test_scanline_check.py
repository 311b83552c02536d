"""``optimize --scene`` checks every scanline under the scene: each is taken from the adaptive solve or from a
regular lenticular, whichever the scene's simulation shows best, and ``simulate --scene`` sees the same."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import SAMPLES, make_layout
from helpers import run_cli as run
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.layout import LayoutError, load_layout, save_layout, validate_layout
from lenticad.simulation.scanline_check import choose_rows, compose_rows, mean_view_psnr_db

SCENE = SAMPLES / "scenes" / "close_outside_fov.toml"


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 5),
    st.integers(1, 4),
    st.integers(1, 7),
    st.integers(0, 2**31 - 1),
)
def test_the_choice_never_scores_below_a_whole_candidate(K, V, rows, seed):
    rng = np.random.default_rng(seed)
    errors = [rng.uniform(1e-4, 1e-1, (V, rows)) ** rng.uniform(0.5, 2) for _ in range(K)]
    whole = [mean_view_psnr_db(e) for e in errors]
    start = int(np.argmax(whole))
    choice = choose_rows(errors, start)
    assert choice.shape == (rows,) and choice.min() >= 0 and choice.max() < K
    got = mean_view_psnr_db(np.stack([errors[k][:, r] for r, k in enumerate(choice)], axis=1))
    assert got >= max(whole) - 1e-9
    assert np.array_equal(choice, choose_rows(errors, start))  # deterministic


def test_with_one_view_each_scanline_is_its_own_best():
    errors = [np.array([[1.0, 0.1, 0.5]]), np.array([[0.2, 0.3, 0.5]]), np.array([[0.4, 0.2, 0.05]])]
    assert choose_rows(errors, 0).tolist() == [1, 0, 2]
    # ties keep the scanline where it was
    assert choose_rows([np.ones((2, 3)), np.ones((2, 3))], 1).tolist() == [1, 1, 1]


def test_composed_rows_come_from_their_layouts():
    from dataclasses import replace

    a = replace(make_layout([[2, 3], [5], [1, 4]]), row_error=np.array([1.0, 2.0, 3.0]))
    b = replace(make_layout([[5], [1, 1, 3], [3, 2]], seed=1), row_error=np.array([4.0, 5.0, 6.0]))
    c = compose_rows([a, b], np.array([1, 0, 1]))
    validate_layout(c)
    assert [c.scanline_widths(r).tolist() for r in range(3)] == [[5], [5], [3, 2]]
    assert np.array_equal(c.pixels[0], b.pixels[0]) and np.array_equal(c.pixels[1], a.pixels[1])
    assert c.row_error.tolist() == [4.0, 2.0, 6.0]
    assert set(c.candidate_widths) >= {2, 3, 5}


def _mean(values):
    return float(np.mean([v for v in values if v is not None]))


@pytest.mark.slow
def test_the_checked_print_is_what_the_scene_then_shows(tmp_path, capsys):
    """Solved for a close viewer under an opaque image plane: some scanlines come from a regular lenticular, and
    an independent `simulate --scene` of the written layout scores what the check recorded, ahead of every
    regular lenticular it simulates itself."""
    out = tmp_path / "o"
    # 40 mm: since a viewer past a lens's field counts on none of its samples, the 30 mm print this test used
    # takes every scanline from the adaptive solve
    argv = ["optimize", SAMPLES / "layered_planes", "-o", out, "--width-mm", "40", "--scene", SCENE]
    code, text, err = run(argv, capsys)
    assert code == 0, err
    rec = json.loads((out / "layout.json").read_text())["solver"]["scanline_check"]
    assert "checked every scanline under close_outside_fov.toml" in text + err
    assert sum(rec["scanlines_from"].values()) == 11
    assert set(rec["scanlines_from"]) - {"adaptive"}, rec  # this print takes some scanlines from a regular one
    assert rec["checked_psnr_db"] >= max(rec["candidates_psnr_db"].values())
    # the judge's effects as the check decided them (`auto` once, on the adaptive print): `auto` decided anew on
    # the composed print may differ (here it leaves out `voxels`), so the scene is given them by name
    judge = tmp_path / "judge.toml"
    effects = ", ".join(f'"{e}"' for e in rec["effects"])
    judge.write_text(SCENE.read_text().replace('simulate = "auto"', f"simulate = [{effects}]"))
    assert f"simulate = [{effects}]" in judge.read_text()
    code, _, err = run(["simulate", out / "layout.json", "--scene", judge, "-o", tmp_path / "s"], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / "s" / "scene.json").read_text())["metrics"]
    assert _mean(m["adaptive"]["psnr_db"]) == pytest.approx(rec["checked_psnr_db"], abs=1e-3)
    assert _mean(m["adaptive"]["psnr_db"]) > _mean(m["regular"]["psnr_db"])
    assert "Every scanline was checked under close_outside_fov.toml" in (tmp_path / "s" / "report.md").read_text()
    # unchecked, the same solve is the record's adaptive candidate
    plain = tmp_path / "p"
    code, _, err = run([*argv[:3], plain, *argv[4:], "--no-check-scanlines"], capsys)
    assert code == 0, err
    assert "scanline_check" not in json.loads((plain / "layout.json").read_text())["solver"]
    code, _, err = run(["simulate", plain / "layout.json", "--scene", SCENE, "-o", tmp_path / "t"], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / "t" / "scene.json").read_text())["metrics"]
    assert _mean(m["adaptive"]["psnr_db"]) == pytest.approx(rec["candidates_psnr_db"]["adaptive"], abs=1e-3)


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--check-scanlines"], "--scene"),
        (["--check-scanlines", "--scene", SCENE, "--regular-px", "4"], "--regular-px"),
        (["--check-scanlines", "--scene", SCENE, "--block-rows", "4"], "--block-rows"),
    ],
)
def test_a_check_that_cannot_run_is_refused_in_one_line(tmp_path, capsys, extra, says):
    out = tmp_path / "o"
    code, _, err = run(["optimize", SAMPLES / "wall_and_discs", "-o", out, "--width-mm", "20", *extra], capsys)
    assert code == 2 and says in err and "--check-scanlines" in err and "Traceback" not in err
    assert not out.exists()


def test_the_record_survives_the_layout_file_and_a_broken_one_is_named(tmp_path):
    from dataclasses import replace

    rec = {"scene": "s.toml", "scanlines_from": {"adaptive": 1, "5": 1}, "checked_psnr_db": 30.0}
    layout = replace(make_layout([[2, 3], [5]]), scanline_check=rec)
    save_layout(layout, tmp_path / "a")
    assert load_layout(tmp_path / "a").scanline_check == rec
    doc = json.loads((tmp_path / "a" / "layout.json").read_text())
    doc["solver"]["scanline_check"] = "yes"
    (tmp_path / "a" / "layout.json").write_text(json.dumps(doc))
    with pytest.raises(LayoutError, match="scanline_check"):
        load_layout(tmp_path / "a")
