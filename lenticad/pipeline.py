"""The stages composed: light field + print profile -> display grid -> Layout."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .exceptions import ParameterError
from .layout import Layout, Sampling
from .lightfield import LightField, print_size, to_display_grid
from .profiles import PrintProfile
from .solver import distribute


@dataclass(frozen=True)
class Problem:
    """What the solver is given: the resampled grid, its sampling and the candidate widths."""

    grid: np.ndarray  # (U, rows, n, C) float64
    sampling: Sampling
    widths: tuple[int, ...]


def prepare(
    lightfield: LightField,
    profile: PrintProfile,
    *,
    widths: Sequence[int] | None = None,
    width_mm: float | None = None,
    height_mm: float | None = None,
    filter: str = "cubic",
) -> Problem:
    """Resample ``lightfield`` once to the print's sampling.

    Columns = print width / pixel pitch, rows = print height / scanline height, angular samples
    U = min(widest candidate width, number of views).
    """
    cands = tuple(sorted(set(int(w) for w in (widths if widths is not None else profile.candidate_widths_px))))
    if not cands or min(cands) < 1:
        raise ParameterError(f"--widths: expected whole pixel widths >= 1, got {list(cands)}")
    columns, rows = print_size(lightfield, profile.pixel_pitch_mm, profile.scanline_height_mm, width_mm, height_mm)
    U = min(max(cands), lightfield.num_views)
    grid = to_display_grid(lightfield, U, rows, columns, filter)
    sampling = Sampling(
        columns=columns,
        rows=rows,
        angular_samples=U,
        channels=lightfield.channels,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    return Problem(grid=grid, sampling=sampling, widths=cands)


def optimize(
    lightfield: LightField,
    profile: PrintProfile,
    *,
    widths: Sequence[int] | None = None,
    weight: float | None = None,
    window: int = 0,
    width_mm: float | None = None,
    height_mm: float | None = None,
    filter: str = "cubic",
    progress: Callable[[int, int], None] | bool = True,
) -> tuple[Layout, np.ndarray]:
    """Optimal content-adaptive layout of ``lightfield`` printed with ``profile``.

    Returns the Layout and the display grid (U, rows, n, C) it was solved on.
    """
    problem = prepare(lightfield, profile, widths=widths, width_mm=width_mm, height_mm=height_mm, filter=filter)
    layout = distribute(
        problem.grid,
        problem.widths,
        weight=weight,
        window=window,
        sampling=problem.sampling,
        progress=progress,
        profile=profile.to_dict(),
        values=lightfield.encoding,
        source=lightfield.source,
    )
    return layout, problem.grid
