"""The colour 3MF of a colour print: the clear lenses, the image plane's pixels in colour, the white and the baffles.

The printer software of a colour PolyJet printer (GrabCAD Print) reads a 3MF whose triangles carry colours (the
3MF Materials and Properties extension's colour group) and halftones them itself. ``<stem>_colour.3mf`` holds four
objects of one strip, abutting exactly like the export's clear and black meshes:

* the clear resin (the strip's clear mesh, the same one its STL holds);
* the colour layer (``colour_layer_mm`` under each lens's image surface): one closed shell per run of pixels whose
  layers touch, every triangle of pixel ``i`` coloured with that pixel's colour (its target colour mapped into the
  printer's gamut, :func:`lenticad.fabricate.colour_plane.gamut_mapped`, as sRGB);
* the white layer under it (``white_layer_mm``), the white resin;
* the baffles between scanlines, the black resin.

The three image-plane objects together are the export's black mesh (the image plane and the baffles). Each shell
is the pixel columns of a run extruded over the scanline's content part: in the x-z profile each pixel is a
parallelogram with vertical sides, triangulated between its two sides' vertices (its own corners and its
neighbours' where they meet it), so neighbouring pixels share their edges and the shell is closed and manifold.
For the exact halftone the printer should print, the slice stack (:mod:`lenticad.cad.slices`) is the file to use.
"""

from __future__ import annotations

import ctypes
import uuid
from pathlib import Path

import numpy as np

from ..output import published
from .geometry import PrintGeometry
from .mesh import box_arrays
from .threemf import add_mesh_object
from .tiles import Strip

#: Neighbouring pixels' bands closer than this to touching along one edge are parted by :data:`PART_MM` (a shell
#: that only touches another along an edge is not manifold there)
TOUCH_MM = 1e-6
PART_MM = 1e-4
SNAP_MM = 1e-7  # the grid the bands' corners are put on

Mesh = tuple[np.ndarray, np.ndarray, np.ndarray]  # vertices (V, 3), triangles (F, 3), each triangle's pixel (F,)


def _pixel_triangles(left: list[float], right: list[float]) -> list[tuple[int, int]]:
    """Triangles (CCW in x-z) between a pixel's left side (z values ``left``, ascending) and right side
    (``right``): pairs (side, index) per corner, side 0 left and 1 right, advancing the side whose next vertex is
    lower relative to its side's bottom."""
    i = j = 0
    tris = []
    while i < len(left) - 1 or j < len(right) - 1:
        step_right = i == len(left) - 1 or (j < len(right) - 1 and right[j + 1] - right[0] <= left[i + 1] - left[0])
        if step_right:
            tris.append(((0, i), (1, j), (1, j + 1)))
            j += 1
        else:
            tris.append(((0, i), (1, j), (0, i + 1)))
            i += 1
    return tris


def band_mesh(
    xs: np.ndarray,
    tops_left: np.ndarray,
    tops_right: np.ndarray,
    below: tuple[float, float],
    y: tuple[float, float],
    first_pixel: int = 0,
) -> Mesh:
    """The closed shells of a band under a scanline's image surface: pixels ``xs`` (n+1,) mm with the surface at
    each pixel's left and right edge (n,) each, the band from ``below[0]`` to ``below[1]`` mm under it, extruded
    over ``y`` = (y0, y1). Pixels whose bands overlap (by more than a micrometre) form one shell. Returns vertices,
    triangles (outward) and each triangle's pixel (``first_pixel`` + its index)."""
    a, b = below
    n = tops_left.size
    # on a grid, so that a corner two neighbours share is one number (and no two corners a rounding error apart)
    lo_l, hi_l = _snapped(tops_left - b), _snapped(tops_left - a)
    lo_r, hi_r = _snapped(tops_right - b), _snapped(tops_right - a)
    verts: list[np.ndarray] = []
    tris: list[np.ndarray] = []
    pixel: list[np.ndarray] = []
    offset = 0
    start = 0
    for i in range(1, n + 1):
        if i < n:
            overlap = min(hi_r[i - 1], hi_l[i]) - max(lo_r[i - 1], lo_l[i])
            if overlap > TOUCH_MM:
                continue  # pixel i's band overlaps pixel i-1's: the same shell
            if overlap >= -TOUCH_MM:  # the two only touch, along one edge: part them by a hair (closed shells)
                if lo_l[i] >= lo_r[i - 1]:
                    lo_l[i] = hi_r[i - 1] + PART_MM
                else:
                    hi_l[i] = lo_r[i - 1] - PART_MM
        v, t, p = _run_shell(xs, lo_l, hi_l, lo_r, hi_r, start, i, y)
        verts.append(v)
        tris.append(t + offset)
        pixel.append(p + first_pixel)
        offset += len(v)
        start = i
    return np.concatenate(verts), np.concatenate(tris), np.concatenate(pixel)


def _snapped(z: np.ndarray) -> np.ndarray:
    return np.round(z / SNAP_MM) * SNAP_MM


def _run_shell(xs, lo_l, hi_l, lo_r, hi_r, s: int, e: int, y: tuple[float, float]) -> Mesh:
    """The shell of pixels ``s .. e-1`` (their bands overlapping in turn)."""
    index: dict[tuple[int, float], int] = {}
    points: list[tuple[float, float]] = []

    def vid(k: int, z: float) -> int:
        key = (k, float(z))
        if key not in index:
            index[key] = len(points)
            points.append((float(xs[k]), float(z)))
        return index[key]

    cap: list[tuple[int, int, int]] = []
    owner: list[int] = []
    for i in range(s, e):
        left = {lo_l[i], hi_l[i]}
        if i > s:
            left |= {z for z in (lo_r[i - 1], hi_r[i - 1]) if lo_l[i] < z < hi_l[i]}
        right = {lo_r[i], hi_r[i]}
        if i + 1 < e:
            right |= {z for z in (lo_l[i + 1], hi_l[i + 1]) if lo_r[i] < z < hi_r[i]}
        lz, rz = sorted(left), sorted(right)
        for tri in _pixel_triangles(lz, rz):
            cap.append(tuple(vid(i + side, (lz, rz)[side][k]) for side, k in tri))  # type: ignore[misc]
            owner.append(i)
    cap_arr = np.array(cap, dtype=np.int64)
    own = np.array(owner, dtype=np.int64)
    # the outline: the directed edges no other cap triangle runs back along
    edges = np.concatenate([cap_arr[:, [0, 1]], cap_arr[:, [1, 2]], cap_arr[:, [2, 0]]])
    edge_owner = np.tile(own, 3)
    back = {(int(u), int(v)) for u, v in edges}
    outline = np.array([(u, v) not in back for v, u in edges.tolist()])
    rim, rim_owner = edges[outline], edge_owner[outline]
    p = np.array(points)
    m = len(p)
    y0, y1 = y
    verts = np.concatenate(
        [np.column_stack([p[:, 0], np.full(m, y0), p[:, 1]]), np.column_stack([p[:, 0], np.full(m, y1), p[:, 1]])]
    )
    # a CCW triangle in x-z faces -y: the cap at y0 as it is, the one at y1 reversed; the walls outward
    walls = np.concatenate(
        [
            np.column_stack([rim[:, 1], rim[:, 0], rim[:, 0] + m]),
            np.column_stack([rim[:, 1], rim[:, 0] + m, rim[:, 1] + m]),
        ]
    )
    tris = np.concatenate([cap_arr, cap_arr[:, ::-1] + m, walls])
    return verts, tris, np.concatenate([own, own, rim_owner, rim_owner])


def image_plane_meshes(
    geom: PrintGeometry, strip: Strip, colour_mm: float, white_mm: float
) -> tuple[Mesh, Mesh, tuple[np.ndarray, np.ndarray]]:
    """The strip's colour layer and white layer (each triangle's pixel as ``row * n + column``) and its baffles
    (vertices, triangles)."""
    src = geom.source
    colour, white = [], []
    boxes = []
    for r in range(strip.row_start, strip.row_end):
        xs, left, right = src.image_tops(r)
        n = left.size
        c0, c1 = (int(c) for c in src.cuts[r - src.row0, strip.column : strip.column + 2])
        y0 = src.margin_mm + r * src.scanline_mm
        last = r == src.total_rows - 1
        y_end = y0 + src.scanline_mm - (0.0 if last else src.baffle_mm)
        sl = slice(c0, c1)
        xs_t = xs[c0 : c1 + 1]
        colour.append(band_mesh(xs_t, left[sl], right[sl], (0.0, colour_mm), (y0, y_end), r * n + c0))
        white.append(band_mesh(xs_t, left[sl], right[sl], (colour_mm, colour_mm + white_mm), (y0, y_end), r * n + c0))
        if not last:
            boxes.append(((float(xs_t[0]), y_end, src.base_mm), (float(xs_t[-1]), y0 + src.scanline_mm, src.z_baffle)))
    return _joined(colour), _joined(white), _boxes(boxes)


def _joined(meshes: list[Mesh]) -> Mesh:
    offsets = np.cumsum([0] + [len(v) for v, _, _ in meshes[:-1]])
    return (
        np.concatenate([v for v, _, _ in meshes]),
        np.concatenate([t + o for (_, t, _), o in zip(meshes, offsets, strict=True)]),
        np.concatenate([p for _, _, p in meshes]),
    )


def _boxes(boxes: list) -> tuple[np.ndarray, np.ndarray]:
    """Closed outward meshes of axis-aligned boxes ((lo, hi) each)."""
    if not boxes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    meshes = [box_arrays(lo, hi) for lo, hi in boxes]
    return np.concatenate([v for v, _ in meshes]), np.concatenate([t + 8 * k for k, (_, t) in enumerate(meshes)])


def pixel_srgb8(pixels_linear: np.ndarray, profile) -> np.ndarray:
    """(rows·n, 3) uint8 each pixel's colour as the colour 3MF gives it: the nearest colour the printer can print,
    media-relative (the printer's white is (255, 255, 255)), sRGB-encoded."""
    from ..color import linear_to_srgb
    from ..fabricate.colour_plane import gamut_mapped

    mapped, _ = gamut_mapped(pixels_linear, profile)
    return np.round(np.clip(linear_to_srgb(mapped), 0.0, 1.0) * 255).astype(np.uint8).reshape(-1, 3)


def write_colour_3mf(
    path: Path,
    clear: tuple[np.ndarray, np.ndarray],
    geom: PrintGeometry,
    strip: Strip,
    profile,
    pixels_linear: np.ndarray,
) -> dict:
    """Write the strip's colour 3MF (see the module docstring) to ``path``; returns each object's triangle count
    and how many colours the colour group holds."""
    import lib3mf

    colour = profile.colour
    col_mesh, white_mesh, baffles = image_plane_meshes(geom, strip, colour.colour_layer_mm, colour.white_layer_mm)
    srgb = pixel_srgb8(pixels_linear, profile)
    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    model.SetUnit(lib3mf.ModelUnit.MilliMeter)
    ident = lambda *parts: str(uuid.uuid5(uuid.NAMESPACE_URL, "lenticad:" + ":".join(parts)))  # noqa: E731
    model.SetBuildUUID(ident(path.name, "build"))
    base = model.AddBaseMaterialGroup()
    by_role = {m.role: m for m in colour.materials}
    black = next(m for m in colour.materials if m.name == profile.black_name)
    objects = {
        "clear": (by_role["clear"], clear),
        "white": (by_role["white"], white_mesh[:2]),
        "baffles": (black, baffles),
    }
    counts: dict[str, int] = {}
    for key, (material, (verts, tris)) in objects.items():
        if len(tris) == 0:
            continue
        idx = base.AddMaterial(material.name, w.RGBAToColor(*material.rgb_code, 255))
        uuids = (ident(path.name, key), ident(path.name, key, "item"))
        add_mesh_object(model, w, f"{key} ({material.name})", (verts, tris), (base.GetResourceID(), idx), uuids)
        counts[key] = int(len(tris))
    # the colour layer: each pixel's triangles carry its colour
    verts, tris, pixel = col_mesh
    group = model.AddColorGroup()
    used, inverse = np.unique(srgb[pixel], axis=0, return_inverse=True)
    ids = np.array([group.AddColor(w.RGBAToColor(int(r), int(g), int(b), 255)) for r, g, b in used], dtype=np.uint32)
    uuids = (ident(path.name, "colour"), ident(path.name, "colour", "item"))
    prop = (group.GetResourceID(), int(ids[0]))
    obj = add_mesh_object(model, w, "colour layer (pixels in colour)", (verts, tris), prop, uuids)
    props = np.empty((len(tris), 4), dtype=np.uint32)
    props[:, 0] = group.GetResourceID()
    props[:, 1:] = ids[inverse.reshape(-1)][:, None]
    buf = (lib3mf.TriangleProperties * len(props)).from_buffer(props)
    w.checkError(obj, w.lib.lib3mf_meshobject_setalltriangleproperties(obj._handle, ctypes.c_uint64(len(props)), buf))
    counts["colour"] = int(len(tris))
    with published(path, path.with_suffix(path.suffix + ".tmp")) as tmp:
        model.QueryWriter("3mf").WriteToFile(str(tmp))
    return {"triangles": counts, "colours": int(len(used))}
