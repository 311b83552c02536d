"""fabricate/backlight: the paper's approximated-colour backlight (each element's colour at full intensity), its
geometry and its files."""

from __future__ import annotations

import numpy as np
from helpers import make_layout

from lenticad.fabricate import backlight_image
from lenticad.fabricate.backlight import backlight_geometry
from lenticad.solver import distribute


def test_backlight_is_element_colour_at_full_intensity():
    grid = np.random.default_rng(1).random((6, 3, 24, 3))
    layout = distribute(grid, [1, 2, 3, 6], progress=False, values="srgb")
    light = backlight_image(layout)
    assert light.shape == (3, 24, 3)
    np.testing.assert_allclose(light.max(axis=2), 1.0)
    for r in range(3):
        for lens in layout.lenses(r):
            block = light[r, lens.start : lens.start + lens.width]
            np.testing.assert_allclose(block, np.repeat(block[:1], lens.width, axis=0))


def test_backlight_files_written_in_chunks_are_the_whole_image(tmp_path):
    import OpenImageIO as oiio

    from lenticad.fabricate.backlight import write_backlight
    from lenticad.lightfield import linear_to_srgb

    layout = make_layout([[1, 2, 5, 2], [5, 5], [2, 2, 2, 2, 2], [10]], seed=9)
    paths = write_backlight(layout, tmp_path, rows_per_chunk=3)  # chunks that split the scanlines unevenly
    rep = int(round(layout.sampling.scanline_height_mm / layout.sampling.pixel_pitch_mm))
    whole = np.repeat(backlight_image(layout), rep, axis=0)
    png = oiio.ImageInput.open(str(paths[0]))
    got = png.read_image(0, 0, 0, 3, "uint8")
    png.close()
    np.testing.assert_array_equal(got, np.rint(linear_to_srgb(whole) * 255).astype(np.uint8))
    exr = oiio.ImageInput.open(str(paths[1]))
    half = exr.read_image(0, 0, 0, 3, "float")
    exr.close()
    np.testing.assert_allclose(half, whole, rtol=1e-3)


def test_the_backlight_is_printed_at_the_prints_pixel_size():
    layout = make_layout([[2, 2, 1], [5]])
    geo = backlight_geometry(layout)
    s = layout.sampling
    rep = round(s.scanline_height_mm / s.pixel_pitch_mm)
    assert geo["pixels"] == [5, 2 * rep] and geo["scanline_repeat"] == rep
    np.testing.assert_allclose(geo["size_mm"], [5 * s.pixel_pitch_mm, 2 * s.scanline_height_mm])
    np.testing.assert_allclose(geo["dpi"][0], 25.4 / s.pixel_pitch_mm)
