"""The opaque colour image plane as a colour PolyJet printer builds it: each pixel halftoned from the palette.

On a colour printer (a profile with a ``[colour]`` section, :mod:`lenticad.colour_printer`) every lens pixel is a
colour layer over an opaque white at the lens's image surface. The colour layer is a few printer layers deep
(four of 27 µm in the shipped profile), so each voxel column of it (one lateral voxel, through the layer's depth)
holds a *stack*: how many of its layers each resin fills. Light crosses the whole stack, so resins in one column
mix subtractively (their absorptions add: magenta over yellow is red), and columns side by side mix by area (the
Neugebauer model, one primary per stack, :mod:`~lenticad.fabricate.halftone`). The printer's voxel grid is global
(``voxel_xy_mm`` in x and y, from the print's left edge): voxel column ``v`` belongs to the pixel its centre lies
in, so a 0.5 mm pixel at 600 dpi holds 11 or 12 voxel columns, and a 2.5 mm scanline 59 voxel rows. Each pixel's
colour (linear RGB, relative to the printer's white: media-relative, the white stack is (1, 1, 1)) is
gamut-mapped to the nearest mix of stacks (:func:`lenticad.fabricate.halftone.mix_for`) and halftoned over its own
footprint by ordered dithering, seeded. A 1-D lens images a column of the plane over the whole scanline height, so
what a ray landing at ``x`` sees is the mean colour of the voxel column there.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np

from .halftone import Palette, _dithered, dither_thresholds, mix_for


def layout_linear_rgb(layout) -> np.ndarray:
    """(rows, n, 3) a layout's pixels in the print's physical column order, linear RGB in [0, 1] (what the colour
    printer's image plane prints; a gray layout's value in all three channels)."""
    from ..color import to_linear
    from ..layout import physical_pixels

    linear = np.clip(to_linear(physical_pixels(layout, layout.pixels), layout.values), 0.0, 1.0)
    return np.repeat(linear, 3, axis=-1) if linear.shape[-1] == 1 else linear


def palette_of(colour, layer_mm: float) -> tuple[Palette, np.ndarray]:
    """The halftone :class:`Palette` of a profile's ``[colour]`` section and its (S, P) stack table: every voxel
    column of the colour layer (:meth:`~lenticad.colour_printer.ColourPrinter.stacks`, ``layer_mm`` layers), named
    by its resins' layer counts, with its linear RGB as lit relative to the all-white column."""
    layers = colour.colour_layers(layer_mm)
    stacks = colour.stacks(layers)
    rgb = colour.stack_linear_rgb(layers)
    names = [m.name for m in colour.halftone_materials]
    white = int(np.flatnonzero(stacks[:, [m.role for m in colour.halftone_materials].index("white")] == layers)[0])
    label = tuple("+".join(f"{k}x{names[i]}" for i, k in enumerate(row) if k) for row in stacks)
    return Palette(label, rgb / rgb[white][None, :]), stacks


def voxel_owners(columns: int, pitch_mm: float, voxel_mm: float) -> np.ndarray:
    """(m,) the pixel each voxel column belongs to: the one its centre lies in (the voxels whose centre is inside
    the ``columns`` pixels of ``pitch_mm``)."""
    m = int(np.floor(columns * pitch_mm / voxel_mm - 0.5 + 1e-9)) + 1
    return np.minimum(((np.arange(m) + 0.5) * voxel_mm // pitch_mm).astype(np.int64), columns - 1)


@dataclass(frozen=True)
class ColourPlane:
    """The halftoned image plane of a print: ``stack`` (rows·h, m) the stack of every voxel column (an index into
    ``stacks`` (S, P), each resin's layer count; row ``r``'s scanline is rows ``r·h .. r·h + h - 1``),
    ``column_linear_rgb`` (rows, m, 3) each voxel column's mean colour in its scanline (relative to the printer's
    white), ``owner`` (m,) each voxel column's pixel, ``voxel_mm`` the voxel pitch, and ``out_of_gamut`` how many
    pixels' colours lie outside the printer's gamut (printed as the nearest mix)."""

    stack: np.ndarray
    stacks: np.ndarray
    column_linear_rgb: np.ndarray
    owner: np.ndarray
    voxel_mm: float
    out_of_gamut: int

    def pixel_linear_rgb(self) -> np.ndarray:
        """(rows, n, 3) each pixel's colour as printed: the mean over its voxels."""
        rows, n = self.column_linear_rgb.shape[0], int(self.owner.max()) + 1
        count = np.bincount(self.owner, minlength=n).astype(np.float64)
        out = np.zeros((rows, n, 3))
        np.add.at(out, (slice(None), self.owner), self.column_linear_rgb)
        return out / count[None, :, None]


def printed_colour_plane(pixels_linear: np.ndarray, profile, seed: int = 0) -> ColourPlane:
    """The image plane a colour printer builds for ``pixels_linear`` (rows, n, 3) in the print's physical column
    order: each pixel gamut-mapped to a mix of stacks and halftoned over its voxels, each pixel's dither mask
    shifted by its own seeded offset (drawn in row-major pixel order)."""
    colour = _colour_of(profile)
    palette, stacks = palette_of(colour, profile.layer_mm)
    rows = pixels_linear.shape[0]
    stack, miss = halftone_stacks(pixels_linear, profile, seed)
    h = stack.shape[0] // max(rows, 1)
    column = palette.linear_rgb[stack.reshape(rows, h, -1)].mean(axis=1)  # (rows, m, 3)
    owner = voxel_owners(pixels_linear.shape[1], profile.pixel_pitch_mm, profile.voxel_xy_mm)
    return ColourPlane(stack.astype(np.int64), stacks, column, owner, profile.voxel_xy_mm, miss)


def voxel_rows_per_scanline(profile) -> int:
    """How many voxel rows of the halftone a scanline holds (its height over the voxel pitch, rounded)."""
    return max(1, int(round(profile.scanline_height_mm / profile.voxel_xy_mm)))


def halftone_stacks(
    pixels_linear: np.ndarray, profile, seed: int = 0, rows: tuple[int, int] | None = None, batch_rows: int = 4
) -> tuple[np.ndarray, int]:
    """((R·h, m) uint8 the stack of every voxel column of scanlines ``rows`` = (r0, r1) (default: all), h voxel
    rows per scanline (:func:`voxel_rows_per_scanline`), m voxel columns across the pixels; how many of those
    scanlines' pixels are out of the printer's gamut). The same voxels as :func:`printed_colour_plane` for those
    rows (every pixel's dither offset is drawn for the whole print), made ``batch_rows`` scanlines at a time so
    that memory stays within a few times the result's."""
    colour = _colour_of(profile)
    palette, stacks = palette_of(colour, profile.layer_mm)
    if len(stacks) > 255:
        raise ValueError(f"print profile {profile.name!r}: {len(stacks)} stacks do not fit a byte per voxel")
    total, n, _ = pixels_linear.shape
    r0, r1 = (0, total) if rows is None else rows
    owner = voxel_owners(n, profile.pixel_pitch_mm, profile.voxel_xy_mm)
    h = voxel_rows_per_scanline(profile)
    shift = np.random.default_rng(seed).random((total, n))[r0:r1]
    first = np.searchsorted(owner, np.arange(n))  # each pixel's first voxel column
    width = np.bincount(owner, minlength=n)
    out = np.empty((r1 - r0, h, owner.size), dtype=np.uint8)
    miss_count = 0
    for a in range(r0, r1, batch_rows):
        b = min(r1, a + batch_rows)
        weights, miss = mix_for(np.clip(pixels_linear[a:b], 0.0, 1.0), palette)
        miss_count += int(miss.sum())
        for w in np.unique(width[width > 0]):
            px = np.flatnonzero(width == w)  # the pixels whose footprint is w voxel columns wide
            tau = np.mod(dither_thresholds((h, int(w)))[None, None] + shift[a - r0 : b - r0, px, None, None], 1.0)
            block = _dithered(weights[:, px], tau)  # (b - a, len(px), h, w)
            cols = first[px][:, None] + np.arange(int(w))[None, :]  # (len(px), w)
            out[a - r0 : b - r0, :, cols] = block.transpose(0, 2, 1, 3)
    return out.reshape((r1 - r0) * h, owner.size), miss_count


def _colour_of(profile):
    if profile.colour is None:
        raise ValueError(f"print profile {profile.name!r} has no [colour] section: it prints no colour image plane")
    return profile.colour


#: Nodes per axis of the gamut-mapping table over linear RGB [0, 1]^3 (trilinear between them: exact for a colour
#: whose cell lies inside the gamut, where the mapping is the identity)
GAMUT_LUT_NODES = 17
#: A colour the mapping moves farther than this (linear RGB, Euclidean) counts as out of gamut
GAMUT_MOVE = 2e-3


@functools.lru_cache(maxsize=4)
def _gamut_lut(colour_json: str, layer_mm: float) -> np.ndarray:
    """(N, N, N, 3) the nearest printable colour of each node of :data:`GAMUT_LUT_NODES`³ (the colour section as
    JSON, for the cache key)."""
    from ..colour_printer import parse_colour_section

    colour = parse_colour_section(json.loads(colour_json), layer_mm, "gamut table")
    palette, _ = palette_of(colour, layer_mm)
    axis = np.linspace(0.0, 1.0, GAMUT_LUT_NODES)
    nodes = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    weights, _ = mix_for(nodes, palette)
    return weights @ palette.linear_rgb


def gamut_mapped(linear: np.ndarray, profile) -> tuple[np.ndarray, np.ndarray]:
    """((..., 3) the printable colour nearest each ``linear`` RGB colour (relative to the printer's white), (...)
    whether it was out of the gamut): the colour printer's mixes of stacks, through a table of
    :data:`GAMUT_LUT_NODES`³ nodes (made once per profile in a process, about a second)."""
    from scipy.interpolate import RegularGridInterpolator

    colour = profile.colour
    if colour is None:
        raise ValueError(f"print profile {profile.name!r} has no [colour] section: it has no colour gamut")
    lut = _gamut_lut(json.dumps(colour.to_dict(), sort_keys=True), float(profile.layer_mm))
    axis = np.linspace(0.0, 1.0, GAMUT_LUT_NODES)
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    flat = x.reshape(-1, 3)
    out = np.empty_like(flat)
    for c in range(3):
        out[:, c] = RegularGridInterpolator((axis, axis, axis), lut[..., c])(flat)
    moved = np.linalg.norm(out - flat, axis=1) > GAMUT_MOVE
    return out.reshape(x.shape), moved.reshape(x.shape[:-1])


def stack_layers(colour, stacks: np.ndarray) -> np.ndarray:
    """(S, L) the resin (an index into ``colour.halftone_materials``) of each of a stack's L layers, top (nearest
    the lens) first: its colour resins in the palette's order, then its white, next to the white layer below.
    The order does not change a stack's colour (the absorptions add); it is what the slice stack prints."""
    roles = [m.role for m in colour.halftone_materials]
    order = [i for i, r in enumerate(roles) if r != "white"] + [i for i, r in enumerate(roles) if r == "white"]
    return np.array([np.repeat(order, row[order]) for row in stacks], dtype=np.int64)
