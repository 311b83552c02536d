"""The voxel slice stack of a colour print: re-voxelised from the exported meshes independently, its slices agree
with them; every pixel is a palette colour or empty; its colour layers hold exactly the designed halftone."""

from __future__ import annotations

import hashlib
import json
import zipfile

import numpy as np
import pytest
from helpers import read_slice_stack, read_stl_triangles, voxelise

from lenticad import load_profile
from lenticad.cad.slices import raster
from lenticad.fabricate.colour_plane import halftone_stacks, layout_linear_rgb, palette_of, stack_layers

PROFILE = load_profile("polyjet_colour")


@pytest.fixture(scope="module")
def sliced(colour_print):
    """The small colour print (conftest) with its slice stack read back: (layout, manifest, folder, slices (K, ny,
    nx, 4), the stack's manifest, each voxel's palette code)."""
    layout, manifest, out = colour_print
    vol, record = read_slice_stack(out / manifest["strips"][0]["files"]["slices"]["path"])
    return layout, manifest, out, vol, record, _codes(vol, record)


def _rgba32(vol: np.ndarray) -> np.ndarray:
    """(K, ny, nx) each voxel's RGBA as one uint32."""
    return np.ascontiguousarray(vol).view(np.uint32)[..., 0]


def _codes(vol: np.ndarray, record: dict) -> np.ndarray:
    """(K, ny, nx) each voxel's palette code (-1: empty, -2: a colour that is not in the palette)."""
    rgba = np.array([[*p["rgb_code"], 255] for p in record["palette"]], dtype=np.uint8)
    keys = rgba.view(np.uint32)[:, 0]
    flat = _rgba32(vol)
    out = np.full(flat.shape, -2, dtype=np.int64)
    out[vol[..., 3] == 0] = -1
    for i, key in enumerate(keys):
        out[flat == key] = i
    return out


def _classes(codes: np.ndarray, record: dict) -> np.ndarray:
    """(K, ny, nx) 0 empty, 1 clear, 2 any other resin (the image plane and the baffles: the black mesh)."""
    clear = next(p["code"] for p in record["palette"] if p["role"] == "clear")
    return np.where(codes < 0, 0, np.where(codes == clear, 1, 2))


def test_the_slices_agree_with_the_meshes_voxelised_independently(sliced):
    _, manifest, out, vol, record, codes = sliced
    files = manifest["strips"][0]["files"]
    clear, black = (read_stl_triangles(out / files[f"stl_{m}"]["path"]) for m in ("clear", "black"))
    nx, ny = record["size_px"]
    v, layer = record["voxel_xy_mm"], record["layer_mm"]
    x0, y0, _ = record["origin_mm"]
    x = x0 + (np.arange(nx) + 0.5) * v
    z = (np.arange(record["slices"]) + 0.5) * layer
    classes = _classes(codes, record)
    agree = total = 0
    for j in range(ny):
        y = y0 + (j + 0.5) * v
        meshed = np.where(voxelise(black, x, y, z), 2, np.where(voxelise(clear, x, y, z), 1, 0))
        in_slices = classes[:, ny - 1 - j]  # PNG row 0 is the largest y
        agree += int((meshed == in_slices).sum())
        total += meshed.size
    assert total == classes.size
    assert agree / total >= 0.999, f"{agree / total:.5f} of the voxels agree"
    # the print is there at all: lenses, image plane and baffles fill a good part of the grid
    assert (classes == 2).mean() > 0.005 and (classes == 1).mean() > 0.3


def test_every_slice_is_the_same_size_and_every_pixel_one_palette_colour_or_empty(sliced):
    _, manifest, out, vol, record, codes = sliced
    assert vol.shape[0] == record["slices"] and vol.shape[1:3] == tuple(record["size_px"][::-1])
    assert record["slices"] * record["layer_mm"] >= manifest["print_mm"]["height"] > (record["slices"] - 1) * 0.027
    assert len({tuple(p["rgb_code"]) for p in record["palette"]}) == len(record["palette"])
    assert not (codes == -2).any(), "a voxel whose colour is no resin's"
    assert np.all(_rgba32(vol)[codes == -1] == 0)  # empty: transparent black
    with zipfile.ZipFile(out / manifest["strips"][0]["files"]["slices"]["path"]) as zf:
        names = [n for n in zf.namelist() if n.endswith(".png")]
        assert names == [f"slice_{k:05d}.png" for k in range(record["slices"])]
        assert [hashlib.sha256(zf.read(n)).hexdigest() for n in names] == record["sha256"]
        assert json.loads(zf.read("manifest.json")) == record
    assert record["voxel_xy_mm"] == PROFILE.voxel_xy_mm and record["layer_mm"] == PROFILE.layer_mm


def test_the_colour_layers_hold_the_designed_halftone(sliced):
    layout, _, _, vol, record, code = sliced
    colour = PROFILE.colour
    palette, stacks = palette_of(colour, PROFILE.layer_mm)
    designed, _ = halftone_stacks(layout_linear_rgb(layout), PROFILE)  # (rows * h, m)
    names = [p["name"] for p in record["palette"]]
    halftone = [names.index(m.name) for m in colour.halftone_materials]
    # a voxel column's colour layer: the layers of halftone resins above its topmost white-layer voxel... read
    # from the top of the plane down: the four voxels over the white, where the white layer begins
    v = record["voxel_xy_mm"]
    x0, y0, _ = record["origin_mm"]
    i0 = int(round((PROFILE.margin_mm - x0) / v))  # the grid's column of the pixels' first voxel column
    h = designed.shape[0] // layout.rows
    order = stack_layers(colour, stacks)
    checked = 0
    for r in range(layout.rows):
        for q in (5, 30, 50):  # voxel rows inside the scanline's content part
            y = PROFILE.margin_mm + (r + (q + 0.5) / h) * PROFILE.scanline_height_mm
            j = vol.shape[1] - 1 - int(np.floor((y - y0) / v))
            for col in range(0, designed.shape[1], 7):
                column = code[:, j, i0 + col][::-1]  # top layer first
                is_ht = np.isin(column, halftone)
                first = int(np.argmax(is_ht & (column != halftone[-1]) | (column == halftone[-1])))
                seen = column[first : first + order.shape[1]]
                expect = np.array(halftone)[order[designed[r * h + q, col]]]
                if column[first] == halftone[-1] and expect[0] != halftone[-1]:
                    raise AssertionError(f"row {r}, column {col}: no colour layer over the white")
                np.testing.assert_array_equal(seen, expect)
                checked += 1
    assert checked > 100


def test_raster_is_even_odd_over_the_polygons_edges():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    tri = np.array([[3.0, 0.0], [5.0, 0.0], [3.0, 2.0]])
    x, z = np.linspace(-0.93, 5.97, 70), np.linspace(0.05, 1.95, 20)  # no point on an edge
    got = raster([square, tri], z, x)
    expect = ((x[None] > 0) & (x[None] < 2) & (z[:, None] < 1)) | ((x[None] > 3) & (x[None] - 3 < 2 - z[:, None]))
    np.testing.assert_array_equal(got, expect)


def test_the_stack_is_the_same_bytes_written_in_one_part_or_in_several(colour_print, tmp_path):
    from lenticad.cad.export import prepare
    from lenticad.cad.slices import join_slice_parts, strip_grid, write_slice_part
    from lenticad.fabricate.colour_plane import voxel_rows_per_scanline

    layout, manifest, out = colour_print
    fab = prepare(layout, PROFILE)
    strip = fab.strips[0]
    stack, _ = halftone_stacks(fab.pixels_linear, PROFILE, rows=(strip.row_start, strip.row_end))
    layers = strip_grid(fab.geometry, strip, PROFILE).layers
    cuts = [0, 7, layers // 2, layers]  # a part shorter than the rasteriser's chunk of layers, and two long ones
    parts = []
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
        path = tmp_path / f"part{k}.zip"
        parts.append(
            (
                path,
                write_slice_part(path, fab.geometry, strip, PROFILE, stack, voxel_rows_per_scanline(PROFILE), (a, b)),
            )
        )
    join_slice_parts(tmp_path / "joined.zip", parts, fab.geometry, strip, PROFILE)
    exported = out / manifest["strips"][0]["files"]["slices"]["path"]
    assert (tmp_path / "joined.zip").read_bytes() == exported.read_bytes()
    assert not any(p.exists() for p, _ in parts)  # the parts are removed once joined
