"""cad/manifest: manifest.json written last and atomically, without what a run measured, and the resume
records removed once it is."""

from __future__ import annotations

import json

from lenticad.cad.manifest import MEASURED, write_manifest


def test_the_manifest_leaves_out_measured_times_and_ends_the_export(tmp_path):
    (tmp_path / ".parts").mkdir()
    (tmp_path / ".parts" / "p_t00_mesh.json").write_text("{}")
    strips = [{"index": 0, "files": {}, "timings_s": {"mesh": 1.5}, "peak_rss_mb": 300.0}]
    write_manifest(tmp_path, {"name": "p", "strips": strips})
    doc = json.loads((tmp_path / "manifest.json").read_text())
    assert doc["name"] == "p" and doc["strips"] == [{"index": 0, "files": {}}]
    assert not any(key in doc["strips"][0] for key in MEASURED)
    assert not (tmp_path / ".parts").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.json"]  # no staging file left


def test_reruns_write_the_same_bytes(tmp_path):
    manifest = {"name": "p", "strips": [{"index": 0, "timings_s": {"mesh": 1.0}}]}
    write_manifest(tmp_path, manifest)
    first = (tmp_path / "manifest.json").read_bytes()
    manifest["strips"][0]["timings_s"] = {"mesh": 2.0}  # another run's times
    write_manifest(tmp_path, manifest)
    assert (tmp_path / "manifest.json").read_bytes() == first
