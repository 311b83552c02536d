"""``manifest.json``: what an export wrote and how (files with sha256, materials, volumes, bounding boxes,
triangle counts, tolerances, every lens design in full, the gray, the tiles and the backlight)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from ..fabricate.backlight import backlight_geometry
from ..layout import Layout
from ..output import atomic_write_bytes
from .geometry import BLACK, CLEAR
from .tasks import file_sha256
from .tiles import Strip

#: 2: every lens design in full (``lens_designs``) and the backlight's physical size (``backlight``); no run times.
MANIFEST_SCHEMA_VERSION = 2


def material_names(profile, fab) -> dict[str, str]:
    """The name of each material's files and 3MF objects: the clear resin, and the black resin of a gray print or
    a colour print's image plane (its colour and white resins) with the black baffles."""
    if fab.image_plane_mm is None:
        return {CLEAR: profile.clear_name, BLACK: profile.black_name}
    resins = ", ".join(m.name for m in profile.colour.halftone_materials)
    return {CLEAR: profile.clear_name, BLACK: f"image plane ({resins}) and baffles ({profile.black_name})"}


def print_manifest(
    layout: Layout,
    profile,
    fab,
    all_strips: list[Strip],
    entries: list[dict],
    options: dict,
    other_files: list[Path],
    backlight_fit: str,
) -> dict:
    """The manifest of an export of ``layout`` (its :class:`~lenticad.cad.export.Fabrication` ``fab``, every
    strip of the print ``all_strips``, the exported strips' ``entries``, the export's ``options`` with its
    ``rotation`` object) naming ``other_files`` (backlight, ``inspect.scad``, the layout) and how the backlight
    was made."""
    rep = fab.thickness_report
    rotation = options["rotation"]
    gray = options["gray"]
    manifest = {
        "schema": "lenticad.manifest",
        "schema_version": MANIFEST_SCHEMA_VERSION,
        "name": options["name"],
        "profile": profile.name,
        "frame": "x across the print, y along it (scanline r at y = margin + r * scanline height), z up; mm",
        "print_mm": {"width": fab.geometry.width_mm, "depth": fab.geometry.depth_mm, "height": fab.geometry.z_top},
        "materials": material_names(profile, fab),
        "tolerances": {
            "chordal_mm": options["tolerance_mm"],
            "step_pcurves": options["pcurves"],
            "step_writer": options["step_writer"],
            "lens_arcs": "exact rational Bezier in STEP",
        },
        "lenses": {
            str(w): {
                "width_mm": d.width_mm,
                "model": d.spec.model,
                "image_surface": d.image.kind,
                "rms_focus_error_px": d.rms_px,
            }
            for w, d in fab.designs.items()
        },
        # every design the geometry uses, complete (coefficients in mm, image surface, spec and cache key):
        # a reader can check the lens faces without lenticad
        "lens_designs": [{"design_key": d.spec.key(), **d.to_dict()} for d in fab.geometry.source.designs],
        "lens_rotation": None
        if rotation is None
        else {
            "viewer_distance_mm": rotation.viewer_distance_mm,
            "step_deg": rotation.step_deg,
            "note": "each lens is designed for its tilt towards the viewer, rounded to the step; "
            "'lenses' lists the upright designs",
        },
        "tiles": {
            "columns": fab.geometry.columns,
            "row_strips": 1 + max(s.row_strip for s in all_strips),
            "total": len(all_strips),
            "exported": [s.index for s in fab.strips],
            "partial": len(fab.strips) < len(all_strips),
        },
        "strips": entries,
        "backlight": {**backlight_geometry(layout), "fit": str(backlight_fit)},
        "other_files": {p.name: {"bytes": p.stat().st_size, "sha256": file_sha256(p)} for p in other_files},
    }
    if fab.image_plane_mm is None:
        manifest["gray"] = {
            "method": gray if layout.sampling.channels == 3 else "as stored",
            "max_black_mm": rep.max_thickness_mm,
            "layers": rep.levels,
            "darkest_transmittance": rep.min_transmittance,
            "darkest_gray": rep.min_gray,
            "clipped_fraction": rep.clipped_fraction,
            # the part of each lens pixel's black raised above its image surface into the lens body
            "black_lift": float(options.get("black_lift", 0.0)),
        }
    else:
        manifest["image_plane"] = colour_image_plane_record(profile, fab)
    if any(p.name == "layout.json" for p in other_files):
        manifest["layout"] = {
            "file": "layout.json",
            "lens_model": layout.lens_model,
            "image_surface": layout.image_surface,
            "note": "the layout these files print, solved again for their lenses by lenticad export --resolve",
        }
    return manifest


def colour_image_plane_record(profile, fab) -> dict:
    """The manifest's record of a colour print's image plane: its layers, lighting, halftone and files."""
    from ..fabricate.colour_plane import gamut_mapped

    colour = profile.colour
    _, moved = gamut_mapped(fab.pixels_linear, profile)
    return {
        "kind": "colour",
        "colour_layer_mm": colour.colour_layer_mm,
        "white_layer_mm": colour.white_layer_mm,
        "depth_mm": fab.image_plane_mm,
        "lighting": colour.lighting,
        "halftone": "ordered dither of stacks per voxel column, seed 0 (lenticad.fabricate.colour_plane)",
        "voxel_xy_mm": profile.voxel_xy_mm,
        "layer_mm": profile.layer_mm,
        "pixels": int(moved.size),
        "pixels_out_of_gamut": int(moved.sum()),
        "files": "per strip: <stem>_slices.zip (voxel slice stack) and <stem>_colour.3mf (pixels in colour); "
        "the black files hold the image plane (colour over white) and the baffles",
    }


#: Per strip, what a run measured rather than what it made: returned, not written (reruns are identical).
MEASURED = ("timings_s", "peak_rss_mb")


def write_manifest(out: Path, manifest: dict) -> None:
    """Write ``manifest.json`` into ``out`` (without the strips' measured times and memory), last and
    atomically, then remove the resume records (``.parts/``): the export is complete."""
    strips = [{k: v for k, v in e.items() if k not in MEASURED} for e in manifest["strips"]]
    atomic_write_bytes(
        out / "manifest.json", (json.dumps({**manifest, "strips": strips}, indent=1) + "\n").encode("utf-8")
    )
    shutil.rmtree(out / ".parts", ignore_errors=True)
