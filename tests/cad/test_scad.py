"""cad/scad: ``inspect.scad`` as OpenSCAD renders and previews it (tests skip where openscad is missing)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from lenticad.cad.export import export_print


def _stl_volume(path) -> float:
    import struct

    data = path.read_bytes()
    n = struct.unpack("<I", data[80:84])[0]
    if data[:5] == b"solid" and b"facet" in data[:400]:  # OpenSCAD writes ASCII STL
        v = np.array(
            [
                [float(x) for x in line.split()[1:4]]
                for line in data.decode().splitlines()
                if line.strip().startswith("vertex")
            ]
        ).reshape(-1, 3, 3)
    else:
        rec = np.frombuffer(
            data[84 : 84 + 50 * n], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        )
        v = rec["v"].astype(np.float64)
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6)


def _openscad(exe, args, cwd, display=False):
    cmd = [exe, *args]
    if display:
        cmd = [shutil.which("xvfb-run"), "-a", *cmd]
    return subprocess.run(
        cmd,
        capture_output=True,
        encoding="utf-8",
        errors="replace",
        timeout=300,
        cwd=cwd,
        env={"PATH": "/usr/bin:/bin", "HOME": str(cwd)},
    )


def test_openscad_renders_inspect(tmp_path, small_layout, profile):
    """`openscad -o x.stl inspect.scad` (F6) gives the whole print: its volume is clear + black."""
    exe = shutil.which("openscad")
    if exe is None:
        pytest.skip("openscad is not installed (.ci/run installs Debian's openscad)")
    manifest = export_print(small_layout, profile, tmp_path, name="t", jobs=1, step=False, gray="luminance")
    proc = _openscad(exe, ["-o", str(tmp_path / "render.stl"), str(tmp_path / "inspect.scad")], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "WARNING" not in proc.stderr and "ERROR" not in proc.stderr, proc.stderr
    expect = sum(s["materials"][m]["mesh_volume_mm3"] for s in manifest["strips"] for m in ("clear", "black"))
    assert _stl_volume(tmp_path / "render.stl") == pytest.approx(expect, rel=1e-4)
    text = (tmp_path / "inspect.scad").read_text()
    assert text.index("_black.stl") < text.index("_clear.stl")  # black first: visible under the clear
    assert "cut = false;" in text


def test_openscad_preview_shows_the_black_under_the_clear(tmp_path, small_layout, profile):
    """The preview (F5) PNG: the black resin is visible through the translucent clear; cut = true renders too."""
    exe = shutil.which("openscad")
    if exe is None or shutil.which("xvfb-run") is None:
        pytest.skip("openscad and xvfb-run are needed for a PNG preview (.ci/run installs both)")
    from lenticad.lightfield import read_image

    export_print(small_layout, profile, tmp_path, name="t", jobs=1, step=False, gray="luminance")
    args = ["--imgsize=400,300", "--viewall", "--autocenter", "--camera=0,0,0,55,0,25,0"]
    proc = _openscad(exe, ["-o", str(tmp_path / "preview.png"), *args, str(tmp_path / "inspect.scad")], tmp_path, True)
    assert proc.returncode == 0, proc.stderr
    img = read_image(tmp_path / "preview.png")[0][..., :3]
    dark = float(np.mean(img.mean(axis=2) < 0.45))
    (tmp_path / "clear_only.scad").write_text('color([0.8, 0.9, 1, 0.45]) import("t_t00_clear.stl");\n')
    proc = _openscad(exe, ["-o", str(tmp_path / "clear.png"), *args, str(tmp_path / "clear_only.scad")], tmp_path, True)
    assert proc.returncode == 0, proc.stderr
    clear_dark = float(np.mean(read_image(tmp_path / "clear.png")[0][..., :3].mean(axis=2) < 0.45))
    assert dark > 0.02 and dark > 2 * clear_dark  # the dark pixels are the black resin, not shading
    scad = (tmp_path / "inspect.scad").read_text().replace("cut = false;", "cut = true;")
    (tmp_path / "cut.scad").write_text(scad)
    proc = _openscad(exe, ["-o", str(tmp_path / "cut.png"), *args, str(tmp_path / "cut.scad")], tmp_path, True)
    assert proc.returncode == 0 and (tmp_path / "cut.png").stat().st_size > 1000, proc.stderr
