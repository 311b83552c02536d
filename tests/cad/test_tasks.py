"""cad/tasks: the resume fingerprint and the records of finished parts an interrupted export picks up."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from helpers import make_layout

from lenticad.cad.tasks import export_fingerprint, file_sha256, finished_part


def _record(out, fingerprint: str, content: bytes = b"solid\n") -> dict:
    (out / "p_t00_clear.stl").write_bytes(content)
    (out / ".parts").mkdir(exist_ok=True)
    result = {
        "fingerprint": fingerprint,
        "files": {
            "clear_stl": {
                "path": "p_t00_clear.stl",
                "bytes": len(content),
                "sha256": file_sha256(out / "p_t00_clear.stl"),
            }
        },
    }
    (out / ".parts" / "p_t00_mesh.json").write_text(json.dumps(result))
    return result


def test_the_fingerprint_follows_layout_profile_and_options(profile):
    layout = make_layout([[5, 5, 10], [10, 5, 5]])
    base = export_fingerprint(layout, profile, {"gray": "luminance"})
    assert base == export_fingerprint(layout, profile, {"gray": "luminance"})
    assert base != export_fingerprint(layout, profile, {"gray": "color2gray"})
    pixels = layout.pixels.copy()
    pixels[0, 0, 0] = 0.5
    assert base != export_fingerprint(dataclasses.replace(layout, pixels=pixels), profile, {"gray": "luminance"})
    other = dataclasses.replace(profile, layer_mm=profile.layer_mm * 2)
    assert base != export_fingerprint(layout, other, {"gray": "luminance"})


def test_a_finished_part_is_taken_only_when_made_alike_and_intact(tmp_path):
    result = _record(tmp_path, "abc")
    assert finished_part(tmp_path, "p", 0, "mesh", "abc") == result
    assert finished_part(tmp_path, "p", 1, "mesh", "abc") is None  # never made
    with pytest.warns(UserWarning, match="another layout"):
        assert finished_part(tmp_path, "p", 0, "mesh", "other") is None
    (tmp_path / "p_t00_clear.stl").write_bytes(b"solid!\n")  # same size, other bytes
    with pytest.warns(UserWarning, match="missing or changed"):
        assert finished_part(tmp_path, "p", 0, "mesh", "abc") is None


def test_file_sha256_is_the_files_digest(tmp_path):
    import hashlib

    data = np.random.default_rng(0).bytes(3 << 20)  # longer than one read
    (tmp_path / "f").write_bytes(data)
    assert file_sha256(tmp_path / "f") == hashlib.sha256(data).hexdigest()
