"""Machine-readable summaries (--json), summary.png, run's export options, renamed options, stages shown."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import SAMPLES

from lenticad.cli import main


def run(argv, capsys):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _files_on_disk(out):
    return {p.relative_to(out).as_posix(): p.stat().st_size for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_run_json_summary_and_export_options(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", SAMPLES / "wall_and_discs", "-o", out, "--json", "--name", "shop", "--assembly", "--jobs", "1"]
    code, stdout, _ = run(argv + ["--gray", "luminance", "--tolerance-mm", "0.002"], capsys)
    assert code == 0
    doc = json.loads(stdout)  # stdout holds the JSON and nothing else (no tables)
    assert doc["schema"] == "lenticad.summary" and doc["schema_version"] == 1 and doc["command"] == "run"
    assert doc["out"] == str(out.resolve())
    assert doc["files"] == _files_on_disk(out)  # every file written, with its size
    assert "print/shop_t00.3mf" in doc["files"] and "summary.png" in doc["files"]
    assert "print/shop_t00_assembly.step" in doc["files"]  # --assembly (off by default) reached the export
    assert set(doc["times_s"]) == {"optimize", "simulate", "export", "total"}
    assert all(v >= 0 for v in doc["times_s"].values())
    layout = json.loads((out / "layout.json").read_text())
    pr = doc["print"]
    assert (pr["columns"], pr["scanlines"]) == (layout["sampling"]["columns"], layout["sampling"]["rows"])
    hist = np.load(out / "layout.npz")["widths"]
    assert sum(pr["lenses_by_width_px"].values()) + pr["bare_pixels"] == hist.size
    table = json.loads((out / "psnr.json").read_text())
    assert doc["psnr"]["optics"]["adaptive_db"] == pytest.approx(table["adaptive_db"])
    assert doc["psnr"]["pinhole"]["regular_db"].keys() == table["pinhole"]["regular_db"].keys()
    manifest = json.loads((out / "print" / "manifest.json").read_text())
    ex = doc["export"]
    assert manifest["gray"]["method"] == "luminance" and manifest["tolerances"]["chordal_mm"] == 0.002
    assert ex["clear_resin_cm3"] == pytest.approx(
        sum(s["materials"]["clear"]["mesh_volume_mm3"] for s in manifest["strips"]) / 1e3
    )
    assert ex["layers"] == int(np.ceil(manifest["print_mm"]["height"] / 0.016 - 1e-9))
    assert ex["estimated_print_time_h"] == pytest.approx(ex["layers"] * 14.0 / 3600)


def test_summary_png_is_one_readable_page(tmp_path, capsys):
    import OpenImageIO as oiio

    out = tmp_path / "out"
    code, _, _ = run(["run", SAMPLES / "wall_and_discs", "-o", out, "--no-export"], capsys)
    assert code == 0
    img = oiio.ImageBuf(str(out / "summary.png"))
    assert not img.has_error and img.spec().width > 1000 and img.spec().height > 700
    pixels = img.get_pixels(oiio.FLOAT)
    assert pixels.std() > 0.05  # not a blank page


def test_optimize_and_export_json(tmp_path, capsys):
    lay = tmp_path / "lay"
    code, stdout, _ = run(
        ["optimize", SAMPLES / "wall_and_discs", "-o", lay, "--json", "--error-model", "pinhole"], capsys
    )
    assert code == 0
    doc = json.loads(stdout)
    assert doc["command"] == "optimize" and set(doc["files"]) == {"layout.json", "layout.npz", "run.json"}
    assert doc["print"]["error_model"] == "pinhole" and "export" not in doc and "psnr" not in doc
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "notes.txt").write_text("the shop's own file")
    code, stdout, _ = run(["export", lay / "layout.json", "-o", tmp_path / "p", "--json"], capsys)
    assert code == 0
    doc = json.loads(stdout)
    assert "notes.txt" not in doc["files"] and (tmp_path / "p" / "notes.txt").is_file()  # written files only
    assert doc["files"] == {k: v for k, v in _files_on_disk(tmp_path / "p").items() if k != "notes.txt"}
    assert not [f for f in doc["files"] if "assembly" in f]  # the assembly STEP is opt-in
    assert doc["command"] == "export" and "manifest.json" in doc["files"] and doc["export"]["tiles"] == 1
    # a later call in the same process prints its tables again
    code, stdout, _ = run(["optimize", SAMPLES / "wall_and_discs", "-o", lay, "--error-model", "pinhole"], capsys)
    assert code == 0 and not stdout.lstrip().startswith("{")


def test_renamed_options_keep_the_old_spelling_with_a_warning(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run(
        ["optimize", SAMPLES / "wall_and_discs", "-o", out, "--widths", "1,2,4", "--error-model", "pinhole"], capsys
    )
    assert code == 0 and "--widths is deprecated" in err and "--widths-px" in err
    assert json.loads((out / "layout.json").read_text())["solver"]["candidate_widths_px"] == [1, 2, 4]
    code, _, err = run(
        ["optimize", SAMPLES / "wall_and_discs", "-o", out, "--widths-px", "1,2", "--widths", "1,4"], capsys
    )
    assert code == 2 and "give one" in err
    code, stdout, err = run(["optimize", "--help"], capsys)
    assert "--widths-px" in stdout and "--widths " not in stdout.replace("--widths-px", "")
    code, stdout, _ = run(["lenses", "--help"], capsys)
    assert "--lens-width-mm" in stdout and "--width-mm" not in stdout
    code, _, err = run(["lenses", "-o", tmp_path / "l", "--width-mm", "0.75", "--no-compare"], capsys)
    assert code == 2 and "--width-mm is deprecated" in err and "--lens-width-mm: 0.75 mm is not a whole number" in err


def test_an_unprintable_lens_is_refused_before_any_design(tmp_path, capsys):
    t = time.perf_counter()
    code, _, err = run(["lenses", "-o", tmp_path / "l", "--lens-width-mm", "1000"], capsys)
    assert code == 2 and "wider than the 490 mm tray" in err and time.perf_counter() - t < 10
    code, _, err = run(["lenses", "-o", tmp_path / "l", "--lens-width-mm", "100"], capsys)
    assert code == 2 and "over the tray's 200 mm height" in err and "widest that fits" in err
    assert not (tmp_path / "l").exists()
    prof = (SAMPLES.parent / "print_profiles" / "objet500_connex.toml").read_text()
    bad = tmp_path / "huge.toml"
    bad.write_text(prof.replace("widths_mm = [1.0,", "widths_mm = [1000000000.0, 1.0,"))
    code, _, err = run(["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "o", "--profile", bad], capsys)
    assert code == 2 and "huge.toml" in err and "1e+09 mm lens is wider than" in err


def _lenticad(*args) -> subprocess.CompletedProcess:
    """``python -m lenticad ARGS`` in a child process, its pipes decoded as UTF-8."""
    return subprocess.run(
        [sys.executable, "-m", "lenticad", *map(str, args)],
        capture_output=True,
        encoding="utf-8",
        errors="replace",
        timeout=600,
    )


def test_stages_are_shown_on_stderr_with_verbose(tmp_path):
    done = _lenticad("-v", "optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "o")
    assert done.returncode == 0, done.stderr
    err = done.stderr
    assert "designing lenses" in err and "solving scanlines" in err
    assert "loading kernels" in err or "compiling kernels, once" in err
    piped = _lenticad("optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "o")
    # piped without -v: no bars (no terminal codes); a plain line for a stage that runs a while (lenticad.heartbeat)
    assert piped.returncode == 0 and "\x1b[" not in piped.stderr
    sim = _lenticad("-v", "simulate", tmp_path / "o" / "layout.json", "-o", tmp_path / "s")
    assert sim.returncode == 0 and "simulating the pinhole views" in sim.stderr


def test_export_without_step_writes_the_meshes_only(tmp_path, capsys):
    lay = tmp_path / "lay"
    assert main(["optimize", str(SAMPLES / "layered_planes"), "-o", str(lay), "--error-model", "pinhole"]) == 0
    code, stdout, _ = run(["export", lay / "layout.json", "-o", tmp_path / "p", "--no-step", "--json"], capsys)
    assert code == 0
    files = json.loads(stdout)["files"]
    assert not [f for f in files if f.endswith(".step")] and "print_t00.3mf" in files and "print_t00_clear.stl" in files
