"""Layouts survive the disk round trip and bad layout files fail clearly."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lenticad.exceptions import LayoutError
from lenticad.layout import Sampling, load_layout, psnr_db, save_layout
from lenticad.profiles import load_profile
from lenticad.solver import distribute


@pytest.fixture
def layout():
    grid = np.random.default_rng(0).random((7, 5, 30, 3))
    s = Sampling(
        columns=30, rows=5, angular_samples=7, channels=3, pixel_pitch_mm=0.5, scanline_height_mm=2.5, fov_deg=30.0
    )
    return distribute(
        grid, [1, 2, 3, 5], sampling=s, progress=False, profile=load_profile().to_dict(), values="srgb", source="test"
    )


@pytest.mark.smoke
def test_round_trip(tmp_path, layout):
    save_layout(layout, tmp_path)
    meta = json.loads((tmp_path / "layout.json").read_text())
    assert meta["schema_version"] == 1 and meta["sampling"]["print_width_mm"] == 15.0
    assert meta["scanlines"][2]["widths_px"] == layout.scanline_widths(2).tolist()
    back = load_layout(tmp_path / "layout.json")
    assert back.pixels.tobytes() == layout.pixels.tobytes()
    np.testing.assert_array_equal(back.widths, layout.widths)
    assert back.sampling == layout.sampling
    assert back.regular_error == layout.regular_error
    assert back.profile["name"] == "objet500_connex"
    assert back.error == layout.error
    assert [lens.width for lens in back.lenses(1)] == layout.scanline_widths(1).tolist()
    assert sum(back.width_histogram().values()) == layout.widths.size
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "damage,message",
    [
        (lambda d: d.update(schema_version=99), "schema_version 99"),
        (lambda d: d.update(schema="other"), "not a lenticad layout"),
        (lambda d: d["scanlines"][0].update(widths_px=[30]), "disagree"),
        (lambda d: d.pop("sampling"), "missing or invalid field"),
    ],
)
def test_damaged_layouts(tmp_path, layout, damage, message):
    save_layout(layout, tmp_path)
    meta = json.loads((tmp_path / "layout.json").read_text())
    damage(meta)
    (tmp_path / "layout.json").write_text(json.dumps(meta))
    with pytest.raises(LayoutError, match=message):
        load_layout(tmp_path / "layout.json")


def test_missing_files(tmp_path, layout):
    with pytest.raises(LayoutError, match="no such file"):
        load_layout(tmp_path / "layout.json")
    save_layout(layout, tmp_path)
    (tmp_path / "layout.npz").unlink()
    with pytest.raises(LayoutError, match="missing"):
        load_layout(tmp_path)
    (tmp_path / "layout.json").write_text("{not json")
    with pytest.raises(LayoutError, match="not a readable"):
        load_layout(tmp_path)


def test_psnr():
    assert psnr_db(1e-2) == pytest.approx(20.0)
    assert psnr_db(0.0) == float("inf")


def test_saving_a_layout_does_not_hold_its_pixels_twice(tmp_path):
    """layout.npz is written straight to its file: the traced memory of a save stays well below the
    pixels' size (an in-memory buffer and its copy would need about twice it)."""
    import tracemalloc

    from helpers import make_layout

    from lenticad.layout import load_layout, save_layout

    layout = make_layout([[1] * 4000] * 250, seed=3)  # pixels 250 x 4000 x 3 float64: 24 MB
    tracemalloc.start()
    save_layout(layout, tmp_path / "lay")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert layout.pixels.nbytes > 20e6 and peak < 0.8 * layout.pixels.nbytes, (peak, layout.pixels.nbytes)
    assert load_layout(tmp_path / "lay").pixels.tobytes() == layout.pixels.tobytes()
    assert sorted(p.name for p in (tmp_path / "lay").iterdir()) == ["layout.json", "layout.npz"]


@pytest.mark.parametrize(
    "reading, field",
    [
        ({"reverse": "yes"}, "source_reading.reverse"),
        ({"grid": [2], "grid_row": 0, "path": "q.png"}, "source_reading.grid"),
        ({"grid": [2, 3], "grid_row": 2, "path": "q.png"}, "source_reading.grid_row"),
        ({"grid": [2, 3], "grid_row": 1}, "source_reading.path"),
        ("reverse", "source_reading"),
        ({"scale": 0}, "source_reading.scale"),
        ({"background": [0.5, 2.0, 0.0]}, "source_reading.background"),
        ({"filter": "bicubic"}, "source_reading.filter"),
    ],
)
def test_a_hand_edited_source_reading_is_refused_by_field(tmp_path, reading, field):
    from helpers import make_layout

    save_layout(make_layout([[2, 1, 2]] * 2), tmp_path)
    meta = json.loads((tmp_path / "layout.json").read_text())
    meta["source_reading"] = reading
    (tmp_path / "layout.json").write_text(json.dumps(meta))
    with pytest.raises(LayoutError, match=field.replace(".", r"\.")):
        load_layout(tmp_path / "layout.json")
