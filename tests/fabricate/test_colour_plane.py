"""The colour printer's image plane: voxel columns owned by the pixel their centre lies in, every pixel's
halftone holding its gamut-mapped mix, its colour reproduced, out-of-gamut colours counted, seeded."""

from __future__ import annotations

import numpy as np
import pytest

from lenticad import load_profile
from lenticad.fabricate.colour_plane import palette_of, printed_colour_plane, voxel_owners
from lenticad.fabricate.halftone import mix_for

PROFILE = load_profile("polyjet_colour")


def test_voxel_columns_belong_to_the_pixel_their_centre_lies_in():
    n, pitch, vox = 37, PROFILE.pixel_pitch_mm, PROFILE.voxel_xy_mm
    owner = voxel_owners(n, pitch, vox)
    centres = (np.arange(owner.size) + 0.5) * vox
    assert centres[-1] < n * pitch <= centres[-1] + vox  # every voxel whose centre is inside the print, no more
    for v, c in enumerate(centres):  # written out per voxel
        assert owner[v] * pitch <= c < (owner[v] + 1) * pitch
    counts = np.bincount(owner, minlength=n)
    assert set(counts) <= {11, 12} and counts.sum() == owner.size  # 0.5 mm at 600 dpi: 11.8 voxels


def test_every_pixel_holds_its_mix_and_shows_its_colour():
    rng = np.random.default_rng(4)
    palette, _ = palette_of(PROFILE.colour, PROFILE.layer_mm)
    weights = rng.dirichlet(np.ones(len(palette.names)), size=(3, 20))
    target = weights @ palette.linear_rgb  # in the gamut by construction
    plane = printed_colour_plane(target, PROFILE, seed=2)
    assert plane.out_of_gamut == 0
    h = plane.stack.shape[0] // 3
    assert h == round(PROFILE.scanline_height_mm / PROFILE.voxel_xy_mm)
    mix, _ = mix_for(target, palette)
    for r in range(3):
        for p in range(20):
            vox = plane.stack[r * h : (r + 1) * h, plane.owner == p]
            counts = np.bincount(vox.ravel(), minlength=len(palette.names))
            # each stack's voxel count is its weight times the footprint, within one voxel
            assert np.all(np.abs(counts - mix[r, p] * vox.size) <= 1.0 + 1e-9)
            colour = palette.linear_rgb[vox].reshape(-1, 3).mean(axis=0)
            np.testing.assert_allclose(plane.pixel_linear_rgb()[r, p], colour, atol=1e-12)
            # off by a voxel at most in each stack the mix uses (and the last, which takes the rounding)
            bound = (np.count_nonzero(mix[r, p] > 0) + 1) / vox.size
            assert np.all(np.abs(colour - mix[r, p] @ palette.linear_rgb) <= bound)
            assert np.all(np.abs(colour - target[r, p]) <= bound + 1e-3)


def test_colours_outside_the_gamut_are_counted_and_printed_as_the_nearest_mix():
    # full red and blue cannot be printed; gray, white and a brick red can (magenta over yellow in one column)
    target = np.array([[[1.0, 0.0, 0.0], [0.4, 0.4, 0.4], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.8, 0.2, 0.1]]])
    plane = printed_colour_plane(target, PROFILE)
    assert plane.out_of_gamut == 2
    palette, stacks = palette_of(PROFILE.colour, PROFILE.layer_mm)
    np.testing.assert_allclose(palette.linear_rgb[np.flatnonzero(stacks[:, -1] == 4)[0]], 1.0)  # all white
    np.testing.assert_allclose(plane.pixel_linear_rgb()[0, 3], 1.0, atol=1e-9)
    np.testing.assert_allclose(plane.pixel_linear_rgb()[0, 4], [0.8, 0.2, 0.1], atol=0.01)
    assert np.all(np.isfinite(plane.column_linear_rgb))
    assert np.all((plane.column_linear_rgb >= 0) & (plane.column_linear_rgb <= 1))


def test_the_halftone_is_reproducible_from_its_seed_and_a_gray_profile_has_none():
    target = np.full((2, 6, 3), 0.3)
    a, b = printed_colour_plane(target, PROFILE, seed=5), printed_colour_plane(target, PROFILE, seed=5)
    assert np.array_equal(a.stack, b.stack)
    assert not np.array_equal(a.stack, printed_colour_plane(target, PROFILE, seed=6).stack)
    with pytest.raises(ValueError, match=r"no \[colour\] section"):
        printed_colour_plane(target, load_profile("objet500_connex"))


def test_gamut_mapping_keeps_printable_colours_and_moves_the_rest_onto_the_gamut():
    from scipy.optimize import nnls

    from lenticad.fabricate.colour_plane import gamut_mapped

    palette, _ = palette_of(PROFILE.colour, PROFILE.layer_mm)
    rng = np.random.default_rng(9)
    inside = rng.dirichlet(np.ones(len(palette.names)), size=40) @ palette.linear_rgb
    mapped, moved = gamut_mapped(inside, PROFILE)
    assert np.abs(mapped - inside).max() < 2e-3 and moved.mean() < 0.1  # the table's cells at the gamut's edge
    outside = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    mapped, moved = gamut_mapped(outside, PROFILE)
    assert moved.all()
    # each mapped colour is (near) a mix of the printer's stacks: non-negative weights summing to 1 reach it
    A = np.vstack([palette.linear_rgb.T, 1e3 * np.ones((1, len(palette.names)))])
    for c in mapped:
        w, residual = nnls(A, np.concatenate([c, [1e3]]))
        assert residual < 5e-3
    with pytest.raises(ValueError, match="no colour gamut"):
        gamut_mapped(outside, load_profile("objet500_connex"))


def test_a_colour_solve_aims_at_the_gamut_and_keeps_the_input_as_the_reference(tmp_path, capsys):
    import json

    from helpers import SAMPLES, cli_run

    from lenticad import load_lightfield
    from lenticad.exceptions import ParameterError
    from lenticad.pipeline import optimize

    lf = load_lightfield(SAMPLES / "wall_and_discs")
    plain, grid = optimize(lf, PROFILE, width_mm=10.0, progress=False, crossing=False, error_model="pinhole")
    layout, grid2 = optimize(
        lf, PROFILE, width_mm=10.0, progress=False, crossing=False, error_model="pinhole", colour_gamut=True
    )
    assert np.array_equal(grid, grid2)  # the reference: the input as resampled
    g = layout.colour_gamut
    assert g["profile"] == "polyjet_colour" and 0 < g["samples_out_of_gamut"] <= g["samples"] == grid[..., 0].size
    assert not np.array_equal(plain.pixels, layout.pixels)
    with pytest.raises(ParameterError, match="colour_gamut"):
        optimize(lf, load_profile("objet500_connex"), width_mm=10.0, progress=False, colour_gamut=True)
    scene = tmp_path / "colour.toml"
    scene.write_text('[print]\nappearance = "colour_resin"\n[effects]\nsimulate = ["trace"]\n')
    argv = ["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "o", "--width-mm", "10", "--scene", scene]
    code, _, err = cli_run([*argv, "--profile", "polyjet_colour", "--no-check-scanlines", "--colour-gamut"], capsys)
    assert code == 0, err
    recorded = json.loads((tmp_path / "o" / "layout.json").read_text())["solver"]["colour_gamut"]
    assert recorded == g  # the same targets mapped, whichever the model
