"""cad/calibrate: the calibration print's layout (a gray wedge, then one row per lens width) and its guide."""

from __future__ import annotations

import math

import numpy as np

from lenticad.cad.calibrate import calibration_guide, calibration_layout
from lenticad.color import srgb_to_linear


def test_the_wedge_steps_through_the_printable_black_evenly(profile):
    layout = calibration_layout(profile, steps=11, columns=110, wedge_rows=2)
    assert layout.rows == 2 + len(profile.lens_widths_px) and layout.sampling.columns == 110
    wedge = srgb_to_linear(layout.pixels[0, ::10, 0])  # one column per step
    thickness = -np.log(wedge) / profile.black_attenuation_per_mm
    levels = math.floor(profile.black_max_thickness_mm / profile.layer_mm + 1e-9)
    np.testing.assert_allclose(thickness, np.linspace(0, levels * profile.layer_mm, 11), atol=1e-9)
    assert np.array_equal(layout.scanline_widths(0), np.ones(110))


def test_every_lens_width_has_its_row_of_lenses(profile):
    layout = calibration_layout(profile)
    for i, w in enumerate(profile.lens_widths_px):
        widths = layout.scanline_widths(2 + i)
        assert widths.sum() == layout.sampling.columns and int(np.sum(widths == w)) == layout.sampling.columns // w
    guide, lines = calibration_guide(profile, layout)
    assert isinstance(guide, dict) and lines and all(isinstance(s, str) for s in lines)


def test_the_colour_chart_prints_each_stack_alone_in_its_patch_with_white_between():
    import numpy as np

    from lenticad.cad.calibrate import CHART_PATCH_MM, colour_chart
    from lenticad.fabricate.colour_fit import chart_stacks
    from lenticad.fabricate.colour_plane import palette_of, voxel_rows_per_scanline
    from lenticad.profiles import load_profile

    prof = load_profile("polyjet_colour")
    chart, layout, stacks, guide = colour_chart(prof)
    patches = chart_stacks(prof.colour, prof.layer_mm)
    palette, _ = palette_of(prof.colour, prof.layer_mm)
    assert len(guide["patches"]) == len(patches) and set(np.unique(layout.widths)) == {1}  # flat clear, no lens
    white = int(np.flatnonzero(patches[:, -1] == patches[0].sum())[0])
    h = voxel_rows_per_scanline(chart)
    v = chart.voxel_xy_mm
    for p in guide["patches"]:
        k = p["patch"]
        x, y = p["centre_mm"]
        r = int((y - prof.margin_mm) // chart.scanline_height_mm)
        half = int(CHART_PATCH_MM / 2 / v) - 1  # the voxels within the patch around its centre
        i = int((x - prof.margin_mm) / v)
        j = r * h + int((y - prof.margin_mm - r * chart.scanline_height_mm) / chart.scanline_height_mm * h)
        block = stacks[j - half : j + half, i - half : i + half]
        assert np.all(block == k), k
        # its pixels carry the stack's colour (the colour 3MF's), the gaps the white
        col = int((x - prof.margin_mm) / prof.pixel_pitch_mm)
        np.testing.assert_allclose(layout.pixels[r, col], palette.linear_rgb[k])
    assert np.mean(stacks == white) > 0.1  # the gaps between patches
    assert chart.scanline_height_mm > CHART_PATCH_MM  # a patch row is one scanline: its baffle lies in the gap


def test_calibrate_with_a_colour_profile_writes_the_colour_chart_print(tmp_path, capsys):
    import json

    from helpers import cli_run, read_slice_stack

    code, _, err = cli_run(["calibrate", "-o", tmp_path / "cal", "--profile", "polyjet_colour"], capsys)
    assert code == 0, err
    out = tmp_path / "cal"
    guide = json.loads((out / "colour_chart.json").read_text())
    assert (out / "colour_chart.csv").is_file() and (out / "calibration.json").is_file()
    manifest = json.loads((out / "colour_chart" / "manifest.json").read_text())
    files = manifest["strips"][0]["files"]
    assert {"colour_3mf", "slices", "step_clear", "step_black"} <= set(files)
    vol, record = read_slice_stack(out / "colour_chart" / files["slices"]["path"])
    # under each patch's centre the colour layer holds the patch's stack: its layers, top first
    from lenticad.fabricate.colour_fit import chart_stacks
    from lenticad.profiles import load_profile

    prof = load_profile("polyjet_colour")
    patches = chart_stacks(prof.colour, prof.layer_mm)
    names = [m.name for m in prof.colour.halftone_materials]
    rgb = {tuple(p["rgb_code"]): p["name"] for p in record["palette"]}
    x0, y0, _ = record["origin_mm"]
    v = record["voxel_xy_mm"]
    for p in guide["patches"]:
        x, y = p["centre_mm"]
        i, j = int((x - x0) / v), vol.shape[1] - 1 - int((y - y0) / v)
        column = [rgb.get(tuple(c[:3])) for c in vol[::-1, j, i] if c[3] == 255]  # top first
        layers = [c for c in column if c in names][: patches.shape[1] and int(patches[0].sum())]
        counts = [layers.count(n) for n in names]
        assert counts == patches[p["patch"]].tolist(), p
