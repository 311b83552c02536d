"""The approximated-colour backlight of paper Section 5.

The colour light field is filtered by the lens distribution (each element's pixels averaged over
its bins: what the element shows on average), normalised in intensity (each pixel scaled so its
largest channel is 1, leaving hue and saturation; the print's gray supplies the intensity) and
placed behind the print on a transparency or an LCD.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..color import srgb_to_linear
from ..layout import Layout


def backlight_image(layout: Layout, *, floor: float = 1e-4) -> np.ndarray:
    """(rows, columns, 3) linear RGB backlight, constant over each element, max channel 1.

    Pixels darker than ``floor`` (no defined colour) get white.
    """
    px = layout.pixels
    if px.shape[2] == 1:
        return np.ones(px.shape[:2] + (3,))
    lin = srgb_to_linear(np.clip(px, 0, 1)) if layout.values == "srgb" else np.clip(px, 0, None)
    out = np.empty(px.shape[:2] + (3,))
    for r in range(layout.rows):
        widths = layout.scanline_widths(r).astype(np.int64)
        starts = np.concatenate(([0], np.cumsum(widths)[:-1]))
        sums = np.add.reduceat(lin[r], starts, axis=0)
        means = sums / widths[:, None]
        out[r] = np.repeat(means, widths, axis=0)
    peak = out.max(axis=2, keepdims=True)
    return np.where(peak > floor, out / np.maximum(peak, floor), 1.0)


def backlight_geometry(layout: Layout) -> dict:
    """The backlight image's size in pixels, each pixel's physical size (mm) and resolution (DPI)."""
    s = layout.sampling
    rep = (
        max(1, int(round(s.scanline_height_mm / s.pixel_pitch_mm))) if s.pixel_pitch_mm and s.scanline_height_mm else 1
    )
    width, height = s.columns, s.rows * rep
    out = {"pixels": [width, height], "scanline_repeat": rep}
    if s.pixel_pitch_mm and s.scanline_height_mm:
        px, py = s.pixel_pitch_mm, s.scanline_height_mm / rep
        out.update(
            {
                "pixel_mm": [px, py],
                "dpi": [25.4 / px, 25.4 / py],
                "size_mm": [width * px, height * py],
                "placement": "behind the print, aligned with its pixel area (inside the clear margin)",
            }
        )
    return out


def write_backlight(
    layout: Layout,
    out_dir: Path,
    stem: str = "backlight",
    *,
    rows_per_chunk: int = 64,
    image: np.ndarray | None = None,
) -> list[Path]:
    """Write the backlight as ``stem.png`` (sRGB, 8-bit) and ``stem.exr`` (linear, half) with OpenImageIO,
    scanlines repeated to their physical aspect. Written in chunks of scanlines, so a billboard's
    image (6000 x 4000 pixels) never exists at full size in memory.

    ``image`` (rows, columns, 3) linear RGB in [0, 1] under each physical pixel column (e.g. the
    backlight fitted through the print, :func:`lenticad.simulation.backlight_fit.traced_backlight`);
    :func:`backlight_image` (the paper's per-lens colours) if None."""
    import OpenImageIO as oiio

    from ..color import linear_to_srgb

    img = backlight_image(layout) if image is None else np.asarray(image, dtype=np.float64)
    if img.shape != (layout.rows, layout.sampling.columns, 3):
        raise ValueError(f"backlight image: expected {(layout.rows, layout.sampling.columns, 3)}, got {img.shape}")
    geo = backlight_geometry(layout)
    rep = geo["scanline_repeat"]
    height, width = img.shape[0] * rep, img.shape[1]
    encoders = (
        (".png", "uint8", lambda b: np.rint(linear_to_srgb(b) * 255).astype(np.uint8)),
        (".exr", "half", lambda b: b.astype(np.float32)),
    )
    paths = []
    for suffix, fmt, encode in encoders:
        path = Path(out_dir) / f"{stem}{suffix}"
        out = oiio.ImageOutput.create(str(path))
        spec = oiio.ImageSpec(width, height, 3, fmt)
        spec.attribute("DateTime", "")  # OpenImageIO stamps the time otherwise: reruns must be identical
        if "dpi" in geo:  # physical size for printing software (PNG pHYs; EXR attributes)
            spec.attribute("XResolution", float(geo["dpi"][0]))
            spec.attribute("YResolution", float(geo["dpi"][1]))
            spec.attribute("ResolutionUnit", "in")
        if out is None or not out.open(str(path), spec):
            raise OSError(f"cannot write {path}: {oiio.geterror()}")
        for r0 in range(0, img.shape[0], rows_per_chunk):
            r1 = min(img.shape[0], r0 + rows_per_chunk)
            block = np.ascontiguousarray(encode(np.repeat(img[r0:r1], rep, axis=0)))
            if not out.write_scanlines(r0 * rep, r1 * rep, 0, block):
                raise OSError(f"cannot write {path}: {out.geterror()}")
        out.close()
        paths.append(path)
    return paths
