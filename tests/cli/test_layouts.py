"""cli/layouts: a layout's recorded input found from here or beside the layout, and the profile it was made for."""

from __future__ import annotations

import dataclasses

from helpers import make_layout

from lenticad.cli.layouts import _find_source, _profile_for
from lenticad.profiles import load_profile


def test_the_input_is_found_as_recorded_or_beside_the_layout(tmp_path, monkeypatch):
    (tmp_path / "print").mkdir()
    (tmp_path / "print" / "views").mkdir()
    layout_path = tmp_path / "print" / "layout.npz"
    monkeypatch.chdir(tmp_path)
    assert _find_source("views", layout_path) == (tmp_path / "print" / "views")  # beside the layout
    assert _find_source(str(tmp_path / "print" / "views"), layout_path) == tmp_path / "print" / "views"
    assert _find_source("print/views", layout_path).resolve() == tmp_path / "print" / "views"  # from here
    assert _find_source("gone", layout_path) is None and _find_source("", layout_path) is None


def test_the_profile_is_the_one_named_else_the_recorded_one():
    shipped = load_profile()
    recorded = dataclasses.replace(shipped, layer_mm=shipped.layer_mm * 2)
    layout = dataclasses.replace(make_layout([[2, 2]]), profile=recorded.to_dict())
    assert _profile_for(layout, None).layer_mm == recorded.layer_mm
    assert _profile_for(layout, "objet500_connex").layer_mm == shipped.layer_mm
    assert _profile_for(dataclasses.replace(layout, profile=None), None).layer_mm == shipped.layer_mm
