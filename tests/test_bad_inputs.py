"""Bad inputs and faults as a user produces them: one line, exit 2, no traceback, nothing written."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from helpers import SAMPLES, make_layout

from lenticad.cli import main
from lenticad.layout import save_layout


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _npy(tmp_path, shape, dtype=np.float32):
    path = tmp_path / "lf.npy"
    data = np.random.default_rng(0).random(shape)
    np.save(path, data.astype(dtype) if dtype is not bool else data > 0.5)
    return path


def _embedded_profile_edit(tmp_path, key, value):
    layout = make_layout([[1, 2, 5, 2]], seed=1)
    save_layout(layout, tmp_path / "solve")
    meta = json.loads((tmp_path / "solve" / "layout.json").read_text())
    from lenticad import load_profile

    meta["profile"] = {**load_profile().to_dict(), key: value}
    (tmp_path / "solve" / "layout.json").write_text(json.dumps(meta))
    return tmp_path / "solve" / "layout.json"


def _npy_values(tmp_path, dtype, top):
    """A (4, 8, 10, 3) light field of whole numbers 0..``top`` stored as ``dtype``."""
    path = tmp_path / "values.npy"
    np.save(path, np.random.default_rng(0).integers(0, top + 1, (4, 8, 10, 3)).astype(dtype))
    return path


def _tiff_views(tmp_path, channels):
    """A folder of 3 uint8 TIFF views with ``channels`` channels (written by OpenImageIO)."""
    import OpenImageIO as oiio

    folder = tmp_path / "tiffs"
    folder.mkdir()
    for i in range(3):
        data = np.random.default_rng(i).integers(0, 256, (8, 10, channels)).astype(np.uint8)
        out = oiio.ImageOutput.create(str(folder / f"v{i}.tif"))
        out.open(str(folder / f"v{i}.tif"), oiio.ImageSpec(10, 8, channels, "uint8"))
        out.write_image(data)
        out.close()
    return folder


def _profile_edit(tmp_path, key, toml_value):
    """The shipped profile with ``key = toml_value``."""
    import re as _re

    from lenticad.profiles import DEFAULT_PROFILE, resolve_profile_path

    text = resolve_profile_path(DEFAULT_PROFILE).read_text()
    edited, n = _re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {toml_value}", text)
    assert n == 1
    path = tmp_path / "edited.toml"
    path.write_text(edited)
    return path


def _layout_edit(tmp_path, keys, value):
    """A saved layout whose ``layout.json`` holds ``value`` at the nested ``keys``."""
    layout = make_layout([[1, 2, 5, 2]], seed=1)
    save_layout(layout, tmp_path / "solve")
    path = tmp_path / "solve" / "layout.json"
    meta = json.loads(path.read_text())
    node = meta
    for k in keys[:-1]:
        if not isinstance(node.get(k), dict):
            node[k] = {}
        node = node[k]
    node[keys[-1]] = value
    path.write_text(json.dumps(meta))
    return path


def _nan_npy(tmp_path):
    path = tmp_path / "nan.npy"
    data = np.random.default_rng(0).random((4, 8, 10, 3)).astype(np.float32)
    data[1, 5, 3, 0] = np.nan
    np.save(path, data)
    return path


CASES = {
    "streaming: weight 2": (
        lambda t: ["optimize", _npy(t, (4, 8, 10, 3)), "--block-rows", "2", "--weight", "2"],
        "--weight",
    ),
    "streaming: window -1": (
        lambda t: ["optimize", _npy(t, (4, 8, 10, 3)), "--block-rows", "2", "--window", "-1"],
        "--window",
    ),
    "streaming: a regular lenticular": (
        lambda t: ["optimize", _npy(t, (4, 8, 10, 3)), "--block-rows", "2", "--regular-px", "2"],
        "--regular-px: a regular lenticular is solved in memory; leave out --block-rows/--memory-gb",
    ),
    "streaming: spherical lenses": (
        lambda t: ["optimize", _npy(t, (4, 8, 10, 3)), "--block-rows", "2", "--model", "spherical"],
        "--model/--image-surface: a solve in blocks is for aspheric lenses",
    ),
    "streaming: NaN in the views (no OUT.blocks left)": (
        lambda t: ["optimize", _nan_npy(t), "--block-rows", "2"],
        "NaN",
    ),
    "lenses: a lens 1000 mm wide": (lambda t: ["lenses", "--lens-width-mm", "1000"], "wider than the 490 mm tray"),
    "run: float npy with 2 channels": (lambda t: ["run", _npy(t, (4, 8, 10, 2)), "--no-export"], "2 channels"),
    "optimize: float npy with 5 channels": (lambda t: ["optimize", _npy(t, (4, 8, 10, 5))], "5 channels"),
    "streaming: 5 channels": (lambda t: ["optimize", _npy(t, (4, 8, 10, 5)), "--block-rows", "2"], "5 channels"),
    "int64 npy (other than uint8/uint16)": (lambda t: ["optimize", _npy_values(t, np.int64, 255)], "int64"),
    "streaming: int32 npy": (lambda t: ["optimize", _npy_values(t, np.int32, 255), "--block-rows", "2"], "int32"),
    "float npy holding 0..255": (lambda t: ["run", _npy_values(t, np.float32, 255), "--no-export"], "divide by 255"),
    "streaming: float npy holding 0..255": (
        lambda t: ["optimize", _npy_values(t, np.float64, 255), "--block-rows", "2"],
        "expected linear light in [0, 1]",
    ),
    "5-channel TIFF views": (lambda t: ["optimize", _tiff_views(t, 5)], "5 channels (4 without alpha)"),
    "streaming: 5-channel TIFF views": (lambda t: ["optimize", _tiff_views(t, 5), "--block-rows", "2"], "5 channels"),
    "streaming: bool npy": (lambda t: ["optimize", _npy(t, (4, 8, 10, 3), bool), "--block-rows", "2"], "bool"),
    "export: embedded profile with layer_mm = 0": (
        lambda t: ["export", _embedded_profile_edit(t, "layer_mm", 0.0)],
        "layer_mm",
    ),
    "export: embedded profile with a negative pitch": (
        lambda t: ["export", _embedded_profile_edit(t, "pixel_pitch_mm", -0.5)],
        "pixel_pitch_mm",
    ),
    "dask: not an address": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--block-rows", "4", "--dask", "not-a-scheduler"],
        "--dask",
    ),
    "viewer path without distance": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--viewer-path-mm", "-100,100"],
        "--viewer-distance-mm",
    ),
    "viewer path not two numbers": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--viewer-distance-mm", "600", "--viewer-path-mm", "a"],
        "--viewer-path-mm",
    ),
    "viewer path with every direction alike": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--viewer-distance-mm", "inf", "--viewer-path-mm", "-1,1"],
        "--viewer-path-mm",
    ),
    "no lens width at all": (lambda t: ["run", SAMPLES / "layered_planes", "--widths-px", "1"], "--widths-px"),
    "profile without lens widths": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--profile", _profile_edit(t, "widths_mm", "[]")],
        "widths_mm is empty",
    ),
    "layout whose profile is a string": (lambda t: ["export", _layout_edit(t, ["profile"], "objet")], "profile"),
    "layout whose viewer distance is a string": (
        lambda t: ["simulate", _layout_edit(t, ["solver", "viewing", "distance_mm"], "far")],
        "distance_mm",
    ),
    "a negative viewer distance (the message names the field, not the Viewing object)": (
        lambda t: [
            "optimize",
            SAMPLES / "layered_planes",
            "--viewer-distance-mm",
            "-5",
            "--viewer-path-mm",
            "-10,10",
        ],
        "viewer distance: expected a finite distance > 0 mm, got -5 mm",
    ),
    "a viewer path from > to": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--viewer-distance-mm", "500", "--viewer-path-mm", "10,-10"],
        "viewer path: expected finite positions from <= to (mm), got 10 .. -10",
    ),
    "a lens wider than the tray (no advice to print wider than the tray)": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--widths-px", "1,1000"],
        "wider than the printer's 490 mm tray; give widths up to 980 px",
    ),
    "a 179 deg field of view (a field-of-view problem, not a rotation one)": (
        lambda t: ["optimize", SAMPLES / "layered_planes", "--profile", _profile_edit(t, "fov_deg", "179")],
        "field of view 179 deg",
    ),
    "viewer with the pinhole model": (
        lambda t: [
            "optimize",
            SAMPLES / "layered_planes",
            "--error-model",
            "pinhole",
            "--viewer-distance-mm",
            "600",
            "--viewer-path-mm",
            "-100,100",
        ],
        "pinhole",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, case):
    make_argv, message = CASES[case]
    work = tmp_path / "work"
    work.mkdir()
    argv = [str(a) for a in make_argv(work)]
    before = _files(tmp_path)
    out = tmp_path / "out"
    code = main([*argv, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists() and not (tmp_path / "out.blocks").exists()
    assert _files(tmp_path) == before  # no staging folder or partial file anywhere


def test_a_truncated_png_is_one_line_without_libpng_noise(tmp_path):
    import shutil
    import subprocess
    import sys

    views = tmp_path / "views"
    shutil.copytree(SAMPLES / "wall_and_discs", views)
    bad = sorted(views.glob("*.png"))[1]
    bad.write_bytes(bad.read_bytes()[: bad.stat().st_size // 2])
    for extra in ([], ["--block-rows", "4"]):
        done = subprocess.run(
            [sys.executable, "-m", "lenticad", "optimize", str(views), "-o", str(tmp_path / "out"), *extra],
            capture_output=True,
            encoding="utf-8",
            errors="replace",
            timeout=300,
        )
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert done.returncode == 2 and len(lines) == 1, done.stderr  # libpng's own lines are not shown
        assert bad.name in lines[0] and "truncated" in lines[0]
        assert not (tmp_path / "out").exists() and not (tmp_path / "out.blocks").exists()


def test_staging_of_a_killed_run_is_removed_by_the_next_run(tmp_path, capsys):
    import signal
    import subprocess
    import sys

    out = tmp_path / "out"
    code = (
        "import os, signal, sys\n"
        "from lenticad.output import staged_output\n"
        "with staged_output(sys.argv[1]) as tmp:\n"
        "    (tmp / 'big.bin').write_bytes(b'x' * 100000)\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    done = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, timeout=120)
    assert done.returncode == -signal.SIGKILL
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".out.") and p.name.endswith(".tmp")]
    assert len(left) == 1 and (left[0] / "big.bin").is_file()  # what SIGKILL leaves behind
    assert (tmp_path / ".out.lock").is_file()  # and the folder's lock file (the kernel released the lock itself)
    assert main(["optimize", str(SAMPLES / "layered_planes"), "-o", str(out), "--error-model", "pinhole"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # the dead run's staging is gone
    assert (out / "layout.json").is_file() and not (out / ".lenticad-staging.json").exists()


def test_a_staging_folder_of_a_live_run_is_left_alone(tmp_path):
    import subprocess
    import sys

    from lenticad.output import remove_stale_staging

    out = tmp_path / "out"
    code = (
        "import sys, time\n"
        "from lenticad.output import staged_output\n"
        "with staged_output(sys.argv[1]) as tmp:\n"
        "    print('staged', flush=True)\n"
        "    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "staged"
        assert remove_stale_staging(out) == []  # its owner still runs: another run must not take it
        assert [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    finally:
        proc.kill()
        proc.wait()
    assert len(remove_stale_staging(out)) == 1


@pytest.fixture
def full_disk(tmp_path):
    """A 2 MB tmpfs (needs root and mount; skipped otherwise)."""
    import subprocess

    mnt = tmp_path / "full"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs to fill ({done.stderr.decode(errors='replace').strip()})")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


#: a progress line where stderr is no terminal: "lenticad: STAGE: 12 s[, ...]"
PROGRESS = re.compile(r"^lenticad: .+: \d+ s(, .*)?$")


def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, capsys, full_disk):
    # about 3.6 MB of print files: more than the 2 MB disk holds
    save_layout(make_layout([[1, 2, 5, 2] * 6] * 6, seed=2), tmp_path / "solve")
    out = full_disk / "print"
    code = main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), "--jobs", "1"])
    err = capsys.readouterr().err
    # the export ran a while before the disk filled: progress lines (lenticad.heartbeat) may come first
    said = [line for line in err.splitlines() if line.strip() and not PROGRESS.match(line)]
    assert code == 2 and "no space left on" in err.lower() and len(said) == 1, err
    assert list(full_disk.iterdir()) == []
    code = main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), "--jobs", "1", "--resume"])
    err = capsys.readouterr().err
    assert code == 2 and "no space left" in err.lower() and "Traceback" not in err
    assert not [p for p in out.rglob("*") if p.is_file() and ".tmp" in p.name]  # no torn temporaries


def test_every_published_file_is_fsynced_before_its_rename(tmp_path, capsys, monkeypatch):
    import os

    import lenticad.output as output

    synced = set()
    real = os.fsync

    def spy(fd):
        try:
            synced.add(os.path.basename(os.readlink(f"/proc/self/fd/{fd}")))
        except OSError:
            pass
        return real(fd)

    monkeypatch.setattr(output.os, "fsync", spy)
    save_layout(make_layout([[1, 2, 5, 2] * 6] * 3, seed=2), tmp_path / "solve")
    out = tmp_path / "print"
    assert main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(out), "--jobs", "1"]) == 0
    files = [p for p in out.rglob("*") if p.is_file()]
    assert files
    # each file was fsynced under its final name or a temporary one that was renamed to it
    for p in files:
        assert any(name == p.name or name.startswith(("." + p.name, p.stem)) for name in synced), p.name


@pytest.mark.parametrize("mode", ["LA", "RGBA"])
def test_alpha_is_dropped_not_multiplied_in(tmp_path, mode):
    """A PNG with alpha 128 (written by imageio, not OpenImageIO) reads as its stored colour: the README says alpha
    is dropped, so half-transparent views are not printed at half brightness."""
    import imageio.v3 as iio

    from lenticad import load_lightfield

    rng = np.random.default_rng(3)
    colour = rng.integers(0, 256, (2, 6, 7, 1 if mode == "LA" else 3)).astype(np.uint8)
    folder = tmp_path / "views"
    folder.mkdir()
    for i in range(2):
        rgba = np.concatenate([colour[i], np.full((6, 7, 1), 128, np.uint8)], axis=2)
        iio.imwrite(folder / f"v{i}.png", rgba if mode == "RGBA" else rgba, mode=mode)
    lf = load_lightfield(folder)
    assert lf.channels == colour.shape[3]
    np.testing.assert_allclose(lf.views, colour / 255.0, atol=1e-12)
