"""Pinhole simulation: the light field a Layout emits, its views and EPIs, and the PSNR table.

Under the pinhole model every element of width ``w`` emits, at each of its ``w`` columns, the
value of angular bin ``j`` into bin ``j``'s directions. An angular sample ``u`` (spanning
``[u, u+1)``) that straddles two bins receives their overlap-weighted average, which is what a
camera integrating over that sample's angle would record.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..layout import Layout, psnr_db
from ..solver.reference import bin_overlaps


def emitted_lightfield(layout: Layout, rows: slice | None = None) -> np.ndarray:
    """The emitted light field of ``layout``.

    Parameters
    ----------
    rows : slice, optional
        Scanlines to simulate (all by default).

    Returns
    -------
    (U, R, n, C) float64
    """
    s = layout.sampling
    U = s.angular_samples
    row_ids = range(s.rows)[rows] if rows is not None else range(s.rows)
    out = np.empty((U, len(row_ids), s.columns, s.channels))
    overlaps: dict[int, np.ndarray] = {}
    for i, r in enumerate(row_ids):
        widths = layout.scanline_widths(r).astype(np.int64)
        starts = np.concatenate(([0], np.cumsum(widths)[:-1]))
        px = layout.pixels[r]
        for w in np.unique(widths):
            o = overlaps.setdefault(int(w), bin_overlaps(U, int(w)))  # (w, U), columns sum to 1
            st = starts[widths == w]
            bins = px[st[:, None] + np.arange(w)[None, :]]  # (m, w, C) bin values
            rays = np.einsum("ju,mjc->umc", o, bins)  # (U, m, C)
            cols = st[:, None] + np.arange(w)[None, :]  # (m, w)
            out[:, i, cols, :] = rays[:, :, None, :]
    return out


def psnr_table(layout: Layout, other: dict[str, tuple[float, dict[int, float]]] | None = None) -> dict[str, Any]:
    """``{"adaptive_db": float, "regular_db": {"<width px>": float}, "error_model": str, <model>: {...}}``.

    ``adaptive_db``/``regular_db`` are for the error model the layout was solved with; a section per
    error model (``pinhole``, ``optics``) holds the same pair, from the layout's errors for its own
    model and from ``other[model] = (adaptive error, {width: regular error})`` for the others
    (:func:`lenticad.solver.distribution.layout_model_error`).
    PSNR = 10 log10(1 / MSE) with MSE = total error / (U · n · rows · C), peak 1.
    """
    def section(adaptive: float, regular: dict[int, float]) -> dict[str, Any]:
        return {"adaptive_db": psnr_db(layout.mse(adaptive)),
                "regular_db": {str(w): psnr_db(layout.mse(e)) for w, e in sorted(regular.items())}}

    own = section(layout.error, layout.regular_error)
    table: dict[str, Any] = {**own, "error_model": layout.error_model, layout.error_model: own}
    for name, (adaptive, regular) in (other or {}).items():
        if name != layout.error_model:
            table[name] = section(adaptive, regular)
    return table


def _json_safe(table: Any) -> Any:
    """PSNR table for JSON: a perfect reproduction (infinite PSNR) is written as null."""
    if isinstance(table, dict):
        return {k: _json_safe(v) for k, v in table.items()}
    if isinstance(table, float) and not math.isfinite(table):
        return None
    return table


def _display(values: np.ndarray, encoding: str) -> np.ndarray:
    from ..lightfield import linear_to_srgb

    v = np.asarray(values, dtype=np.float64)
    return linear_to_srgb(v) if encoding == "linear" else np.clip(v, 0.0, 1.0)


def write_png(path: Path, image: np.ndarray) -> None:
    """Write an (H, W, C) image in [0, 1] as 8-bit PNG with OpenImageIO."""
    import OpenImageIO as oiio

    img = np.ascontiguousarray(np.clip(np.rint(np.asarray(image) * 255.0), 0, 255).astype(np.uint8))
    if img.ndim == 2:
        img = img[:, :, None]
    h, w, c = img.shape
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise OSError(f"cannot create {path}: {oiio.geterror()}")
    try:
        if not out.open(str(path), oiio.ImageSpec(w, h, c, "uint8")) or not out.write_image(img):
            raise OSError(f"cannot write {path}: {out.geterror()}")
    finally:
        out.close()


def _physical_aspect(image: np.ndarray, layout: Layout) -> np.ndarray:
    """Repeat scanlines so one display pixel shows at its physical aspect (scanline / pitch)."""
    s = layout.sampling
    if not s.pixel_pitch_mm or not s.scanline_height_mm:
        return image
    repeat = max(1, int(round(s.scanline_height_mm / s.pixel_pitch_mm)))
    return np.repeat(image, repeat, axis=0)


def plot_psnr(table: dict[str, Any], path: Path) -> None:
    """Bar chart of the PSNR of the adaptive layout and of each regular lenticular."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = ["adaptive"] + [f"{w} px" for w in table["regular_db"]]
    values = [table["adaptive_db"]] + list(table["regular_db"].values())
    finite = [v if math.isfinite(v) else 0.0 for v in values]
    fig, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(labels) + 1.5), 3.2), dpi=120)
    ax.bar(labels, finite, color=["tab:red"] + ["tab:gray"] * (len(labels) - 1))
    ax.set_ylabel("PSNR (dB)")
    ax.set_title(f"PSNR ({table.get('error_model', 'pinhole')} model): adaptive vs regular lenticulars")
    lo = min(finite) - 3.0
    ax.set_ylim(bottom=max(0.0, lo))
    ax.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _epi_image(epi: np.ndarray, encoding: str, scale: int) -> np.ndarray:
    """(U, n, C) EPI -> image with each angular sample ``scale`` pixels tall."""
    img = _display(epi, encoding)
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return np.repeat(img, scale, axis=0)


def simulate_pinhole(layout: Layout, out_dir: str | Path, grid: np.ndarray | None = None,
                     other: dict[str, tuple[float, dict[int, float]]] | None = None) -> dict[str, Any]:
    """Simulate the ideal print and write views, EPIs, ``psnr.json`` and ``psnr.png`` into ``out_dir``.

    ``grid`` (U, rows, n, C), the solver's input, adds input-vs-output EPI comparisons.
    Returns the PSNR table.
    """
    out = Path(out_dir)
    (out / "views").mkdir(parents=True, exist_ok=True)
    emitted = emitted_lightfield(layout)
    s = layout.sampling
    for u in range(s.angular_samples):
        write_png(out / "views" / f"view_{u:03d}.png", _physical_aspect(_display(emitted[u], layout.values), layout))
    mid = s.rows // 2
    scale = max(1, int(math.ceil(96 / s.angular_samples)))
    epi_out = _epi_image(emitted[:, mid], layout.values, scale)
    write_png(out / "epi_output.png", epi_out)
    if grid is not None:
        epi_in = _epi_image(grid[:, mid], layout.values, scale)
        gap = np.ones((4, epi_in.shape[1], 3))
        write_png(out / "epi_input_vs_output.png", np.concatenate([epi_in, gap, epi_out], axis=0))
    table = psnr_table(layout, other)
    (out / "psnr.json").write_text(json.dumps(_json_safe(table), indent=1) + "\n", encoding="utf-8")
    plot_psnr(table, out / "psnr.png")
    return table
