"""The export's compiled kernels, compiled (or loaded) up front on a tiny print.

The export's worker processes each compile the meshing kernels at their first strip unless numba's cache
holds them; on a cold start that is every worker at once, each for 10-20 s. ``lenticad run`` compiles them
here instead, while a second process compiles the solve's kernels (:class:`lenticad.solver.warmup.
BackgroundCompile`), so the workers only load them.
"""

from __future__ import annotations

import numpy as np


def meshing_kernels_cached() -> bool:
    """True when the sweep's kernels have a numba cache index (then workers load, not compile, them)."""
    from pathlib import Path

    from ..kernel_cache import cache_folder

    folder = cache_folder(Path(__file__).resolve().parent / "sweep.py")
    return folder is not None and next(folder.glob("sweep.*.nbi"), None) is not None


def warm_up_meshing(profile, gray: str = "color2gray") -> None:
    """Mesh a two-scanline print of the profile's two narrowest lenses and bare pixels (nothing is written):
    every kernel an export strip runs is compiled or loaded, and the gray kernels of ``gray`` too."""
    from ..layout import Layout, Sampling
    from .export import prepare
    from .geometry import margin_boxes
    from .mesh import strip_meshes

    lens = sorted(w for w in profile.candidate_widths_px if w > 1)[:2]
    if not lens:
        return
    a, b = lens[0], lens[-1]
    rows_widths = [[a, 1, b, 1], [1, b, 1, a]]
    n = sum(rows_widths[0])
    widths = np.asarray([w for r in rows_widths for w in r], dtype=np.int32)
    sampling = Sampling(
        columns=n,
        rows=2,
        angular_samples=max(lens),
        channels=3,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    pixels = np.linspace(0.05, 1.0, 2 * n * 3).reshape(2, n, 3)
    layout = Layout(
        sampling=sampling,
        widths=widths,
        row_offsets=np.array([0, 4, 8], dtype=np.int64),
        pixels=pixels,
        row_error=np.zeros(2),
        row_objective=np.zeros(2),
        candidate_widths=tuple(int(w) for w in profile.candidate_widths_px),
        values="srgb",
    )
    import warnings

    with warnings.catch_warnings():  # the made-up print's gray is nobody's concern (e.g. pixels clipped)
        warnings.simplefilter("ignore")
        fab = prepare(layout, profile, gray=gray)
        strip = fab.strips[0]
        strip_meshes(fab.geometry, strip, margin_boxes(fab.geometry, strip), 1e-3, whole=True)
