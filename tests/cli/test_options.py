"""cli/options: the shared options' parsers and the scene-driven defaults, each mistake naming its flag."""

from __future__ import annotations

import pytest
from helpers import SAMPLES

from lenticad.cli import options
from lenticad.exceptions import ParameterError

SCENES = SAMPLES / "scenes"


def test_parsers_read_what_the_help_shows():
    assert options.parse_widths("1, 2,5,10") == [1, 2, 5, 10] and options.parse_widths(None) is None
    assert options.parse_path("-120,120") == (-120.0, 120.0)
    assert options.parse_zone("400-2000") == (400.0, 2000.0) and options.parse_zone("400,2000") == (400.0, 2000.0)


@pytest.mark.parametrize(
    "parse, text, flag",
    [
        (options.parse_widths, "1,two", "--widths-px"),
        (options.parse_widths, "0,2", "--widths-px"),
        (options.parse_path, "120", "--viewer-path-mm"),
        (options.parse_zone, "near-far", "--viewing-zone-mm"),
    ],
)
def test_a_bad_value_names_its_flag(parse, text, flag):
    with pytest.raises(ParameterError, match=flag):
        parse(text)


def test_a_scene_gives_the_viewer_and_refuses_a_second_one():
    scene = next(SCENES.glob("*.toml"))
    distance, path = options.viewer_of_scene(scene, None, None, "optics")
    assert distance > 0 and len(path.split(",")) == 2
    assert options.viewer_of_scene(None, 600.0, "-1,1", "optics") == (600.0, "-1,1")
    with pytest.raises(ParameterError, match="--scene"):
        options.viewer_of_scene(scene, 600.0, None, "optics")
    with pytest.raises(ParameterError, match="pinhole"):
        options.viewer_of_scene(scene, None, None, "pinhole")


def test_the_scanline_check_and_the_crossing_follow_the_scene():
    scene = next(SCENES.glob("*.toml"))
    assert options.check_scene_of(None, None, None) is None  # no scene: no check
    assert options.check_scene_of(scene, None, None) is not None  # a scene: checked by default
    assert options.check_scene_of(scene, None, 5) is None and options.check_scene_of(scene, False, None) is None
    with pytest.raises(ParameterError, match="--scene"):
        options.check_scene_of(None, True, None)
    with pytest.raises(ParameterError, match="--regular-px"):
        options.check_scene_of(scene, True, 5)
    assert options.crossing_of_scene(None, None) is True and options.crossing_of_scene(scene, False) is False
