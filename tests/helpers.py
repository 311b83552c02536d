"""Helpers shared by the tests (importable as ``helpers``: pytest puts tests/ on the path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenticad.layout import Layout, Sampling
from lenticad.profiles import load_profile

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
SHARED_LIGHTFIELDS = ROOT.parent / "shared" / "lightfields"


def shared_lightfields() -> list[Path]:
    if not SHARED_LIGHTFIELDS.is_dir():
        return []
    return sorted(p for p in SHARED_LIGHTFIELDS.iterdir() if p.is_dir())


def sample_folders() -> list[Path]:
    return sorted(p for p in SAMPLES.iterdir() if p.is_dir() and any(p.glob("*.png")))


def write_image(path: Path, pixels: np.ndarray, fmt: str) -> None:
    """Write ``pixels`` (H, W, C) with OpenImageIO as ``fmt`` (uint8, uint16, half, float)."""
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    assert out is not None, oiio.geterror()
    assert out.open(str(path), oiio.ImageSpec(w, h, c, fmt))
    assert out.write_image(np.ascontiguousarray(pixels))
    out.close()


def make_layout(rows_widths: list[list[int]], seed: int = 0, channels: int = 3) -> Layout:
    profile = load_profile()
    n = sum(rows_widths[0])
    assert all(sum(r) == n for r in rows_widths)
    widths = np.concatenate([np.asarray(r, dtype=np.int32) for r in rows_widths])
    offsets = np.concatenate(([0], np.cumsum([len(r) for r in rows_widths])))
    rows = len(rows_widths)
    pixels = np.random.default_rng(seed).uniform(0.05, 1.0, (rows, n, channels))
    pixels[0, :3] = 1.0  # some white pixels: no black there
    s = Sampling(
        columns=n,
        rows=rows,
        angular_samples=25,
        channels=channels,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    z = np.zeros(rows)
    return Layout(
        sampling=s,
        widths=widths,
        row_offsets=offsets.astype(np.int64),
        pixels=pixels,
        row_error=z,
        row_objective=z,
        candidate_widths=(1, 2, 5, 10),
        values="srgb",
        profile=profile.to_dict(),
    )


def die_once(job):
    """A pool task that kills its own worker process the first time it sees ``job``'s marker missing."""
    import os
    import signal
    from pathlib import Path

    value, marker = job
    if marker is not None and not Path(marker).exists():
        Path(marker).write_text("died once")
        os.kill(os.getpid(), signal.SIGKILL)
    return value * value


def always_die(job):
    import os
    import signal

    os.kill(os.getpid(), signal.SIGKILL)


def worker_cores(_job):
    """(pid, sorted cores) of the worker process that runs it (for the core-sharing test); waits a little so
    every worker of the pool gets a job."""
    import os
    import time

    time.sleep(1.0)
    return os.getpid(), sorted(os.sched_getaffinity(0))


def weld_counts(verts: np.ndarray, tris: np.ndarray) -> tuple[int, int, int, float]:
    """Independent of lenticad: merge vertices (V, 3) at equal positions, then count undirected edges not in
    exactly two triangles, directed edges not used exactly once, and triangles under 1e-10 mm²; and the
    enclosed volume (mm³)."""
    uniq, inv = np.unique(np.asarray(verts, dtype=np.float64), axis=0, return_inverse=True)
    t = inv.reshape(-1)[np.asarray(tris, dtype=np.int64)]
    a, b, c = uniq[t[:, 0]], uniq[t[:, 1]], uniq[t[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    _, uses = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    _, once = np.unique(directed, axis=0, return_counts=True)
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)
    return int((uses != 2).sum()), int((once != 1).sum()), int((area < 1e-10).sum()), volume


def run_cli(argv, capsys) -> tuple[int, str, str]:
    """``lenticad ARGV`` in this process: (exit code, stdout, stderr)."""
    from lenticad.cli import main

    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def cli_run(argv, capsys) -> tuple[int, str, str]:
    """``lenticad ARGV`` in this process: (exit code, stdout, stderr)."""
    from lenticad.cli import main

    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def known_colour_model(scale: float = 1.3, white: float = 0.8):
    """The profile's resins with every absorption scaled and another white: a model the fit is not told."""
    from dataclasses import replace

    c = load_profile("polyjet_colour").colour
    materials = tuple(replace(m, absorption_per_mm=tuple(scale * a for a in m.absorption_per_mm)) for m in c.materials)
    return replace(c, materials=materials, white_reflectance=(white, white * 0.95, white * 0.9))


def colour_chart_patches(colour) -> tuple[np.ndarray, np.ndarray]:
    """(counts, linear RGB) of every chart patch under ``colour``, written out from Beer-Lambert here."""
    from lenticad.fabricate.colour_fit import chart_stacks

    counts = chart_stacks(colour, load_profile("polyjet_colour").layer_mm)
    a = np.array([m.absorption_per_mm for m in colour.halftone_materials])
    one_layer = colour.colour_layer_mm / 4
    return counts, np.array(colour.white_reflectance) * np.exp(-2 * one_layer * counts @ a)
