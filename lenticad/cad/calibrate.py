"""A calibration print: a black-thickness step wedge and one scanline of each candidate lens width.

A shop prints it before a large job to measure the black resin's attenuation (the wedge's steps are
``0, 1/N, ..., 1`` of the maximum thickness) and each lens's focus (each lens shows white in the
views from its left half of the field and black in the other half, so the switch is sharp when the
lens focuses and smeared when it does not).
"""

from __future__ import annotations

import math

import numpy as np

from ..layout import Layout, Sampling
from ..lightfield import linear_to_srgb


def calibration_layout(profile, *, steps: int = 11, columns: int = 100, wedge_rows: int = 2) -> Layout:
    """A Layout (grayscale, sRGB-encoded values) holding the wedge rows then one row per lens width."""
    lens_px = list(profile.lens_widths_px)
    columns = max(columns, steps, max(lens_px))
    rows = wedge_rows + len(lens_px)
    pixels = np.ones((rows, columns, 1))
    widths: list[int] = []
    offsets = [0]
    levels = int(math.floor(profile.black_max_thickness_mm / profile.layer_mm + 1e-9))
    t_max = levels * profile.layer_mm
    step_cols = np.array_split(np.arange(columns), steps)
    for r in range(wedge_rows):
        for k, cols in enumerate(step_cols):
            t = t_max * k / (steps - 1)
            pixels[r, cols, 0] = linear_to_srgb(np.array(math.exp(-profile.black_attenuation_per_mm * t)))
        widths += [1] * columns
        offsets.append(len(widths))
    darkest = float(linear_to_srgb(np.array(math.exp(-profile.black_attenuation_per_mm * t_max))))
    for i, w in enumerate(lens_px):
        r = wedge_rows + i
        count = columns // w
        for k in range(count):
            pixels[r, k * w : k * w + w // 2, 0] = 1.0
            pixels[r, k * w + w // 2 : (k + 1) * w, 0] = darkest  # the darkest printable gray, not beyond it
        widths += [w] * count + [1] * (columns - count * w)
        offsets.append(len(widths))
    sampling = Sampling(
        columns=columns,
        rows=rows,
        angular_samples=max(lens_px),
        channels=1,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    zeros = np.zeros(rows)
    return Layout(
        sampling=sampling,
        widths=np.asarray(widths, dtype=np.int32),
        row_offsets=np.asarray(offsets, dtype=np.int64),
        pixels=pixels,
        row_error=zeros,
        row_objective=zeros,
        candidate_widths=tuple(sorted(set(lens_px) | {1})),
        values="srgb",
        profile=profile.to_dict(),
        source="lenticad calibrate",
    )
