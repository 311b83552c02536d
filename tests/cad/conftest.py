from __future__ import annotations

import numpy as np
import pytest

from lenticad.layout import Layout, Sampling
from lenticad.profiles import load_profile


def make_layout(rows_widths: list[list[int]], seed: int = 0, channels: int = 3) -> Layout:
    profile = load_profile()
    n = sum(rows_widths[0])
    assert all(sum(r) == n for r in rows_widths)
    widths = np.concatenate([np.asarray(r, dtype=np.int32) for r in rows_widths])
    offsets = np.concatenate(([0], np.cumsum([len(r) for r in rows_widths])))
    rows = len(rows_widths)
    pixels = np.random.default_rng(seed).uniform(0.05, 1.0, (rows, n, channels))
    pixels[0, :3] = 1.0  # some white pixels: no black there
    s = Sampling(columns=n, rows=rows, angular_samples=25, channels=channels, pixel_pitch_mm=profile.pixel_pitch_mm,
                 scanline_height_mm=profile.scanline_height_mm, fov_deg=profile.fov_deg)
    z = np.zeros(rows)
    return Layout(sampling=s, widths=widths, row_offsets=offsets.astype(np.int64), pixels=pixels, row_error=z,
                  row_objective=z, candidate_widths=(1, 2, 5, 10), values="srgb", profile=profile.to_dict())


@pytest.fixture
def profile():
    return load_profile()


@pytest.fixture
def small_layout():
    return make_layout([[1, 1, 5, 2, 10, 1, 2, 1, 1, 1], [2, 2, 1, 10, 5, 1, 1, 1, 1, 1]])
