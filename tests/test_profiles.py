"""Print profiles: the shipped one holds the paper's numbers, invalid ones fail clearly."""

from __future__ import annotations

import pytest

from lenticad.exceptions import ProfileError
from lenticad.profiles import available_profiles, load_profile, resolve_profile_path


@pytest.mark.smoke
def test_shipped_profile_has_the_papers_numbers():
    p = load_profile("objet500_connex")
    assert (p.pixel_pitch_mm, p.scanline_height_mm, p.fov_deg) == (0.5, 2.5, 30.0)
    assert p.clear_refractive_index == 1.47
    assert (p.layer_mm, p.min_feature_mm, p.black_max_thickness_mm) == (0.016, 0.2, 2.1)
    assert p.tray_mm == (490.0, 390.0, 200.0)
    assert (p.clear_name, p.black_name, p.voxel_xy_mm) == ("VeroClear RGD810", "VeroBlackPlus RGD875", 0.042)
    assert min(p.lens_widths_mm) == 1.0 and max(p.lens_widths_mm) == 12.5 and p.no_lens
    # the paper's solve: 13 candidates from 1 to 25 pixels, including 2/5/10/20 views
    assert len(p.candidate_widths_px) == 13
    assert p.candidate_widths_px[0] == 1 and p.candidate_widths_px[-1] == 25
    assert {2, 5, 10, 20} <= set(p.candidate_widths_px)
    assert "objet500_connex" in available_profiles()


GOOD = (resolve_profile_path("objet500_connex")).read_text()


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda t: t.replace("fov_deg = 30.0", "fov_deg = 200.0"), "fov_deg"),
        (lambda t: t.replace("pixel_pitch_mm = 0.5", "pixel_pitch_mm = -0.5"), "pixel_pitch_mm"),
        (
            lambda t: t.replace("clear_refractive_index = 1.47", "clear_refractive_index = 0.9"),
            "clear_refractive_index",
        ),
        (lambda t: t.replace("1.0, 1.5,", "1.0, 1.7,"), "1.7 mm is not a whole number"),
        (lambda t: t.replace("layer_mm = 0.016", ""), "missing field layer_mm"),
        (lambda t: t.replace("layer_mm = 0.016", 'layer_mm = "thin"'), "layer_mm must be a number"),
        (lambda t: t.replace("[materials]", "[materials]\ncolour = 'red'"), "unknown field"),
        (lambda t: t.replace("schema_version = 1", "schema_version = 9"), "schema_version"),
        (lambda t: t.replace("tray_mm = [490.0, 390.0, 200.0]", "tray_mm = [490.0, 390.0]"), "tray_mm"),
        (lambda t: t + "\n[[[broken", "not valid TOML"),
        (lambda t: t.replace("min_width_mm = 1.0", "min_width_mm = 2.0"), "below min_width_mm"),
        (lambda t: t.replace("baffle_mm = 0.2", "baffle_mm = 0.1"), "thinner than min_feature_mm"),
        (lambda t: t.replace('clear_name = "VeroClear RGD810"', ""), "missing field clear_name"),
        (lambda t: t.replace("[tiling]", "[tiles]"), "unknown field"),
        (
            lambda t: t.replace("black_attenuation_per_mm = 2.19", "black_attenuation_per_mm = 0"),
            "black_attenuation_per_mm must be > 0",
        ),
    ],
)
def test_invalid_profiles_name_the_field(tmp_path, edit, message):
    path = tmp_path / "p.toml"
    path.write_text(edit(GOOD))
    with pytest.raises(ProfileError, match=message):
        load_profile(path)


def test_unknown_profile_name():
    with pytest.raises(ProfileError, match="not a .toml file and not a shipped profile"):
        load_profile("no_such_printer")
    with pytest.raises(ProfileError, match="no such file"):
        load_profile("missing.toml")
