"""The output folder is checked before any work: never the input's folder, never an empty name (issue 24)."""

from __future__ import annotations

import shutil

import pytest
from helpers import SAMPLES

from lenticad.cli import main


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.fixture
def lightfield(tmp_path):
    src = tmp_path / "lf"
    shutil.copytree(SAMPLES / "wall_and_discs", src)
    return src


@pytest.mark.parametrize("command", ["optimize", "run"])
@pytest.mark.parametrize("where", ["input", "inside"])
def test_the_input_folder_is_never_the_output(lightfield, capsys, command, where):
    before = _files(lightfield)
    out = lightfield if where == "input" else lightfield / "out"
    rc = main([command, str(lightfield), "-o", str(out), "--width-mm", "10"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "output folder" in err and "input" in err and "folder" in err.split(":", 2)[2] and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert _files(lightfield) == before  # nothing written, nothing solved first


@pytest.mark.parametrize("args", [["-o", ""], ["--out", " "], ["--out="]])
def test_an_empty_output_name_is_refused(lightfield, tmp_path, capsys, monkeypatch, args):
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    rc = main(["optimize", str(lightfield), *args, "--width-mm", "10"])
    err = capsys.readouterr().err
    assert rc == 2 and "-o/--out" in err and "empty" in err
    assert _files(work) == []  # not written into the current folder


def test_a_file_as_output_is_refused_before_the_solve(lightfield, tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("x")
    rc = main(["optimize", str(lightfield), "-o", str(target / "sub"), "--width-mm", "10"])
    err = capsys.readouterr().err
    assert rc == 2 and "which is a file" in err and "solved" not in err
