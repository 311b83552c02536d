"""A colour printer's ``[colour]`` profile section: the shipped J-series profile, its resins' patch colours, bad
fields refused by name, and the note the commands give that the colour image plane is not built yet."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from helpers import SAMPLES, cli_run

from lenticad.colour_printer import parse_colour_section
from lenticad.exceptions import ProfileError
from lenticad.profiles import PrintProfile, load_profile, parse_profile, resolve_profile_path

COLOUR = resolve_profile_path("polyjet_colour").read_text()


def test_the_shipped_colour_profile_holds_the_j_series_numbers_and_six_resins():
    p = load_profile("polyjet_colour")
    assert p.tray_mm == (490.0, 390.0, 200.0) and p.layer_mm == 0.027
    assert p.voxel_xy_mm == pytest.approx(25.4 / 600, rel=2e-3)  # 600 dpi
    c = p.colour
    assert c is not None and c.lighting == "front"
    assert [m.role for m in c.materials].count("colour") == 4
    assert c.clear.name == p.clear_name
    codes = [m.rgb_code for m in c.materials]
    assert len(set(codes)) == len(codes)
    # a pixel's halftone: the four colour resins and the white
    assert [m.name for m in c.halftone_materials] == [
        "VeroCyan-V",
        "VeroMagenta-V",
        "VeroYellow-V",
        "VeroBlackPlus",
        "VeroPureWhite",
    ]


def test_patch_colours_follow_beer_lambert_through_the_colour_layer():
    p = load_profile("polyjet_colour")
    c = p.colour
    raw = tomllib.loads(COLOUR)["colour"]
    t = raw["colour_layer_mm"]
    white = np.array(raw["white_reflectance"])
    # written out here, apart from the module: front-lit, the light crosses the colour layer down and back up
    want = np.array([white * np.exp(-2 * np.array(m["absorption_per_mm"]) * t) for m in raw["materials"][:5]])
    np.testing.assert_allclose(c.patch_linear_rgb(), want, rtol=1e-12)
    rgb = c.patch_linear_rgb()
    # each process colour absorbs its complementary channel most: cyan red, magenta green, yellow blue
    assert np.argmin(rgb[0]) == 0 and np.argmin(rgb[1]) == 1 and np.argmin(rgb[2]) == 2
    assert np.all(rgb[3] < 0.01) and np.allclose(rgb[4], white)
    # backlit, through the white once and the colour layer once
    back = parse_colour_section({**raw, "lighting": "back"}, p.layer_mm, "test")
    trans = np.array(raw["white_transmittance"])
    np.testing.assert_allclose(
        back.patch_linear_rgb()[0], trans * np.exp(-np.array(raw["materials"][0]["absorption_per_mm"]) * t)
    )


def test_a_colour_profile_survives_the_layout_round_trip_and_a_gray_one_is_unchanged():
    p = load_profile("polyjet_colour")
    d = json.loads(json.dumps(p.to_dict()))
    assert PrintProfile.from_dict(d) == p
    gray = load_profile("objet500_connex")
    assert "colour" not in gray.to_dict() and gray.colour is None
    d["colour"]["lighting"] = "sideways"  # an embedded profile edited by hand is checked like a file
    with pytest.raises(ProfileError, match="lighting"):
        PrintProfile.from_dict(d)


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda t: t.replace('lighting = "front"', 'lighting = "ambient"'), "field lighting must be one of"),
        (lambda t: t.replace("colour_layer_mm = 0.108", "colour_layer_mm = 0.01"), "thinner than one 0.027 mm"),
        (lambda t: t.replace("rgb_code = [255, 0, 255]", "rgb_code = [0, 255, 255]"), "share a rgb_code"),
        (lambda t: t.replace("rgb_code = [255, 0, 255]", "rgb_code = [256, 0, 255]"), "rgb_code must be three"),
        (lambda t: t.replace('role = "white"', 'role = "colour"'), "exactly one white"),
        (lambda t: t.replace('role = "clear"', 'role = "ink"'), "role must be one of"),
        (lambda t: t.replace("[18.0, 2.0, 0.5]", "[18.0, -2.0, 0.5]"), "VeroCyan-V.*absorption_per_mm"),
        (lambda t: t.replace("white_reflectance = [0.85, 0.85, 0.85]", "white_reflectance = [0.85, 1.5]"), "white_"),
        (lambda t: t.replace("white_layer_mm = 0.27", "white_layer_mm = 0.27\ngloss = 1"), "unknown field"),
        (lambda t: t.replace("white_layer_mm = 0.27", ""), "missing field.*white_layer_mm"),
    ],
)
def test_a_bad_colour_field_is_refused_by_name(edit, message):
    with pytest.raises(ProfileError, match=message) as err:
        parse_profile(tomllib.loads(edit(COLOUR)), "my_colour.toml")
    assert "my_colour.toml [colour]" in str(err.value)


def test_a_colour_profile_solves_without_the_crossing_charge_and_says_nothing_of_a_gray_print(tmp_path, capsys):
    import json

    argv = ["optimize", SAMPLES / "wall_and_discs", "-o", tmp_path / "c", "--width-mm", "10", "--no-check-scanlines"]
    code, _, err = cli_run(["-v", *argv, "--profile", "polyjet_colour"], capsys)
    assert code == 0, err
    assert "gray print" not in " ".join(err.split())
    # its image plane is opaque: no ray reaches a neighbour's column, so the solve charges no crossing
    solved = json.loads((tmp_path / "c" / "layout.json").read_text())
    code, _, err = cli_run(["-v", *argv[:3], tmp_path / "g", *argv[4:]], capsys)
    assert code == 0, err
    gray = json.loads((tmp_path / "g" / "layout.json").read_text())
    assert _crossing(solved) is False and _crossing(gray) is True


def test_the_library_charges_no_crossing_on_a_colour_printer_either():
    from lenticad import load_lightfield, optimize

    lf = load_lightfield(SAMPLES / "wall_and_discs")
    layout, _ = optimize(lf, load_profile("polyjet_colour"), width_mm=8.0, crossing=True, progress=False)
    assert layout.crossing_black_mm is None


def _crossing(record: dict) -> bool:
    """Whether a layout.json's solve charged the crossing of deeper neighbours' black (it records the black)."""
    return record["solver"]["crossing_black_mm"] is not None


def test_a_voxel_column_stacks_its_layers_and_their_absorptions_add():
    c = load_profile("polyjet_colour").colour
    layers = c.colour_layers(0.027)
    assert layers == 4  # 0.108 mm of colour in 27 um layers
    stacks = c.stacks(layers)
    assert stacks.shape == (70, 5) and np.all(stacks.sum(axis=1) == layers)  # C(4 + 5 - 1, 4) columns
    assert len({tuple(r) for r in stacks}) == 70
    rgb = c.stack_linear_rgb(layers)
    for k in range(5):  # a column of one resin is its patch
        full = np.flatnonzero(stacks[:, k] == layers)[0]
        np.testing.assert_allclose(rgb[full], c.patch_linear_rgb()[k], rtol=1e-12)
    # two layers of magenta over two of yellow, written out: red, which no side-by-side mix of the two reaches
    red = np.flatnonzero((stacks[:, 1] == 2) & (stacks[:, 2] == 2))[0]
    a_m, a_y = (np.array(m.absorption_per_mm) for m in c.materials[1:3])
    want = np.array(c.white_reflectance) * np.exp(-2 * (0.108 / 4) * (2 * a_m + 2 * a_y))
    np.testing.assert_allclose(rgb[red], want, rtol=1e-12)
    assert rgb[red][0] > 3 * rgb[red][1] and rgb[red][0] > 3 * rgb[red][2]
