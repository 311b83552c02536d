"""Pictures and tables of lens designs: Figure-4-style ray diagrams and the image-surface comparison."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..optics.lens_models import lens_model
from ..optics.lens_trace import trace_lens, view_angles_deg
from ..optics.raytrace import OK
from .lenses import IMAGE_SURFACES, MODELS, DesignSpec, LensDesign, design_lens

#: Focus-error reductions against the planar aspheric design the paper reports (Section 4.2:
#: n = 1.47, 5 mm lens, 30 degrees): axis-aligned patches and tilted facets.
PAPER_REDUCTION_PERCENT = {"patches": 17.5, "facets": 20.8}


def plot_ray_diagram(design: LensDesign, path: Path, rays_shown: int = 11) -> None:
    """Lens profile, image surface beneath, and each view's bundle in its own colour (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = design.spec
    r = design.half_width_mm
    trace = trace_lens(
        design.surface,
        design.image,
        r,
        spec.index,
        view_angles_deg(spec.fov_deg, spec.views) + design.rotation_deg,
        rays_shown,
    )
    fig, ax = plt.subplots(figsize=(5.0, 6.0), dpi=130)
    x = np.linspace(-r, r, 400)
    depth = design.image.depth(x, r)
    ax.fill_between(x, -design.surface.sag(x), -depth, color="#d8ecf7", zorder=0)
    ax.plot(x, -design.surface.sag(x), color="k", lw=1.2)
    ax.plot(x, -depth, color="0.25", lw=2.0, drawstyle="steps-mid" if design.image.type.stepped else "default")
    colours = plt.cm.viridis(np.linspace(0, 1, spec.views))
    top = 0.6 * design.width_mm
    for j in range(spec.views):
        for k in range(rays_shown):
            if trace.status[j, k] != OK:
                continue
            sx, sz = trace.x_surface[j, k], trace.z_surface[j, k]
            ox, oz = trace.origin_x[j, k], trace.origin_z[j, k]
            s = (top - sz) / (oz - sz)
            ax.plot(
                [sx + s * (ox - sx), sx, trace.x_image[j, k]], [top, sz, trace.z_image[j, k]], color=colours[j], lw=0.6
            )
    p = design.pixel_mm
    for i in range(spec.views + 1):
        xb = -r + i * p
        ax.plot(
            [xb, xb],
            [-design.thickness_mm - 0.04 * design.width_mm, -design.thickness_mm - 0.08 * design.width_mm],
            color="k",
            lw=0.8,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_title(
        f"{spec.model}, {design.image.kind} image surface\nW = {design.width_mm:g} mm, F = {spec.fov_deg:g} deg, "
        f"n = {spec.index:g}, {spec.views} views: rms {design.rms_px:.3f} px",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def comparison(fov_deg: float, index: float, views: int, width_mm: float, **spec_kw) -> list[dict[str, Any]]:
    """Every model x image surface at one width: rms focus error and reduction against planar."""
    rows = []
    for model in MODELS:
        planar = None
        for surface in IMAGE_SURFACES:
            d = design_lens(DesignSpec(fov_deg, index, views, model, surface, **spec_kw), width_mm)
            if not d.image.type.shaped:  # the first, the planar design the others are compared with
                planar = d
            reduction = 100.0 * (1.0 - d.rms_px / planar.rms_px) if planar.rms_px > 0 else 0.0
            rows.append(
                {
                    "model": model,
                    "image_surface": surface,
                    "rms_px": d.rms_px,
                    "mean_view_rms_px": float(np.mean(d.per_view_rms_px)),
                    "worst_view_rms_px": float(np.max(d.per_view_rms_px)),
                    "reduction_vs_planar_percent": reduction,
                    "paper_reduction_percent": PAPER_REDUCTION_PERCENT.get(surface)
                    if lens_model(model).conic
                    else None,
                }
            )
    return rows


def comparison_markdown(rows: list[dict[str, Any]], title: str) -> str:
    """The model × image-surface comparison ``rows`` as a Markdown table under ``title``."""
    lines = [
        f"### {title}",
        "",
        "| model | image surface | rms focus error (px) | mean view rms (px) | worst view (px) | reduction vs "
        "planar | paper |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        paper = f"{r['paper_reduction_percent']:.1f} %" if r["paper_reduction_percent"] is not None else ""
        lines.append(
            f"| {r['model']} | {r['image_surface']} | {r['rms_px']:.4f} | {r['mean_view_rms_px']:.4f} | "
            f"{r['worst_view_rms_px']:.4f} | {r['reduction_vs_planar_percent']:.1f} % | {paper} |"
        )
    return "\n".join(lines)


def write_comparison(rows: list[dict[str, Any]], out_dir: Path, title: str) -> None:
    """Write the comparison as ``comparison.md`` and ``comparison.json`` into ``out_dir``."""
    (out_dir / "comparison.json").write_text(json.dumps(rows, indent=1) + "\n")
    (out_dir / "comparison.md").write_text(comparison_markdown(rows, title) + "\n")
