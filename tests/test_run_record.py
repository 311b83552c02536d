"""One run, one folder (issue 24): a lock on the output folder, a run.json of what each command wrote, the stale
files of a rerun removed, and a failed publish leaving the folder as it was."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import SAMPLES

from lenticad.cli import main
from lenticad.run_record import RUN_RECORD, file_kind, read_record

SMALL = ["--width-mm", "10", "--height-mm", "3"]


def _files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


def _snapshot(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_a_rerun_with_fewer_views_and_without_export_leaves_nothing_old(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL]) == 0
    first = _files(out)
    (out / "my_notes.txt").write_text("the shop's own file")  # not lenticad's: never touched
    views_before = sorted((out / "views").iterdir())
    assert any(f.startswith("print/") for f in first)
    # fewer angular samples (widths up to 5 px: 5 views instead of 15), no export
    assert (
        main(["run", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL, "--widths-px", "1,2,5", "--no-export"])
        == 0
    )
    now = _files(out)
    assert not any(f.startswith("print/") for f in now) and not (out / "print").exists()
    assert len(list((out / "views").iterdir())) < len(views_before)
    assert (out / "my_notes.txt").read_text() == "the shop's own file"
    record = read_record(out)
    assert set(record["files"]) == set(now) - {"my_notes.txt", RUN_RECORD}  # exactly this run's files
    run = record["commands"]["run"]
    assert "--no-export" in run["argv"] and run["inputs"] and all("sha256" in v for v in run["inputs"].values())
    capsys.readouterr()


def test_a_new_layout_removes_what_was_made_from_the_old_one_and_simulate_keeps_the_layout(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL]) == 0
    assert main(["optimize", str(SAMPLES / "layered_planes"), "-o", str(out), *SMALL]) == 0
    files = _files(out)
    assert set(files) == {"layout.json", "layout.npz", RUN_RECORD}  # the old views and print were of the old layout
    assert main(["simulate", str(out / "layout.json"), "-o", str(out)]) == 0
    after = _files(out)
    assert {"layout.json", "layout.npz"} <= set(after) and any(f.startswith("views/") for f in after)
    record = read_record(out)
    assert set(record["commands"]) == {"optimize", "simulate"}
    assert record["files"]["layout.json"]["kind"] == "layout"
    assert all(record["files"][f]["kind"] == "simulation" for f in after if f.startswith("views/"))
    capsys.readouterr()


def test_a_failed_publish_leaves_the_folder_as_it_was(tmp_path, capsys, monkeypatch):
    import os

    out = tmp_path / "out"
    assert main(["run", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL, "--no-export"]) == 0
    capsys.readouterr()
    before = _snapshot(out)
    real = os.replace
    moved = []

    def failing(src, dst):  # the 5th file moved into the folder fails (a full disk, a yanked drive)
        if str(dst).startswith(str(out)) and ".old.tmp" not in str(dst):
            moved.append(dst)
            if len(moved) == 5:
                raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    code = main(["run", str(SAMPLES / "layered_planes"), "-o", str(out), *SMALL, "--no-export"])
    err = capsys.readouterr().err
    assert code == 2 and "output folder" in err and "No space left" in err, err
    assert len([line for line in err.splitlines() if line.startswith("lenticad: error")]) == 1, err
    assert len(moved) > 5  # the failure came after four files were already in (and the rollback moved them back)
    assert _snapshot(out) == before  # every old file back, no new one
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # no staging or backup left


def _holder(out, command: str, seconds: float) -> subprocess.Popen:
    """Another process holding ``out``'s lock as ``command`` for ``seconds`` (then releasing it), once it holds it."""
    code = (
        "import time; from lenticad.run_record import lock_output_folder, release_output_folder; "
        f"lock_output_folder({str(out)!r}, {command!r}); print('held', flush=True); time.sleep({seconds}); "
        f"release_output_folder({str(out)!r})"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_command_into_a_held_folder_refuses_at_once(tmp_path, capsys):
    out = tmp_path / "out"
    holder = _holder(out, "run", 60)
    try:
        t0 = time.perf_counter()
        code = main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL])
        err = capsys.readouterr().err
        assert code == 2 and f"pid {holder.pid}" in err and "in use by lenticad run" in err, err
        assert time.perf_counter() - t0 < 5  # at once, before any work
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone (killed: the kernel released its lock): the folder is free again
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL]) == 0
    capsys.readouterr()


def test_two_concurrent_runs_into_one_folder_never_mix(tmp_path):
    """Two real `lenticad run` processes started together into one folder: one runs, the other refuses, and the
    folder holds one run's layout and that run's views."""
    out = tmp_path / "out"
    cmds = [
        [sys.executable, "-m", "lenticad", "run", str(SAMPLES / lf), "-o", str(out), *SMALL, "--no-export"]
        for lf in ("wall_and_discs", "layered_planes")
    ]
    procs = [
        subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, encoding="utf-8", errors="replace")
        for c in cmds
    ]  # UTF-8 whatever the locale (CI's is ASCII): the tables hold non-ASCII text
    results = [(p.communicate(timeout=600)[1], p.returncode) for p in procs]
    codes = sorted(c for _, c in results)
    assert codes in ([0, 2], [0, 0]), results  # [0, 0]: the first had finished before the second started
    assert all("in use by lenticad run" in e for e, c in results if c == 2)
    record = read_record(out)
    run = record["commands"]["run"]
    layout = json.loads((out / "layout.json").read_text())
    # the layout is of the light field whose run the record holds, and so are the recorded inputs
    assert Path(layout["source"]).name == Path(run["argv"][1]).name
    assert run["inputs"] and all(k.startswith(layout["source"]) for k in run["inputs"])
    assert set(record["files"]) == set(_files(out)) - {RUN_RECORD}


@pytest.mark.parametrize(
    "command, rel, kind",
    [
        ("run", "print/x_clear.stl", "print"),
        ("run", "layout.npz", "layout"),
        ("run", "views/view_1.png", "simulation"),
        ("run", "summary.png", "summary"),
        ("export", "x.3mf", "print"),
        ("simulate", "report.md", "simulation"),
    ],
)
def test_file_kinds(command, rel, kind):
    assert file_kind(command, rel) == kind


def test_wait_takes_the_folder_once_its_holder_ends(tmp_path, capsys):
    out = tmp_path / "out"
    holder = _holder(out, "export", 3)
    try:
        t0 = time.perf_counter()
        code = main(["--wait", "optimize", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL])
        err = capsys.readouterr().err
        assert code == 0, err
        assert "waiting for the output folder" in err and f"pid {holder.pid}" in err
        assert holder.wait(timeout=30) == 0 and time.perf_counter() - t0 >= 1.0  # it did wait for the holder
        assert (out / "layout.json").is_file() and not (tmp_path / ".out.lock").exists()
    finally:
        holder.kill()
        holder.wait()


def test_export_resume_records_its_files_and_holds_the_folder(tmp_path, capsys):
    # --resume writes straight into -o (finished strips survive an interrupted try): the record follows all the
    # same, the previous export's files it did not write again go, and a second command is refused meanwhile
    lay = tmp_path / "lay"
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(lay), *SMALL]) == 0
    out = tmp_path / "print"
    assert main(["export", str(lay / "layout.json"), "-o", str(out), "--name", "old", "--no-step"]) == 0
    (out / "my_notes.txt").write_text("the shop's own file")
    assert main(["export", str(lay / "layout.json"), "-o", str(out), "--name", "new", "--resume", "--no-step"]) == 0
    files = set(_files(out))
    record = read_record(out)
    assert set(record["files"]) == files - {"my_notes.txt", RUN_RECORD}  # exactly the resumed export's files
    assert not any(f.startswith("old") for f in files) and any(f.startswith("new") for f in files)
    assert "--resume" in record["commands"]["export"]["argv"]
    assert all(meta["kind"] == "print" for meta in record["files"].values())
    holder = _holder(out, "export", 3)
    try:
        code = main(["export", str(lay / "layout.json"), "-o", str(out), "--resume", "--no-step"])
        assert code == 2 and "in use by lenticad export" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()


def test_simulate_reads_the_input_as_the_solve_did(tmp_path, capsys):
    # a --reverse run's layout was solved for the reversed views: simulate's reference must be reversed too (it
    # compared the print with the views in stored order, a silent wrong answer); a --grid run's input is found
    import shutil

    import numpy as np

    from lenticad.layout import load_layout

    src = SAMPLES / "wall_and_discs"
    out = tmp_path / "rev"
    assert main(["run", str(src), "-o", str(out), *SMALL, "--reverse", "--no-export"]) == 0
    assert load_layout(out / "layout.json").source_reading == {"reverse": True}
    # the same views, stored in reverse order: the reference simulate must use
    flipped = tmp_path / "flipped"
    flipped.mkdir()
    names = [p.name for p in sorted(src.glob("*.png"), key=lambda p: int(p.stem.split("_")[-1]))]
    for i, name in enumerate(reversed(names)):
        shutil.copy(src / name, flipped / f"view_{i + 1}.png")
    scene = SAMPLES / "scenes" / "gallery.toml"
    assert main(["simulate", str(out / "layout.json"), "-o", str(tmp_path / "a"), "--scene", str(scene)]) == 0
    direct = ["simulate", str(out / "layout.json"), "-o", str(tmp_path / "b"), "--scene", str(scene)]
    fwd = tmp_path / "fwd_layout"
    shutil.copytree(out, fwd)
    meta = json.loads((fwd / "layout.json").read_text())
    meta["source"], meta["source_reading"] = str(flipped), {}
    (fwd / "layout.json").write_text(json.dumps(meta))
    direct[1] = str(fwd / "layout.json")
    assert main(direct) == 0
    meta["source"] = str(src)  # the stored order, as simulate read it before: another (wrong) reference
    (fwd / "layout.json").write_text(json.dumps(meta))
    direct[3] = str(tmp_path / "c")
    assert main(direct) == 0

    def psnr(folder):
        return np.asarray(json.loads((tmp_path / folder / "scene.json").read_text())["metrics"]["adaptive"]["psnr_db"])

    assert np.allclose(psnr("a"), psnr("b"), atol=1e-9)  # per view
    assert abs(psnr("a").mean() - psnr("c").mean()) > 0.05  # the stored order is measurably another reference
    capsys.readouterr()


def test_simulate_finds_a_grid_runs_input_and_reads_the_same_row(tmp_path, capsys):
    # a --grid run's source is "IMAGE row R" (no such file): simulate reads the recorded image, grid and row
    import numpy as np
    from helpers import write_image

    from lenticad.lightfield import load_lightfield

    lf = load_lightfield(SAMPLES / "wall_and_discs")
    v = (lf.views[:12] * 255).round().astype(np.uint8)  # 12 views as a 2x6 quilt, row 1 the last six
    quilt = np.concatenate([np.concatenate(list(v[r * 6 : r * 6 + 6]), axis=1) for r in range(2)], axis=0)
    write_image(tmp_path / "quilt.png", quilt, "uint8")
    out = tmp_path / "g"
    args = ["optimize", str(tmp_path / "quilt.png"), "--grid", "2x6", "--grid-row", "1", "-o", str(out), *SMALL]
    assert main(args) == 0
    meta = json.loads((out / "layout.json").read_text())
    assert meta["source_reading"] == {"grid": [2, 6], "grid_row": 1, "path": str((tmp_path / "quilt.png").resolve())}
    assert main(["simulate", str(out / "layout.json"), "-o", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    assert "is not found" not in err and (tmp_path / "s" / "epi_input_vs_output.png").is_file()


def test_simulate_reads_a_scaled_input_as_the_solve_did(tmp_path, capsys):
    # HDR views (floats up to 2) solved with --scale 2: simulate must divide them too, or it refuses its own input
    import numpy as np
    from helpers import write_image

    from lenticad.lightfield import load_lightfield, srgb_to_linear

    lf = load_lightfield(SAMPLES / "wall_and_discs")
    hdr = tmp_path / "hdr"
    hdr.mkdir()
    for i, v in enumerate(lf.views[:6]):
        write_image(hdr / f"view_{i}.exr", (2.0 * srgb_to_linear(v)).astype(np.float32), "float")
    out = tmp_path / "o"
    assert main(["run", str(hdr), "-o", str(out), *SMALL, "--scale", "2", "--no-export"]) == 0
    assert json.loads((out / "layout.json").read_text())["source_reading"] == {"scale": 2.0}
    assert main(["simulate", str(out / "layout.json"), "-o", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    assert "lenticad: error" not in err and (tmp_path / "s" / "epi_input_vs_output.png").is_file()
    assert main(["run", str(hdr), "-o", str(tmp_path / "n"), *SMALL, "--no-export"]) == 2  # without: refused
    assert "expected linear light in [0, 1]" in capsys.readouterr().err


def test_a_folder_written_before_run_json_existed_is_read_by_its_files(tmp_path, capsys):
    # no run.json (a folder from before it existed): a rerun with fewer views and no export still leaves nothing
    # old, and the shop's own files stay
    out = tmp_path / "out"
    assert main(["run", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL]) == 0
    (out / RUN_RECORD).unlink()
    (out / "my_notes.txt").write_text("the shop's own file")
    (out / "views" / "my_sketch.txt").write_text("not named like lenticad's views: kept")
    views_before = len(list((out / "views").glob("*.png")))
    assert set(read_record(out)["files"]) == set(_files(out)) - {"my_notes.txt", "views/my_sketch.txt"}
    args = ["run", str(SAMPLES / "wall_and_discs"), "-o", str(out), *SMALL, "--widths-px", "1,2,5", "--no-export"]
    assert main(args) == 0
    assert not (out / "print").exists() and len(list((out / "views").glob("*.png"))) < views_before
    assert (out / "my_notes.txt").read_text() == "the shop's own file" and (out / "views" / "my_sketch.txt").is_file()
    assert set(read_record(out)["files"]) == set(_files(out)) - {"my_notes.txt", "views/my_sketch.txt", RUN_RECORD}
    capsys.readouterr()
