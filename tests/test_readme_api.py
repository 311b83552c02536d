"""The README's Python API example runs as written and does what its comments say."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _api_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README's Python API section has no python block"
    return match.group(1)


def test_the_readme_python_api_example_runs_and_exports_with_its_options(tmp_path, monkeypatch):
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    monkeypatch.chdir(tmp_path)
    names: dict = {}
    exec(compile(_api_example(), "README.md (Python API)", "exec"), names)  # noqa: S102 - the README's own code
    layout, line, manifest = names["layout"], names["line"], names["manifest"]
    assert layout.sampling.rows > 0 and len(line.widths) > 0
    assert (tmp_path / "out/planes/layout.json").is_file()
    written = json.loads((tmp_path / "out/planes/print/manifest.json").read_text())
    assert written["tolerances"]["chordal_mm"] == manifest["tolerances"]["chordal_mm"] == 0.002
    assert written["gray"]["method"] == "luminance"
