"""``inspect.scad``: the exported print in OpenSCAD."""

from __future__ import annotations

from pathlib import Path

from .geometry import BLACK, CLEAR, PrintGeometry
from .threemf import COLOURS


def write_inspect_scad(out_dir: Path, strips: list[dict], geometry: PrintGeometry, profile) -> Path:
    """``inspect.scad``: the print in OpenSCAD, black first (visible under the translucent clear in the
    preview), one solid per tile for rendering, and an optional section through one scanline."""
    W, D, H = geometry.width_mm, geometry.depth_mm, geometry.z_top
    rows = geometry.rows
    m, sh = profile.margin_mm, profile.scanline_height_mm
    rgba = {k: "[" + ", ".join(f"{c:g}" for c in v) + "]" for k, v in COLOURS.items()}
    lines = [
        f"// lenticad print: {W:g} x {D:g} x {H:.3f} mm (x across, y along the scanlines, z up), {len(strips)} "
        f"tile(s).",
        "// F5 (preview): the black resin (pixel columns of their gray's thickness, and the baffles between",
        "//   scanlines) is drawn first, dark and opaque, so it shows through the translucent clear resin",
        "//   (lenses on top, clear base underneath, clear frame around).",
        "// F6 (render), or `openscad -o print.stl inspect.scad`: each tile as one solid, both materials together",
        "//   (<name>_tNN_print.stl; its volume is clear + black). The printer takes the per-material files",
        "//   (<name>_tNN.3mf or the _clear/_black STL or STEP files), not this one.",
        "// cut = true shows a slice through scanline cut_row (1 mm thin across x): lens profiles over their",
        "//   pixel columns.",
        "cut = false;",
        f"cut_row = {rows // 2};  // 0 .. {rows - 1}",
        "",
        "module section() {",
        "    if (cut)",
        "        intersection() {",
        "            children();",
        f"            translate([-1, {m:g} + cut_row * {sh:g} + {sh / 2 - 0.5:g}, -1]) cube([{W + 2:g}, 1, "
        f"{H + 2:g}]);",
        "        }",
        "    else",
        "        children();",
        "}",
        "",
        "if ($preview) {",
    ]
    for s in strips:
        lines.append(f'    section() color({rgba[BLACK]}) import("{s["files"]["stl_black"]["path"]}");')
    for s in strips:
        lines.append(f'    section() color({rgba[CLEAR]}) import("{s["files"]["stl_clear"]["path"]}");')
    lines.append("} else {")
    for s in strips:
        lines.append(f'    section() import("{s["files"]["stl_print"]["path"]}");')
    lines.append("}")
    path = out_dir / "inspect.scad"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
