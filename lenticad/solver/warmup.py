"""The solver's compiled kernels: are they cached, and compile (or load) them up front.

numba compiles a kernel at its first call in a process, or loads it from its on-disk cache (a folder
keyed on the kernel sources, :mod:`lenticad.kernel_cache`: under ``__pycache__`` beside the module, or
``$NUMBA_CACHE_DIR``). The first compile
takes seconds; doing it on a one-scanline slice of the real problem, before the solve's progress
bar starts, lets the command say so instead of looking hung.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError

KERNEL_MODULES = ("errors", "optics_model", "kernels")


def kernels_cached() -> bool:
    """True when every solver kernel module has a numba cache index on disk (then it is loaded, not compiled)."""
    from ..kernel_cache import cache_folder

    here = Path(__file__).resolve().parent
    for module in KERNEL_MODULES:
        folder = cache_folder(here / f"{module}.py")
        if folder is None or next(folder.glob(f"{module}.*.nbi"), None) is None:
            return False
    return True


def warm_up(
    grid: np.ndarray,
    widths: Sequence[int],
    *,
    weight: float | None = None,
    window: int = 0,
    error_model: str = "pinhole",
    transfer=None,
) -> None:
    """Solve a one-scanline slice of ``grid`` (U, rows, n, C) with the same options, compiling or
    loading every kernel the full solve calls; the answer is thrown away."""
    from .distribution import check_tileable, distribute

    U, rows, n, C = grid.shape
    start = min(n, 2 * max(int(w) for w in widths))
    for columns in range(start, n + 1):
        try:
            check_tileable(widths, columns)
        except ParameterError:
            continue
        piece = np.ascontiguousarray(grid[:, :1, :columns, :])
        distribute(
            piece,
            widths,
            weight=weight,
            window=window,
            progress=False,
            error_model=error_model,
            transfer=transfer,
        )
        return


def synthetic_transfer(widths: Sequence[int], angular_samples: int) -> dict:
    """Transfer matrices of the right types for every lens width (blurred bins with some spill onto the
    neighbours, so the kernels for width steps are needed too): compiling against these compiles what the
    real lenses' matrices will run, before the lenses are designed."""
    from ..optics.landing import LensTransfer

    U = int(angular_samples)
    out = {}
    for w in sorted({int(v) for v in widths} - {1}):
        periodic = np.full((U, w), 1.0 / w)
        out[w] = LensTransfer(periodic, 0.01 * periodic, 0.01 * periodic)
    return out


def _compile_job(job: dict) -> bool:
    """In a worker process: compile (and so cache) the solve's kernels for ``job``'s problem."""
    warm_up(**job)
    return True


class BackgroundCompile:
    """The solve's kernels compiled in another process while this one does other work (designing lenses):
    numba caches them on disk, so :func:`warm_up` here then only loads them. Two cores do two things at once;
    a failure there only means they are compiled here instead."""

    def __init__(self, grid: np.ndarray, widths: Sequence[int], *, weight, window: int, error_model: str):
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        U = grid.shape[0]
        piece = np.ascontiguousarray(grid[:, :1])
        transfer = synthetic_transfer(widths, U) if error_model == "optics" else None
        job = dict(grid=piece, widths=tuple(int(w) for w in widths), weight=weight, window=window)
        job.update(error_model=error_model, transfer=transfer)
        self._pool = ProcessPoolExecutor(1, mp_context=get_context("spawn"))
        self._future = self._pool.submit(_compile_job, job)

    def wait(self) -> bool:
        """Block until the other process is done; True when it compiled everything."""
        try:
            return bool(self._future.result())
        except Exception:  # a broken helper costs time, not results: the kernels compile here instead
            return False
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)

    @classmethod
    def start_if_useful(cls, grid, widths, **kw) -> BackgroundCompile | None:
        """One when the kernels are not cached yet, there are two cores and workers can start; else None."""
        from ..executors import unimportable_main

        if kernels_cached() or (os.cpu_count() or 1) < 2 or unimportable_main() is not None:
            return None
        return cls(grid, widths, **kw)


def tiny_layout(profile, channels: int = 3):
    """A made-up two-scanline layout of ``profile``'s two narrowest lenses and bare pixels, (U, 2, n, C) grid
    beside it: every kernel a real layout of the profile runs through (scoring, meshing) is compiled on it in
    a fraction of a second of work, nothing of it is kept. None when the profile has no lens wider than 1 px."""
    from ..layout import Layout, Sampling

    lens = sorted(w for w in profile.candidate_widths_px if w > 1)[:2]
    if not lens:
        return None
    a, b = lens[0], lens[-1]
    rows_widths = [[a, 1, b, 1], [1, b, 1, a]]
    n = sum(rows_widths[0])
    U = max(lens)
    sampling = Sampling(
        columns=n,
        rows=2,
        angular_samples=U,
        channels=channels,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    layout = Layout(
        sampling=sampling,
        widths=np.asarray([w for r in rows_widths for w in r], dtype=np.int32),
        row_offsets=np.array([0, 4, 8], dtype=np.int64),
        pixels=np.linspace(0.05, 1.0, 2 * n * channels).reshape(2, n, channels),
        row_error=np.zeros(2),
        row_objective=np.zeros(2),
        candidate_widths=tuple(int(w) for w in profile.candidate_widths_px),
        regular_error={a: 0.0, b: 0.0},
        values="srgb",
    )
    grid = np.linspace(0.0, 1.0, U * 2 * n * channels).reshape(U, 2, n, channels)
    return layout, grid


def warm_up_scoring(profile, channels: int = 3) -> None:
    """Compile (or load) the pinhole model's scoring kernels, which ``lenticad run`` uses to report an optics
    solve under the other model, on :func:`tiny_layout` (the answer is thrown away)."""
    from .distribution import layout_model_error

    made = tiny_layout(profile, channels)
    if made is not None:
        layout_model_error(made[1], made[0], error_model="pinhole")
