"""The pinhole simulation emits what the layout says, and the PSNR table follows the issue's formula."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lenticad.layout import Sampling
from lenticad.simulation import emitted_lightfield, psnr_table, simulate_pinhole
from lenticad.solver import distribute


def make(U=6, rows=4, n=24, widths=(1, 2, 3, 6), seed=0):
    grid = np.random.default_rng(seed).random((U, rows, n, 3))
    s = Sampling(
        columns=n, rows=rows, angular_samples=U, channels=3, pixel_pitch_mm=0.5, scanline_height_mm=2.5, fov_deg=30.0
    )
    return grid, distribute(grid, list(widths), sampling=s, progress=False)


def test_emitted_error_equals_layout_error_when_bins_align():
    # U = 6 is a multiple of every width: each angular sample lies in one bin, so the emitted
    # light field's squared error is exactly the solver's error
    grid, layout = make()
    emitted = emitted_lightfield(layout)
    assert emitted.shape == grid.shape
    assert float(np.sum((emitted - grid) ** 2)) == pytest.approx(layout.error, rel=1e-10)


def test_emitted_is_constant_across_each_lens_and_mixes_straddled_bins():
    grid, layout = make(U=5, widths=(1, 2, 4))
    emitted = emitted_lightfield(layout)
    for r in range(layout.rows):
        for lens in layout.lenses(r):
            block = emitted[:, r, lens.start : lens.start + lens.width]
            np.testing.assert_allclose(block, np.repeat(block[:, :1], lens.width, axis=1))
            if lens.width == 2:  # U = 5: sample 2 spans [2, 3), half in each bin
                px = layout.pixels[r, lens.start : lens.start + 2]
                np.testing.assert_allclose(block[2, 0], 0.5 * (px[0] + px[1]))


@pytest.mark.smoke
def test_psnr_table_formula():
    grid, layout = make()
    table = psnr_table(layout)
    U, rows, n, C = grid.shape
    assert table["adaptive_db"] == pytest.approx(10 * math.log10(1 / (layout.error / (U * n * rows * C))))
    assert set(table["regular_db"]) == {str(w) for w in layout.regular_error}
    assert table["adaptive_db"] >= max(table["regular_db"].values())


@pytest.mark.smoke
def test_outputs(tmp_path):
    grid, layout = make()
    table = simulate_pinhole(layout, tmp_path, grid=grid)
    saved = json.loads((tmp_path / "psnr.json").read_text())
    assert saved["adaptive_db"] == pytest.approx(table["adaptive_db"])
    assert len(list((tmp_path / "views").glob("view_*.png"))) == 6
    for name in ("psnr.png", "epi_output.png", "epi_input_vs_output.png"):
        assert (tmp_path / name).stat().st_size > 0
    import OpenImageIO as oiio

    # the figures say what they show (PNG description, read back by another library)
    for name, words in (("epi_input_vs_output.png", "input above, print below"), ("psnr.png", "start at 0 dB")):
        inp = oiio.ImageInput.open(str(tmp_path / name))
        desc = inp.spec().get_string_attribute("ImageDescription")
        inp.close()
        assert words in desc, (name, desc)

    spec = oiio.ImageInput.open(str(tmp_path / "views" / "view_000.png")).spec()
    assert (spec.width, spec.height) == (24, 4 * 5)  # scanlines shown at their physical 2.5 / 0.5 aspect


def test_perfect_reproduction_writes_null_psnr(tmp_path):
    grid = np.full((4, 2, 8, 1), 0.25)
    layout = distribute(grid, [1, 2], progress=False)
    simulate_pinhole(layout, tmp_path)
    assert json.loads((tmp_path / "psnr.json").read_text())["adaptive_db"] is None
