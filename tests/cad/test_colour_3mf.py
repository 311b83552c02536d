"""The colour 3MF of a colour print, read back with lib3mf: clear, colour layer, white and baffles abut as the black
mesh; every pixel's triangles carry its colour; every band shell is closed whatever the image surface's steps."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import read_stl_triangles, weld_counts
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad import load_profile
from lenticad.cad.colour_3mf import PART_MM, band_mesh
from lenticad.color import linear_to_srgb
from lenticad.fabricate.colour_plane import gamut_mapped, layout_linear_rgb

PROFILE = load_profile("polyjet_colour")


def _read_3mf(path):
    """{object name: (vertices, triangles, per-triangle sRGB or None)} read with lib3mf."""
    import lib3mf

    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(path))
    out = {}
    it = model.GetMeshObjects()
    while it.MoveNext():
        obj = it.GetCurrentMeshObject()
        verts = np.array([v.Coordinates[0:3] for v in obj.GetVertices()], dtype=np.float64)
        tris = np.array([t.Indices[0:3] for t in obj.GetTriangleIndices()], dtype=np.int64)
        colours = None
        props = obj.GetAllTriangleProperties()
        if props and model.GetPropertyTypeByID(props[0].ResourceID) == lib3mf.PropertyType.Colors:
            group = model.GetColorGroupByID(props[0].ResourceID)
            colours = np.array([[(c := group.GetColor(p.PropertyIDs[0])).Red, c.Green, c.Blue] for p in props])
        out[obj.GetName()] = (verts, tris, colours)
    return out


def test_the_colour_3mf_holds_the_print_with_every_pixel_in_its_colour(colour_print):
    layout, manifest, out = colour_print
    files = manifest["strips"][0]["files"]
    objects = _read_3mf(out / files["colour_3mf"]["path"])
    assert set(objects) == {
        "clear (VeroUltraClear)",
        "white (VeroPureWhite)",
        "baffles (VeroBlackPlus)",
        "colour layer (pixels in colour)",
    }
    for name, (verts, tris, _) in objects.items():
        bad, winding, zero, volume = weld_counts(verts, tris)
        assert (bad, winding, zero) == (0, 0, 0), name
        assert volume > 0, name
    # colour layer, white and baffles are the black mesh's solid; the clear is the clear mesh's
    black = read_stl_triangles(out / files["stl_black"]["path"])
    black_volume = weld_counts(black.reshape(-1, 3), np.arange(3 * len(black)).reshape(-1, 3))[3]
    plane = sum(weld_counts(*objects[k][:2])[3] for k in objects if not k.startswith("clear"))
    assert abs(plane - black_volume) < 1e-4 * black_volume
    colour_volume = weld_counts(*objects["colour layer (pixels in colour)"][:2])[3]
    pixels_area = layout.rows * layout.sampling.columns * PROFILE.pixel_pitch_mm * PROFILE.scanline_height_mm
    content = pixels_area - (layout.rows - 1) * layout.sampling.columns * PROFILE.pixel_pitch_mm * PROFILE.baffle_mm
    assert abs(colour_volume - content * PROFILE.colour.colour_layer_mm) < 1e-6 * colour_volume
    # each top triangle's colour is its pixel's, the one under its centre; an in-gamut pixel's own sRGB colour
    verts, tris, colours = objects["colour layer (pixels in colour)"]
    assert len(np.unique(colours, axis=0)) > 20
    a, b, c = (verts[tris[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    top = normal[:, 2] > 0.5 * np.linalg.norm(normal, axis=1)  # the pixels' faces towards the lenses
    assert top.sum() >= 2 * layout.rows * layout.sampling.columns
    tris, colours = tris[top], colours[top]
    centre = verts[tris].mean(axis=1)
    row = np.floor((centre[:, 1] - PROFILE.margin_mm) / PROFILE.scanline_height_mm).astype(int)
    col = np.floor((centre[:, 0] - PROFILE.margin_mm) / PROFILE.pixel_pitch_mm).astype(int)
    linear = layout_linear_rgb(layout)
    mapped, moved = gamut_mapped(linear, PROFILE)
    expect = np.round(linear_to_srgb(mapped) * 255)[row, col]
    np.testing.assert_allclose(colours, expect, atol=1)
    inside = ~moved[row, col]
    assert inside.sum() >= 20  # some pixels in the gamut: their colour is the light field's own
    srgb = np.round(linear_to_srgb(linear) * 255)
    np.testing.assert_allclose(colours[inside], srgb[row, col][inside], atol=1.01)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(-6, 6), min_size=1, max_size=12),
    st.lists(st.integers(-3, 3), min_size=12, max_size=12),
    st.integers(1, 8),
)
def test_a_band_is_closed_shells_of_the_pixels_volume_whatever_the_steps(steps, slants, depth_layers):
    """Pixel tops step by whole 27 µm layers and slant; the band (``depth_layers`` layers deep) is closed,
    consistently wound, without slivers, and holds each pixel's parallelogram (but for the hair by which pixels
    that only touch along an edge are parted)."""
    n = len(steps)
    xs = 2.0 + 0.5 * np.arange(n + 1)
    left = 3.0 + 0.027 * np.cumsum(steps)
    right = left + 0.027 * np.array(slants[:n]) / 3
    band = (0.1, 0.1 + 0.027 * depth_layers)
    verts, tris, pixel = band_mesh(xs, left, right, band, (1.0, 3.5), first_pixel=7)
    bad, winding, zero, volume = weld_counts(verts, tris)
    assert (bad, winding, zero) == (0, 0, 0)
    hair = n * 0.5 * PART_MM * 0.5 * 2.5  # at most a sliver of every pixel: half its width times the hair
    np.testing.assert_allclose(volume, n * 0.5 * (band[1] - band[0]) * 2.5, rtol=1e-9, atol=hair)
    assert set(pixel.tolist()) == set(range(7, 7 + n))


def test_every_mesh_of_the_colour_print_passes_the_shared_mesh_check(colour_print):
    import subprocess
    import sys

    from helpers import ROOT

    tool = ROOT.parent / "shared" / "tools" / "mesh_check.py"
    if not tool.is_file():
        pytest.skip(f"{tool} is absent (the project's ../shared folder is not beside this checkout)")
    _, _, out = colour_print
    meshes = sorted(str(p) for p in out.iterdir() if p.suffix in (".stl", ".3mf"))
    assert any(m.endswith("_colour.3mf") for m in meshes)
    done = subprocess.run([sys.executable, str(tool), *meshes], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("ok ") >= 4 + 2 + 3  # the colour 3MF's four objects, the 3MF's two, three STLs
