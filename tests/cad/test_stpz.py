"""--step-compress: gzip-compressed STEP (.stpZ), read back by an independent reader (OCCT via build123d)."""

from __future__ import annotations

import gzip
import hashlib
import json

import pytest
from helpers import make_layout

from lenticad.cli import main
from lenticad.layout import save_layout


def test_step_compress_writes_stpz_that_read_back_exactly_and_reruns_identically(tmp_path, capsys):
    from build123d import import_step

    save_layout(make_layout([[1, 2, 5, 2] * 3] * 2, seed=4), tmp_path / "solve")
    layout = tmp_path / "solve" / "layout.json"
    outs = [tmp_path / "a", tmp_path / "b"]
    argv = ["export", str(layout), "--step-compress", "--gray", "luminance", "--jobs", "1"]
    for out in outs:
        assert main([*argv, "-o", str(out)]) == 0
    capsys.readouterr()
    manifest = json.loads((outs[0] / "manifest.json").read_text())
    files = manifest["strips"][0]["files"]
    assert files["step_clear"]["path"].endswith("_clear.stpZ") and not list(outs[0].glob("*.step"))
    for key in ("step_clear", "step_black"):
        a, b = (o / files[key]["path"] for o in outs)
        assert a.read_bytes() == b.read_bytes()  # no name or time in the gzip header
        assert hashlib.sha256(a.read_bytes()).hexdigest() == files[key]["sha256"]
        plain = tmp_path / f"{key}.step"
        plain.write_bytes(gzip.decompress(a.read_bytes()))
        assert plain.read_bytes().startswith(b"ISO-10303-21;")
        mat = key.split("_")[1]
        want = manifest["strips"][0]["materials"][mat]["step_volume_mm3"]
        assert import_step(str(plain)).volume == pytest.approx(want, rel=1e-9)
        assert a.stat().st_size < 0.5 * plain.stat().st_size  # it is worth compressing
