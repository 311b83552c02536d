"""The colour halftone: mixes reproduce in-gamut colours, the voxels hold the mix, bands of columns too."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.fabricate.halftone import Palette, halftone, halftone_pixel, mix_for

# an assumed CMYK + white palette (linear RGB of full-coverage patches): test numbers, not a printer's
PALETTE = Palette(
    ("cyan", "magenta", "yellow", "black", "white"),
    np.array([[0.05, 0.45, 0.80], [0.75, 0.08, 0.35], [0.90, 0.80, 0.05], [0.02, 0.02, 0.02], [0.90, 0.90, 0.90]]),
)


@given(st.lists(st.floats(0, 1), min_size=5, max_size=5).filter(lambda v: sum(v) > 0.1))
@settings(max_examples=60, deadline=None)
def test_a_colour_made_of_the_palette_is_matched_in_gamut(raw):
    w = np.asarray(raw) / sum(raw)
    target = w @ PALETTE.linear_rgb
    weights, out = mix_for(target[None], PALETTE)
    assert not out[0]
    assert weights[0].sum() == pytest.approx(1.0, abs=1e-9) and np.all(weights[0] >= 0)
    np.testing.assert_allclose(weights[0] @ PALETTE.linear_rgb, target, atol=1e-4)


def test_a_colour_outside_the_gamut_gets_the_nearest_mix_and_is_counted():
    targets = np.array([[0.0, 1.0, 0.0], [0.5, 0.5, 0.5]])  # pure green is beyond every mix; mid gray is not
    weights, out = mix_for(targets, PALETTE)
    assert out.tolist() == [True, False]
    assert np.all(weights >= 0) and np.allclose(weights.sum(axis=1), 1.0)


@given(st.lists(st.floats(0, 1), min_size=5, max_size=5).filter(lambda v: sum(v) > 0.1), st.integers(0, 2**31))
@settings(max_examples=40, deadline=None)
def test_every_material_fills_its_share_of_the_footprint_within_one_voxel(raw, seed):
    w = np.asarray(raw) / sum(raw)
    h, wd = 59, 12  # a 0.5 x 2.5 mm pixel at 600 dpi: 12 voxels across, 59 along the scanline
    vox = halftone_pixel(w, (h, wd), np.random.default_rng(seed))
    counts = np.bincount(vox.ravel(), minlength=5)
    assert np.all(np.abs(counts - w * h * wd) <= 1.0 + 1e-9)


@given(st.lists(st.floats(0, 1), min_size=5, max_size=5).filter(lambda v: sum(v) > 0.1), st.integers(0, 2**31))
@settings(max_examples=60, deadline=None)
def test_each_band_of_columns_a_lens_images_holds_close_to_the_mix(raw, seed):
    # a lens images a narrow band of the pixel's width along all of its length: a quarter of the 12 voxels
    # across holds every material's share within 3 %
    w = np.asarray(raw) / sum(raw)
    vox = halftone_pixel(w, (59, 12), np.random.default_rng(seed))
    for x0 in range(0, 12, 3):
        band = np.bincount(vox[:, x0 : x0 + 3].ravel(), minlength=5) / vox[:, x0 : x0 + 3].size
        assert np.max(np.abs(band - w)) < 0.03


def test_the_halftone_is_reproducible_from_its_seed_and_tiles_every_pixel():
    rng = np.random.default_rng(0)
    weights = rng.dirichlet(np.ones(5), size=(2, 3))
    a, b, c = halftone(weights, (6, 4), seed=7), halftone(weights, (6, 4), seed=7), halftone(weights, (6, 4), seed=8)
    assert a.shape == (12, 12) and np.array_equal(a, b) and a.min() >= 0 and a.max() < 5
    assert not np.array_equal(a, c) or np.all(weights.max(axis=2) > 0.99)
    with pytest.raises(ValueError, match="footprint"):
        halftone(weights, (0, 4))
    # the whole print is every pixel's own halftone, the offsets drawn pixel by pixel in row-major order
    rng = np.random.default_rng(7)
    tiles = [[halftone_pixel(weights[r, c], (6, 4), rng) for c in range(3)] for r in range(2)]
    assert np.array_equal(a, np.block(tiles))


def test_a_palette_is_checked():
    with pytest.raises(ValueError, match="shaped"):
        Palette(("a", "b"), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Palette(("a",), np.array([[1.5, 0, 0]]))
