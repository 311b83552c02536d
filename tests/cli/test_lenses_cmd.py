"""cli/lenses: the lens command's cache clearing needs no output folder; designing one does."""

from __future__ import annotations

from helpers import cli_run as run


def test_lenses_clear_cache_needs_no_output_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / "old.json").write_text("{}")
    code, _, err = run(["lenses", "--clear-cache"], capsys)
    assert code == 0 and "removed 1 cached design" in err and not (tmp_path / "cache" / "old.json").exists()
    code, _, err = run(["lenses"], capsys)
    assert code == 2 and "-o/--out" in err
