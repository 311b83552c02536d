"""What a command did, for machines (``--json``) and for people (``summary.png``).

:func:`summary` gathers, from the layout, the PSNR table and the export's manifest, the numbers a
script or a shop needs: the files written (bytes each), print size, lens counts, PSNRs, resin
volumes, an estimated print time and the wall time of each stage. Its keys are documented in
README ("Machine-readable summaries") and fixed by ``schema``/``schema_version``: a key is only
ever added, never renamed, within one version.

:func:`write_summary_png` puts a central view, the input-vs-output EPI, the PSNR bars, the lens
histogram and the print's numbers on one page that a shop can send to a customer.
"""

from __future__ import annotations

import math
from pathlib import Path

from .layout import NO_LENS_WIDTH, Layout

SCHEMA = "lenticad.summary"
SCHEMA_VERSION = 1


def written_files(out: Path, names=None) -> dict[str, int]:
    """Relative path (POSIX) -> bytes of the files ``names`` (relative to ``out``) that exist, or of
    every file under ``out`` (``names`` None: a command's own staging folder holds only its files)."""
    out = Path(out)
    if names is not None:
        return {n: (out / n).stat().st_size for n in sorted(names) if (out / n).is_file()}
    if not out.is_dir():
        return {}
    return {
        p.relative_to(out).as_posix(): p.stat().st_size
        for p in sorted(out.rglob("*"))
        if p.is_file() and not p.name.startswith(".lenticad-")
    }


def manifest_files(manifest: dict) -> list[str]:
    """The files an export wrote, as its manifest lists them (with the manifest itself): plain names
    inside the export's folder only (a hand-edited manifest cannot name a path outside it)."""
    names = {f.get("path") for st in manifest.get("strips", []) for f in st.get("files", {}).values()}
    names |= set(manifest.get("other_files", {})) | {"manifest.json"}
    return sorted(n for n in names if isinstance(n, str) and n and "/" not in n and "\\" not in n and n != "..")


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def print_numbers(layout: Layout) -> dict:
    """Size and lens counts of a layout (what any command that solved or read it can report)."""
    s = layout.sampling
    hist = layout.width_histogram()
    return {
        "columns": int(s.columns),
        "scanlines": int(s.rows),
        "angular_samples": int(s.angular_samples),
        "pixel_area_mm": [_finite(s.print_width_mm), _finite(s.print_height_mm)],
        "error_model": layout.error_model,
        "lenses_by_width_px": {str(w): int(n) for w, n in sorted(hist.items()) if w != NO_LENS_WIDTH},
        "bare_pixels": int(hist.get(NO_LENS_WIDTH, 0)),
    }


def psnr_numbers(table: dict) -> dict:
    """The PSNR table of ``simulate_pinhole`` (dB; None where a value is infinite: a perfect match)."""
    out: dict = {"solved_for": table.get("error_model", "pinhole")}
    for model in ("optics", "pinhole"):
        sec = table.get(model)
        if sec is None and model == out["solved_for"]:
            sec = table
        if sec is not None:
            out[model] = {
                "adaptive_db": _finite(sec["adaptive_db"]),
                "regular_db": {str(w): _finite(v) for w, v in sec["regular_db"].items()},
            }
    return out


def export_numbers(manifest: dict, layer_mm: float | None = None, layer_time_s: float | None = None) -> dict:
    """Tiles, resin volumes (cm³, from the meshes), triangles, bytes and, with the profile's
    ``layer_mm`` and ``layer_time_s``, the layers and an estimated print time (layers × time per
    layer; an estimate, see the profile)."""
    strips = manifest["strips"]
    clear = sum(st["materials"]["clear"]["mesh_volume_mm3"] for st in strips) / 1e3
    black = sum(st["materials"]["black"]["mesh_volume_mm3"] for st in strips) / 1e3
    height = float(manifest["print_mm"]["height"])
    layer = layer_mm
    out = {
        "tiles": int(manifest["tiles"]["total"]),
        "tiles_written": len(strips),
        "print_mm": {k: float(v) for k, v in manifest["print_mm"].items()},
        "clear_resin_cm3": clear,
        "black_resin_cm3": black,
        # a colour print's "black" mesh is its image plane (colour over white) with the black baffles
        "colour_image_plane": "image_plane" in manifest,
        "pixels_out_of_gamut": manifest.get("image_plane", {}).get("pixels_out_of_gamut"),
        "triangles": int(sum(st["materials"][m]["triangles"] for st in strips for m in ("clear", "black"))),
        "bytes": int(sum(f["bytes"] for st in strips for f in st["files"].values())),
        "layers": None,
        "estimated_print_time_h": None,
    }
    if layer:
        out["layers"] = math.ceil(height / float(layer) - 1e-9)
        if layer_time_s:
            out["estimated_print_time_h"] = out["layers"] * float(layer_time_s) / 3600
    return out


def summary(
    command: str,
    out: Path,
    *,
    layout: Layout | None = None,
    psnr: dict | None = None,
    manifest: dict | None = None,
    profile=None,
    times_s: dict[str, float] | None = None,
    files: dict[str, int] | None = None,
) -> dict:
    """The ``--json`` summary of one command (see the module docstring); ``files`` (path -> bytes) are
    the files the command wrote (default: every file under ``out``). With ``manifest`` the print's numbers,
    its print time from ``profile``'s layer (thickness and time)."""
    from . import __version__

    out = Path(out).resolve()
    doc: dict = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "lenticad": __version__,
        "command": command,
        "out": str(out),
        "files": files if files is not None else written_files(out),
        "times_s": {k: float(v) for k, v in (times_s or {}).items()},
    }
    if layout is not None:
        doc["print"] = print_numbers(layout)
    if psnr is not None:
        doc["psnr"] = psnr_numbers(psnr)
    if manifest is not None:
        layer = (None, None) if profile is None else (profile.layer_mm, profile.layer_time_s)
        doc["export"] = export_numbers(manifest, *layer)
    return doc


def write_summary_png(path: Path, sim_dir: Path, layout: Layout, psnr: dict, export: dict | None, title: str) -> None:
    """One page: a central simulated view, the labelled EPI, PSNR bars (from 0), the lens histogram
    and the print's numbers (size, tiles, resin, estimated time). Images are read back from
    ``sim_dir`` (``views/``, ``epi_input_vs_output.png`` or ``epi_output.png``) with OpenImageIO."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11.69, 8.27))  # A4 landscape
    grid = fig.add_gridspec(2, 3, height_ratios=[1.1, 1.0])
    _image_panels(fig, grid, sim_dir)
    sec, values = _psnr_panel(fig.add_subplot(grid[1, 0]), psnr)
    numbers = print_numbers(layout)
    _widths_panel(fig.add_subplot(grid[1, 1]), numbers, layout.sampling.pixel_pitch_mm)
    _numbers_panel(fig.add_subplot(grid[1, 2]), numbers, sec, values, export)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Description": "lenticad run summary", "Software": None})
    plt.close(fig)


def _read_png(p: Path):
    """The image at ``p`` as uint8 (OpenImageIO), or None when it cannot be read."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(p))
    if inp is None:
        return None
    try:
        return inp.read_image(format="uint8")
    finally:
        inp.close()


def _image_panels(fig, grid, sim_dir: Path) -> None:
    """The top row: the central simulated view and the EPI, read back from ``sim_dir``."""
    views = sorted((sim_dir / "views").glob("view_*.png"))
    epi_path = next((p for p in (sim_dir / "epi_input_vs_output.png", sim_dir / "epi_output.png") if p.is_file()), None)
    ax_view = fig.add_subplot(grid[0, 0])
    if views:
        img = _read_png(views[len(views) // 2])
        if img is not None:
            ax_view.imshow(img.squeeze(), cmap="gray" if img.ndim == 2 or img.shape[-1] == 1 else None)
        ax_view.set_title(f"simulated view {len(views) // 2 + 1} of {len(views)} (pinhole)", fontsize=9)
    ax_view.axis("off")
    ax_epi = fig.add_subplot(grid[0, 1:])
    if epi_path is not None:
        img = _read_png(epi_path)
        if img is not None:
            ax_epi.imshow(img.squeeze(), cmap="gray" if img.ndim == 2 or img.shape[-1] == 1 else None)
        ax_epi.set_title(epi_path.stem.replace("_", " "), fontsize=9)
    ax_epi.axis("off")


def _psnr_panel(ax_psnr, psnr: dict) -> tuple[dict, list[float]]:
    """PSNR bars of the adaptive print and every regular lenticular; returns (the solved model's numbers, the
    bars' values, adaptive first)."""
    nums = psnr_numbers(psnr)
    sec = nums.get(nums["solved_for"]) or {}
    labels = ["adaptive"] + [f"{w} px" for w in sec.get("regular_db", {})]
    values = [sec.get("adaptive_db")] + list(sec.get("regular_db", {}).values())
    values = [v if v is not None else 0.0 for v in values]
    bars = ax_psnr.barh(range(len(values)), values, color=["tab:green"] + ["tab:gray"] * (len(values) - 1))
    ax_psnr.set_yticks(range(len(values)), labels, fontsize=7)
    ax_psnr.invert_yaxis()
    ax_psnr.set_xlim(0, max(values + [1.0]) * 1.18)
    ax_psnr.set_xlabel(f"PSNR (dB), {nums['solved_for']} model", fontsize=8)
    ax_psnr.set_title("adaptive vs regular lenticulars", fontsize=9)
    for b, v in zip(bars, values, strict=True):
        ax_psnr.text(v, b.get_y() + b.get_height() / 2, f" {v:.1f}", va="center", fontsize=6)
    return sec, values


def _widths_panel(ax_hist, numbers: dict, pitch) -> None:
    """The histogram of lens widths."""
    hist = {int(w): n for w, n in numbers["lenses_by_width_px"].items()}
    ax_hist.bar([str(w) for w in hist], list(hist.values()), color="tab:blue")
    ax_hist.set_xlabel("lens width (pixels)" + (f" x {pitch:g} mm" if pitch else ""), fontsize=8)
    ax_hist.set_ylabel("lenses", fontsize=8)
    ax_hist.set_title(f"lens widths ({numbers['bare_pixels']} bare pixels)", fontsize=9)
    ax_hist.tick_params(labelsize=7)


def _numbers_panel(ax_text, numbers: dict, sec: dict, values: list[float], export: dict | None) -> None:
    """The print's numbers as text: size, model, PSNR, and (exported) the print, resin, layers and time."""
    ax_text.axis("off")
    w_mm, h_mm = numbers["pixel_area_mm"]
    lines = [
        f"{numbers['columns']} x {numbers['scanlines']} pixels, {numbers['angular_samples']} angular samples",
        f"image area {w_mm:g} x {h_mm:g} mm" if w_mm and h_mm else "image area: no profile",
        f"solved for the {numbers['error_model']} model",
        f"adaptive {sec.get('adaptive_db') or 0:.2f} dB; best regular {max(values[1:] or [0]):.2f} dB",
    ]
    if export is not None:
        pm = export["print_mm"]
        lines += [
            "",
            f"print {pm['width']:g} x {pm['depth']:g} x {pm['height']:.2f} mm, {export['tiles']} tile(s)",
            f"clear resin {export['clear_resin_cm3']:.1f} cm3, "
            + (
                f"image plane + baffles {export['black_resin_cm3']:.1f} cm3"
                if export.get("colour_image_plane")
                else f"black {export['black_resin_cm3']:.1f} cm3"
            ),
            "(model volumes; support material not included)",
            *(
                [f"colour: {export['pixels_out_of_gamut']:,} pixels out of the printer's gamut (nearest mix printed)"]
                if export.get("colour_image_plane") and export.get("pixels_out_of_gamut") is not None
                else []
            ),
            f"{export['layers']} layers" if export["layers"] else "",
        ]
        if export["estimated_print_time_h"] is not None:
            lines.append(f"estimated print time {export['estimated_print_time_h']:.1f} h (profile layer_time_s)")
    else:
        lines += ["", "not exported (run without --no-export for print files)"]
    ax_text.text(0, 1, "\n".join(lines), va="top", fontsize=8, family="monospace", transform=ax_text.transAxes)
