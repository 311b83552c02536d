"""The voxel slice stack of a colour print, for GrabCAD Voxel Print: one PNG per printer layer.

A colour PolyJet printer places one resin per voxel: ``voxel_xy_mm`` in x and y, one ``layer_mm`` layer in z. The
slice stack says which, layer by layer, so the printer software builds exactly the halftone lenticad designed
(:mod:`lenticad.fabricate.colour_plane`) instead of halftoning the colour 3MF itself. Each strip of the print gets
one zip, ``<stem>_slices.zip``: ``slice_00000.png`` .. (bottom layer first), every PNG the same size, every pixel
one resin's ``rgb_code`` from the profile's ``[colour]`` materials with alpha 255, or fully transparent where
nothing is printed; and ``manifest.json`` (the grid's origin and pitch, the layer, the palette, the slice count
and each slice's sha256).

The grid: voxel column ``i`` spans ``x0 + i·v .. x0 + (i+1)·v`` with ``x0`` on the pixels' grid (the colour plane's
voxel columns, from the pixel area's left edge), voxel row ``j`` spans ``y0 + j·v ..`` on a grid from the print's
front edge (``y = 0``), layer ``k`` spans ``k·L .. (k+1)·L`` from the build plate; a voxel takes the material at
its centre. Image row 0 of a PNG is the strip's far edge (largest y), column 0 its smallest x: a slice as seen
from above. The material comes from the same exact profiles the meshes are swept from (arcs sampled finer than
the printer resolves), the colour layer's resins from each voxel column's stack, top layer first
(:func:`lenticad.fabricate.colour_plane.stack_layers`), the white below it, the baffles black.

Slices are made and written one at a time, the profiles rasterised a few layers at a time: memory stays within a
few slices' size whatever the print's height (``benchmarks/bench_colour_export.py`` measures it).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError
from ..output import published
from .geometry import BLACK, CLEAR, PrintGeometry, margin_boxes
from .mesh import face_polygon
from .tiles import Strip

SLICES_SCHEMA_VERSION = 1
#: Chordal tolerance of the lens arcs when the profiles are rasterised: far below a voxel (42 µm)
RASTER_TOLERANCE_MM = 1e-4
#: Layers rasterised at once (memory: this many layers of every scanline of the strip, a byte per voxel)
LAYER_CHUNK = 16
EMPTY = 255  # the code of a voxel where nothing is printed
ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # every entry's date: the same print gives the same bytes


@dataclass(frozen=True)
class VoxelGrid:
    """A strip's voxels: ``nx`` columns from ``x0_mm``, ``ny`` rows from ``y0_mm``, ``layers`` layers from z = 0,
    ``voxel_mm`` in x and y and ``layer_mm`` in z; ``pixel_column0`` is the colour plane's voxel column of column 0
    (negative over the left margin)."""

    x0_mm: float
    y0_mm: float
    voxel_mm: float
    layer_mm: float
    nx: int
    ny: int
    layers: int
    pixel_column0: int

    def x_centres(self) -> np.ndarray:
        """(nx,) x of every voxel column's centre."""
        return self.x0_mm + (np.arange(self.nx) + 0.5) * self.voxel_mm

    def y_centres(self) -> np.ndarray:
        """(ny,) y of every voxel row's centre."""
        return self.y0_mm + (np.arange(self.ny) + 0.5) * self.voxel_mm

    def z_centres(self) -> np.ndarray:
        """(layers,) z of every layer's centre."""
        return (np.arange(self.layers) + 0.5) * self.layer_mm


def _centres_in(lo: float, hi: float, origin: float, pitch: float) -> tuple[int, int]:
    """The voxel indices ``a .. b - 1`` (on a grid from ``origin``) whose centre lies in ``[lo, hi)``."""
    return math.ceil((lo - origin) / pitch - 0.5 - 1e-9), math.ceil((hi - origin) / pitch - 0.5 - 1e-9)


def strip_grid(geom: PrintGeometry, strip: Strip, profile) -> VoxelGrid:
    """The voxel grid of one strip: every voxel whose centre lies in the strip's bounding box (its tile's widest x
    extent, its y range), up to the print's top."""
    v, layer = float(profile.voxel_xy_mm), float(profile.layer_mm)
    src, xp = geom.source, geom.x_pixels
    rows = range(strip.row_start, strip.row_end)
    xa = 0.0 if strip.column == 0 else min(src.x_range(r, strip.column)[0] for r in rows)
    xb = geom.width_mm if strip.column == geom.columns - 1 else max(src.x_range(r, strip.column)[1] for r in rows)
    i0, i1 = _centres_in(xa, xb, xp, v)
    j0, j1 = _centres_in(strip.y0, strip.y1, 0.0, v)
    layers = math.ceil(geom.z_top / layer - 1e-9)
    return VoxelGrid(xp + i0 * v, j0 * v, v, layer, i1 - i0, j1 - j0, layers, i0)


def raster(polygons: list[np.ndarray], z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(K, N) whether each point (``x[n]``, ``z[k]``) lies inside the union of ``polygons`` (each (V, 2), x-z,
    closed implicitly; their interiors disjoint): even-odd over the crossings of every edge with each row z,
    an edge counted over ``min(z0, z1) <= z < max(z0, z1)``."""
    K, N = z.size, x.size
    if not polygons or K == 0:
        return np.zeros((K, N), dtype=bool)
    p0 = np.concatenate(polygons)
    p1 = np.concatenate([np.roll(p, -1, axis=0) for p in polygons])
    lo, hi = np.minimum(p0[:, 1], p1[:, 1]), np.maximum(p0[:, 1], p1[:, 1])
    ka, kb = np.searchsorted(z, lo, side="left"), np.searchsorted(z, hi, side="left")
    counts = kb - ka
    edge = np.repeat(np.arange(p0.shape[0]), counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    k = ka[edge] + np.arange(edge.size) - start
    a, b = p0[edge], p1[edge]
    xc = a[:, 0] + (z[k] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    span = float(max(np.abs(x).max(initial=0.0), np.abs(xc).max(initial=0.0))) * 4 + 1.0
    keys = np.sort(k * span + xc)  # the crossings layer by layer, left to right
    before = np.searchsorted(keys, (np.arange(K) * span)[:, None] + x[None, :])  # crossings before each point
    first = np.searchsorted(keys, np.arange(K) * span)[:, None]  # ... of earlier layers
    return ((before - first) % 2).astype(bool)


@dataclass
class _Slab:
    """One slab of one scanline of the strip: ``y0 .. y1``, its clear and black polygons, and (content slabs)
    its scanline's image surface ``top`` (nx,) at each voxel column."""

    y0: float
    y1: float
    clear: list[np.ndarray]
    black: list[np.ndarray]
    row: int
    top: np.ndarray | None


def _strip_slabs(geom: PrintGeometry, strip: Strip, x: np.ndarray) -> list[_Slab]:
    src = geom.source
    out = []
    for r in range(strip.row_start, strip.row_end):
        xs, left, right = src.image_tops(r)
        p = np.clip(np.floor((x - xs[0]) / src.pitch_mm).astype(np.int64), 0, left.size - 1)
        top = left[p] + (x - xs[p]) / src.pitch_mm * (right[p] - left[p])
        for i, slab in enumerate(src.build(r, strip.column).slabs):
            polys = {CLEAR: [], BLACK: []}
            for face in slab.faces:
                polys[face.material].append(face_polygon(face, RASTER_TOLERANCE_MM)[0])
            out.append(_Slab(slab.y0, slab.y1, polys[CLEAR], polys[BLACK], r, top if i == 0 else None))
    return out


def slice_palette(profile) -> tuple[list[dict], np.ndarray, int, int, list[int]]:
    """The slice stack's palette: (entries {name, role, rgb_code}, (M+1, 4) RGBA of each code with the
    transparent empty code last, the code of the clear, of the baffles' black, and of each halftone material)."""
    colour = profile.colour
    materials = list(colour.materials)
    names = [m.name for m in materials]
    if profile.black_name not in names:
        raise ParameterError(
            f"print profile {profile.name!r}: the baffles' resin {profile.black_name!r} ([materials] black_name) is "
            f"not among its [colour] materials {names}"
        )
    rgba = np.zeros((256, 4), dtype=np.uint8)  # every code not a material (EMPTY among them) is transparent
    for i, m in enumerate(materials):
        rgba[i] = (*m.rgb_code, 255)
    entries = [
        {"code": i, "name": m.name, "role": m.role, "rgb_code": list(m.rgb_code)} for i, m in enumerate(materials)
    ]
    halftone = [names.index(m.name) for m in colour.halftone_materials]
    clear = names.index(colour.clear.name)
    return entries, rgba, clear, names.index(profile.black_name), halftone


def write_slice_part(
    path: Path,
    geom: PrintGeometry,
    strip: Strip,
    profile,
    stack: np.ndarray,
    stack_rows: int,
    layers: tuple[int, int] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Write slices ``layers`` = (k0, k1) (default: all) of the strip's slice stack into the zip ``path`` (no
    manifest: :func:`join_slice_parts` joins the parts); returns their sha256 in order and their PNG bytes.

    ``stack`` (R·h, m) uint8 is the halftone of the strip's scanlines (:func:`~lenticad.fabricate.colour_plane.
    halftone_stacks` of rows ``strip.row_start .. strip.row_end``), ``stack_rows`` = h its voxel rows per scanline;
    ``progress(done, total)`` follows the slices."""
    from ..fabricate.colour_plane import palette_of, stack_layers

    colour = profile.colour
    grid = strip_grid(geom, strip, profile)
    k_first, k_end = (0, grid.layers) if layers is None else layers
    x, y, z = grid.x_centres(), grid.y_centres(), grid.z_centres()
    slabs = _strip_slabs(geom, strip, x)
    _, rgba, clear_code, black_code, halftone_codes = slice_palette(profile)
    _, stacks = palette_of(colour, profile.layer_mm)
    resin_of = np.asarray(halftone_codes, dtype=np.uint8)[stack_layers(colour, stacks)]  # (S, L) code per layer
    n_colour = resin_of.shape[1]
    white_code = halftone_codes[[m.role for m in colour.halftone_materials].index("white")]
    c_mm = float(colour.colour_layer_mm)
    # each voxel row's slab (-1: a margin row) and, in a content slab, its row of the halftone
    y_lo = np.array([s.y0 for s in slabs])
    which = np.searchsorted(y_lo, y, side="right") - 1
    inside = (which >= 0) & (y < np.array([s.y1 for s in slabs])[np.maximum(which, 0)])
    which = np.where(inside, which, -1)
    scan_mm = geom.scanline_mm
    row_of = np.array([s.row for s in slabs])[np.maximum(which, 0)]
    offset = y - (geom.margin_mm + row_of * scan_mm)
    h_row = (row_of - strip.row_start) * stack_rows + np.minimum(stack_rows - 1, (offset / (scan_mm / stack_rows)))
    h_row = h_row.astype(np.int64)
    content = np.array([s.top is not None for s in slabs])[np.maximum(which, 0)] & (which >= 0)
    cols = np.arange(grid.nx) + grid.pixel_column0
    in_pixels = (cols >= 0) & (cols < stack.shape[1])
    tops = np.stack([s.top if s.top is not None else np.zeros(grid.nx) for s in slabs])  # (slabs, nx)
    boxes = margin_boxes(geom, strip)
    rows = which >= 0  # the voxel rows in a slab (the rest are margin rows)
    sel = which[rows]
    digests, raw = [], 0
    path = Path(path)
    with published(path, path.with_name(f".{path.name}.tmp")) as tmp, zipfile.ZipFile(tmp, "w") as zf:
        for k0 in range(k_first, k_end, LAYER_CHUNK):
            zk = z[k0 : min(k_end, k0 + LAYER_CHUNK)]
            clear = np.stack([raster(s.clear, zk, x) for s in slabs])  # (slabs, K, nx)
            black = np.stack([raster(s.black, zk, x) for s in slabs])
            for dk, zc in enumerate(zk):
                code = np.full((grid.ny, grid.nx), EMPTY, dtype=np.uint8)
                code[rows] = np.where(clear[sel, dk], clear_code, EMPTY)
                blk = np.zeros((grid.ny, grid.nx), dtype=bool)
                blk[rows] = black[sel, dk]
                code[blk & ~content[:, None]] = black_code  # the baffles
                plane = blk & content[:, None]
                if plane.any():
                    jj, ii = np.nonzero(plane)
                    depth = tops[which[jj], ii] - zc
                    layer = np.floor(depth / profile.layer_mm + 1e-9).astype(np.int64)
                    colour_voxel = (depth < c_mm - 1e-9) & in_pixels[ii]
                    vals = np.full(jj.size, white_code, dtype=np.uint8)
                    cj, ci = jj[colour_voxel], ii[colour_voxel]
                    vals[colour_voxel] = resin_of[
                        stack[h_row[cj], cols[ci]], np.clip(layer[colour_voxel], 0, n_colour - 1)
                    ]
                    code[jj, ii] = vals
                for box in boxes:
                    if box.lo[2] <= zc < box.hi[2]:
                        xs = (x >= box.lo[0]) & (x < box.hi[0])
                        ys = (y >= box.lo[1]) & (y < box.hi[1])
                        code[np.ix_(ys, xs)] = clear_code
                k = k0 + dk
                name = f"slice_{k:05d}.png"
                png = path.with_name(f".{path.name}.{name}")
                _write_png(png, rgba[code[::-1]])
                data = png.read_bytes()
                os.remove(png)
                digests.append(hashlib.sha256(data).hexdigest())
                raw += len(data)
                zf.writestr(zipfile.ZipInfo(name, date_time=ZIP_DATE), data, zipfile.ZIP_STORED)
                if progress is not None:
                    progress(k + 1 - k_first, k_end - k_first)
    return {"layers": [k_first, k_end], "sha256": digests, "png_bytes": raw}


def join_slice_parts(path: Path, parts: list[tuple[Path, dict]], geom: PrintGeometry, strip: Strip, profile) -> dict:
    """Join the strip's slice parts (each its zip and :func:`write_slice_part`'s record, in layer order, covering
    every layer) into the slice stack ``path`` with its ``manifest.json``, and remove the parts; returns the stack's
    record for the export manifest."""
    grid = strip_grid(geom, strip, profile)
    digests: list[str] = []
    raw = 0
    path = Path(path)
    with published(path, path.with_name(f".{path.name}.tmp")) as tmp, zipfile.ZipFile(tmp, "w") as zf:
        for part, rec in parts:
            k0, k1 = rec["layers"]
            if k0 != len(digests):
                raise ValueError(f"slice parts of strip {strip.index}: layer {len(digests)} is missing")
            with zipfile.ZipFile(part) as src:
                for k in range(k0, k1):
                    name = f"slice_{k:05d}.png"
                    zf.writestr(zipfile.ZipInfo(name, date_time=ZIP_DATE), src.read(name), zipfile.ZIP_STORED)
            digests += rec["sha256"]
            raw += rec["png_bytes"]
        if len(digests) != grid.layers:
            raise ValueError(f"slice parts of strip {strip.index}: {len(digests)} of {grid.layers} layers")
        record = {
            "schema": "lenticad.slices",
            "schema_version": SLICES_SCHEMA_VERSION,
            "profile": profile.name,
            "strip": strip.index,
            "voxel_xy_mm": grid.voxel_mm,
            "layer_mm": grid.layer_mm,
            "size_px": [grid.nx, grid.ny],
            "slices": grid.layers,
            "origin_mm": [grid.x0_mm, grid.y0_mm, 0.0],
            "frame": "voxel (i, j, k) spans x0 + i v, y0 + j v, k layer (mm); PNG row 0 is the largest y",
            "palette": slice_palette(profile)[0],
            "empty": "alpha 0 (nothing printed)",
            "colour_layer_order": "colour resins top to bottom in palette order, then white",
            "sha256": digests,
        }
        zf.writestr(zipfile.ZipInfo("manifest.json", date_time=ZIP_DATE), json.dumps(record, indent=1) + "\n")
    for part, _ in parts:
        Path(part).unlink(missing_ok=True)
    return {k: record[k] for k in ("voxel_xy_mm", "layer_mm", "size_px", "slices", "origin_mm")} | {"png_bytes": raw}


def _write_png(path: Path, rgba: np.ndarray) -> None:
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(rgba.shape[1], rgba.shape[0], 4, "uint8")
    # no row filters, zlib level 4: slices are long runs of a few codes, which adaptive row filters (the default,
    # with level 6) only slow down at about the same size
    spec.attribute("png:compressionLevel", 4)
    spec.attribute("png:filter", 8)  # PNG_FILTER_NONE
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise OSError(f"{path}: cannot write a PNG slice ({oiio.geterror()})")
    try:
        if not out.write_image(np.ascontiguousarray(rgba)):
            raise OSError(f"{path}: {out.geterror()}")
    finally:
        out.close()
