"""The solver's compiled kernels: are they cached, and compile (or load) them up front.

numba compiles a kernel at its first call in a process, or loads it from its on-disk cache (a folder
keyed on the kernel sources, :mod:`lenticad.kernel_cache`: under ``__pycache__`` beside the module, or
``$NUMBA_CACHE_DIR``). The first compile
takes seconds; doing it on a one-scanline slice of the real problem, before the solve's progress
bar starts, lets the command say so instead of looking hung.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError

KERNEL_MODULES = ("errors", "optics_model")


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
