"""Splitting a print into strips the tray and the printer software accept.

Strips run across the whole print width and hold whole scanlines; they abut exactly, all in the
print's one coordinate frame (strip ``k`` covers ``y0 .. y1``, the next starts at that ``y1``). The
first strip carries the front margin, the last the back margin.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..solver.lenses import ManufacturingError
from .geometry import PrintGeometry


@dataclass(frozen=True)
class Strip:
    index: int
    row_start: int
    row_end: int  # exclusive
    y0: float
    y1: float
    first: bool
    last: bool


def plan_strips(geom: PrintGeometry, profile, *, tiling: bool = True) -> list[Strip]:
    """Strips no longer than ``min(tray y, max_strip_height_mm)``; refuses a print the tray cannot hold.

    Raises :class:`~lenticad.solver.lenses.ManufacturingError` when the print is wider or taller than the
    tray (x, z), or longer than one strip with tiling off.
    """
    tray_x, tray_y, tray_z = profile.tray_mm
    if geom.width_mm > tray_x + 1e-9:
        raise ManufacturingError(f"print is {geom.width_mm:g} mm wide, the tray holds {tray_x:g} mm (profile [printer] tray_mm)")
    if geom.z_top > tray_z + 1e-9:
        raise ManufacturingError(f"print is {geom.z_top:g} mm thick, the tray holds {tray_z:g} mm")
    limit = min(tray_y, profile.max_strip_height_mm)
    rows = len(geom.scanlines)
    m, h = geom.margin_mm, geom.scanline_mm
    if not tiling:
        if geom.depth_mm > tray_y + 1e-9:
            raise ManufacturingError(
                f"print is {geom.depth_mm:g} mm long, the tray holds {tray_y:g} mm; enable tiling to print it in strips"
            )
        return [Strip(0, 0, rows, 0.0, geom.depth_mm, True, True)]
    strips: list[Strip] = []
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
        strips.append(Strip(len(strips), r0, r1, y0, y1, first, last))
        r0 = r1
    return strips
