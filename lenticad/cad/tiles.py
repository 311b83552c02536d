"""Splitting a print into tiles the tray and the printer software accept.

Along y a print is cut into strips of whole scanlines (strip ``k`` covers ``y0 .. y1``, the next
starts at that ``y1``; the first carries the front margin, the last the back margin). A print wider
than the tray is also cut across x into tile columns: each scanline at the element boundary at or
before each nominal cut (no lens is split), so neighbouring columns interlock along a stepped
edge. Every tile is one :class:`Strip` (a row range in one tile column); all share the print's
one coordinate frame and abut exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ManufacturingError


@dataclass(frozen=True)
class Strip:
    """One tile of the print: scanlines [row0, row1) and pixel columns [col0, col1), with its place (mm)."""

    index: int
    row_start: int
    row_end: int  # exclusive
    y0: float
    y1: float
    first: bool
    last: bool
    column: int = 0  # tile column across x
    row_strip: int = 0  # strip index along y


def _tile_widths_mm(cuts: np.ndarray, n: int, pitch_mm: float, margin_mm: float) -> np.ndarray:
    """(K,) widest extent over scanlines of each tile column, margins included."""
    w = (cuts[:, 1:] - cuts[:, :-1]).max(axis=0) * pitch_mm
    w[0] += margin_mm
    w[-1] += margin_mm
    return w


def plan_columns(layout, pitch_mm: float, margin_mm: float, tray_x_mm: float) -> np.ndarray:
    """(rows, K+1) pixel column where each tile column starts, per scanline (first 0, last n).

    K = 1 when the print fits the tray's width; else the fewest columns of nominally equal width
    whose stepped cuts (each scanline cut at its last element boundary at or before the nominal
    cut) keep every tile within the tray.
    """
    n, rows = layout.sampling.columns, layout.rows
    if 2 * margin_mm + n * pitch_mm <= tray_x_mm + 1e-9:
        return np.tile(np.array([0, n], dtype=np.int64), (rows, 1))
    bounds = [np.concatenate(([0], np.cumsum(layout.scanline_widths(r).astype(np.int64)))) for r in range(rows)]
    widest = int(max(layout.widths.max(), 1))
    if widest * pitch_mm + 2 * margin_mm > tray_x_mm:
        raise ManufacturingError(
            f"a {widest * pitch_mm:g} mm lens and the margins do not fit the {tray_x_mm:g} mm tray"
        )
    K = max(2, int(np.ceil((n * pitch_mm + 2 * margin_mm) / tray_x_mm)))
    while K <= n:
        nominal = np.rint(np.arange(1, K) * n / K).astype(np.int64)
        cuts = np.empty((rows, K + 1), dtype=np.int64)
        cuts[:, 0], cuts[:, -1] = 0, n
        for r, b in enumerate(bounds):
            cuts[r, 1:-1] = b[np.searchsorted(b, nominal, side="right") - 1]
        if np.all(np.diff(cuts, axis=1) > 0) and np.all(
            _tile_widths_mm(cuts, n, pitch_mm, margin_mm) <= tray_x_mm + 1e-9
        ):
            return cuts
        K += 1
    raise ManufacturingError(f"cannot cut the print into tile columns that fit the {tray_x_mm:g} mm tray")


def plan_strips(geom, profile, *, tiling: bool = True) -> list[Strip]:
    """Tiles: strips no longer than ``min(tray y, max_strip_height_mm)`` in every tile column.

    Raises :class:`~lenticad.solver.lenses.ManufacturingError` when the print is taller than the
    tray (z), or, with tiling off, wider or longer than the tray.
    """
    tray_x, tray_y, tray_z = profile.tray_mm
    if not tiling and geom.width_mm > tray_x + 1e-9:
        raise ManufacturingError(
            f"print is {geom.width_mm:g} mm wide, the tray holds {tray_x:g} mm (profile [printer] tray_mm); "
            "enable tiling to print it in tiles"
        )
    if geom.z_top > tray_z + 1e-9:
        raise ManufacturingError(f"print is {geom.z_top:g} mm thick, the tray holds {tray_z:g} mm")
    limit = min(tray_y, profile.max_strip_height_mm)
    rows = geom.rows
    m, h = geom.margin_mm, geom.scanline_mm
    if not tiling:
        if geom.depth_mm > tray_y + 1e-9:
            raise ManufacturingError(
                f"print is {geom.depth_mm:g} mm long, the tray holds {tray_y:g} mm; enable tiling to print it in strips"
            )
        return [Strip(0, 0, rows, 0.0, geom.depth_mm, True, True)]
    strips: list[Strip] = []  # one tile column first; copied to the others below
    r0 = 0
    while r0 < rows:
        first = r0 == 0
        room = limit - (m if first else 0.0)
        r1 = r0
        while r1 < rows:
            extra = m if r1 + 1 == rows else 0.0
            if (r1 + 1 - r0) * h + extra > room + 1e-9:
                break
            r1 += 1
        if r1 == r0:
            raise ManufacturingError(f"a strip of {limit:g} mm cannot hold one {h:g} mm scanline and its margin")
        if r0 == 0 and r1 < rows:
            # as many strips as the limit needs, then equal rows in each (balanced parallel work)
            count = -(-rows // (r1 - r0))
            while True:
                per = -(-rows // count)
                if per * h + m <= room + 1e-9 and (rows - (count - 1) * per) * h + m <= limit + 1e-9:
                    break
                count += 1
            r1 = per
        elif r0 > 0 and strips:
            per = strips[0].row_end
            r1 = min(rows, r0 + per)
        last = r1 == rows
        y0 = 0.0 if first else m + r0 * h
        y1 = geom.depth_mm if last else m + r1 * h
        strips.append(Strip(len(strips), r0, r1, y0, y1, first, last, 0, len(strips)))
        r0 = r1
    if geom.columns == 1:
        return strips
    return [
        Strip(i * geom.columns + k, s.row_start, s.row_end, s.y0, s.y1, s.first, s.last, k, i)
        for i, s in enumerate(strips)
        for k in range(geom.columns)
    ]
