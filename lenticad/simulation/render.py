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

from ..layout import Layout
from ..metrics import psnr_db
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
        return {
            "adaptive_db": psnr_db(layout.mse(adaptive)),
            "regular_db": {str(w): psnr_db(layout.mse(e)) for w, e in sorted(regular.items())},
        }

    own = section(layout.error, layout.regular_error)
    table: dict[str, Any] = {**own, "error_model": layout.error_model, layout.error_model: own}
    table["layout"] = f"regular, {layout.regular_px} px (this layout)" if layout.regular_px else "adaptive"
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
    from ..color import linear_to_srgb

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
    """Bar chart of the PSNR of the adaptive layout and of each regular lenticular: bars from 0 dB with
    their values printed, one group per error model in the table (the solved one first)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    solved = table.get("error_model", "pinhole")
    models = [solved] + [m for m in ("optics", "pinhole") if m in table and m != solved]
    labels = [table.get("layout", "adaptive")] + [f"{w} px" for w in table["regular_db"]]
    fig, ax = plt.subplots(figsize=(max(5.0, 0.8 * len(labels) + 2.0), 3.6), dpi=120)
    width = 0.8 / len(models)
    top = 0.0
    for i, m in enumerate(models):
        sec = table.get(m, table)
        values = [sec["adaptive_db"]] + [sec["regular_db"][w] for w in table["regular_db"]]
        finite = [v if math.isfinite(v) else 0.0 for v in values]
        top = max(top, max(finite))
        xs = np.arange(len(labels)) + (i - (len(models) - 1) / 2) * width
        colours = ["tab:red" if j == 0 else "tab:gray" for j in range(len(labels))]
        bars = ax.bar(
            xs,
            finite,
            width * 0.95,
            color=colours,
            alpha=1.0 if i == 0 else 0.45,
            label=f"{m} model" + (" (optimised)" if m == solved else ""),
        )
        for b, v in zip(bars, values):
            ax.text(
                b.get_x() + b.get_width() / 2,
                b.get_height(),
                "inf" if not math.isfinite(v) else f"{v:.1f}",
                ha="center",
                va="bottom",
                fontsize=6,
                rotation=90,
            )
    ax.set_xticks(np.arange(len(labels)), labels, rotation=45)
    ax.set_ylim(0, top * 1.18 + 1e-9)  # from 0: the gaps are not exaggerated
    ax.set_ylabel("PSNR vs input (dB), higher is better")
    ax.set_title("Adaptive (red) vs regular lenticulars of each lens width (gray)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(
        path,
        metadata={
            "Description": "PSNR of the adaptive print and of every regular lenticular, "
            f"error models: {', '.join(models)}; bars start at 0 dB"
        },
    )
    plt.close(fig)


def plot_epis(epi_in: np.ndarray | None, epi_out: np.ndarray, row: int, path: Path) -> None:
    """Labelled EPIs of scanline ``row``: the input light field above, what the print emits below
    (images (U*scale, n, 3) in [0, 1]); x is the print's column, y the viewing direction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("input light field (resampled to the print)", epi_in)] if epi_in is not None else []
    panels.append(("print (pinhole simulation of the layout)", epi_out))
    h, w = epi_out.shape[:2]
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(max(4.0, w / 60), 1.2 + 1.6 * len(panels)), dpi=120, squeeze=False
    )
    for ax, (title, img) in zip(axes[:, 0], panels):
        ax.imshow(np.clip(img, 0, 1), aspect="auto", interpolation="nearest", extent=(0, w, img.shape[0], 0))
        ax.set_title(f"{title}, scanline {row}", fontsize=8)
        ax.set_ylabel("viewing direction\n(angular sample)", fontsize=7)
        ax.set_yticks([])
    axes[-1, 0].set_xlabel("print column (pixel)", fontsize=7)
    fig.tight_layout()
    desc = f"EPI of scanline {row}: " + ("input above, print below" if epi_in is not None else "print only")
    fig.savefig(path, metadata={"Description": desc})
    plt.close(fig)


def _epi_image(epi: np.ndarray, encoding: str, scale: int) -> np.ndarray:
    """(U, n, C) EPI -> image with each angular sample ``scale`` pixels tall."""
    img = _display(epi, encoding)
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return np.repeat(img, scale, axis=0)


def simulate_pinhole(
    layout: Layout,
    out_dir: str | Path,
    grid: np.ndarray | None = None,
    other: dict[str, tuple[float, dict[int, float]]] | None = None,
) -> dict[str, Any]:
    """Simulate the ideal (pinhole) print and write views, EPIs, ``psnr.json`` and ``psnr.png``.

    Parameters
    ----------
    layout : Layout
    out_dir : str or Path
        Receives ``views/view_NNN.png`` (one per angular sample), ``epi_output.png``, and with
        ``grid`` ``epi_input_vs_output.png``; ``psnr.json``/``psnr.png``.
    grid : (U, rows, n, C) float array, optional
        The solver's input (the resampled light field): the input-vs-output EPI.
    other : dict, optional
        ``{model name: (adaptive error, {width: regular error})}`` of the error model the layout was
        not solved with (:func:`lenticad.pipeline.other_model_errors`), for the second PSNR section.

    Returns
    -------
    dict
        The PSNR table written to ``psnr.json``.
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
        plot_epis(epi_in, epi_out, mid, out / "epi_input_vs_output.png")
    table = psnr_table(layout, other)
    (out / "psnr.json").write_text(json.dumps(_json_safe(table), indent=1) + "\n", encoding="utf-8")
    plot_psnr(table, out / "psnr.png")
    return table
