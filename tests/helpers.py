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


def read_stl_triangles(path: Path) -> np.ndarray:
    """(F, 3, 3) the triangles of a binary STL file, read with numpy alone."""
    data = Path(path).read_bytes()
    count = int(np.frombuffer(data[80:84], dtype="<u4")[0])
    rec = np.frombuffer(
        data[84 : 84 + 50 * count], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    )
    return rec["v"].astype(np.float64)


def voxelise(triangles: np.ndarray, x: np.ndarray, y: float, z: np.ndarray) -> np.ndarray:
    """(K, N) whether each voxel centre (``x[n]``, ``y``, ``z[k]``) lies inside the closed mesh ``triangles``
    (F, 3, 3), independently of lenticad: the mesh is cut by the plane at ``y`` (a vertex counts as on the far
    side when its y is above ``y``), and each row ``z`` counts the cut's segments it crosses to the left of the
    point (even-odd)."""
    side = triangles[:, :, 1] > y
    cut = triangles[side.any(axis=1) & ~side.all(axis=1)]
    s = cut[:, :, 1] > y
    segments = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for a, b in ((0, 1), (1, 2), (2, 0)):  # each crossing triangle has exactly two edges crossing the plane
            m = s[:, a] != s[:, b]
            pa, pb = cut[:, a], cut[:, b]
            t = (y - pa[:, 1]) / (pb[:, 1] - pa[:, 1])
            segments.append((np.where(m[:, None], pa + t[:, None] * (pb - pa), np.nan))[:, [0, 2]])
    pts = np.stack(segments, axis=1)  # (F, 3, 2): two of the three hold the segment's ends
    ok = ~np.isnan(pts[:, :, 0])
    ends = pts[ok].reshape(-1, 2, 2)  # (S, 2 ends, (x, z))
    (x0, z0), (x1, z1) = ends[:, 0].T, ends[:, 1].T
    inside = np.zeros((z.size, x.size), dtype=bool)
    for k, zk in enumerate(z):
        c = (np.minimum(z0, z1) <= zk) & (zk < np.maximum(z0, z1))
        xc = np.sort(x0[c] + (zk - z0[c]) * (x1[c] - x0[c]) / (z1[c] - z0[c]))
        inside[k] = np.searchsorted(xc, x) % 2 == 1
    return inside


def read_slice_stack(path: Path) -> tuple[np.ndarray, dict]:
    """((K, ny, nx, 4) every slice of a slice-stack zip, bottom first, read with OpenImageIO; its manifest)."""
    import json
    import tempfile
    import zipfile

    import OpenImageIO as oiio

    with zipfile.ZipFile(path) as zf, tempfile.TemporaryDirectory() as tmp:
        manifest = json.loads(zf.read("manifest.json"))
        slices = []
        for k in range(manifest["slices"]):
            p = Path(tmp) / "s.png"
            p.write_bytes(zf.read(f"slice_{k:05d}.png"))
            inp = oiio.ImageInput.open(str(p))
            slices.append(inp.read_image("uint8"))
            inp.close()
    return np.stack(slices), manifest
