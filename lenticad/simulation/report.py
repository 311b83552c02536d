"""Writing a scene simulation: views, parallax animation, EPI, metrics, crosstalk and viewing-angle figures, report."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..layout import NO_LENS_WIDTH, Layout
from .render import _display, write_png


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _aspect(img: np.ndarray, profile) -> np.ndarray:
    return np.repeat(img, max(1, int(round(profile.scanline_height_mm / profile.pixel_pitch_mm))), axis=0)


def write_animation(frames: list[np.ndarray], path: Path, fps: float = 6.0) -> None:
    """A looping motion-parallax GIF (there and back) with matplotlib's Pillow writer."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    seq = frames + frames[-2:0:-1]
    h, w = frames[0].shape[:2]
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.axis("off")
    im = ax.imshow(seq[0], interpolation="nearest")
    anim = FuncAnimation(fig, lambda i: [im.set_data(seq[i])], frames=len(seq))
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)


#: Crosstalk below this (percent) is drawn at it: the figure's log axis needs a floor.
CROSSTALK_FLOOR_PERCENT = 1e-3


def crosstalk_figures(
    designs: dict, widths: list[int], index: float, rays: int, out: Path, printed=None, angle_steps: int | None = None
) -> dict[str, Any]:
    """ISO 19263-1-style crosstalk per view and relative luminance against angle, from ray traces
    of the lenses as simulated (through ``printed``, the printed-surface model, when voxels are on).

    Crosstalk of view j = light of the bundle at view j's centre angle landing on any pixel but view
    j's own (including the neighbours') / light landing on view j's pixel, in percent. The figure's
    crosstalk axis is logarithmic (designed lenses leak thousandths of a percent, printed ones
    percents), values below :data:`CROSSTALK_FLOOR_PERCENT` drawn at it; the exact values are in
    ``scene.json``.
    """
    from ..optics.landing import ANGLE_STEPS, landing_table

    plt = _plt()
    fig1, ax1 = plt.subplots(figsize=(5.5, 3.4), dpi=120)
    fig2, ax2 = plt.subplots(figsize=(5.5, 3.4), dpi=120)
    data: dict[str, Any] = {}
    worst = 0.0
    for w in widths:
        d = designs[w]
        tab = landing_table(d, index, rays, printed, angle_steps=angle_steps or ANGLE_STEPS)
        F = d.spec.fov_deg
        centres = -F / 2 + (np.arange(w) + 0.5) * F / w
        frac = tab.lookup(centres)
        intended = frac[np.arange(w), (w - 1 - np.arange(w)) + w]
        others = frac.sum(axis=1) - intended
        crosstalk = 100.0 * others / np.maximum(intended, 1e-12)
        own = tab.fractions[:, w : 2 * w].sum(axis=1)
        data[str(w)] = {"view_angles_deg": centres.tolist(), "crosstalk_percent": crosstalk.tolist()}
        worst = max(worst, float(crosstalk.max()))
        ax1.plot(centres, np.maximum(crosstalk, CROSSTALK_FLOOR_PERCENT), marker="o", ms=3, label=f"{d.width_mm:g} mm")
        ax2.plot(tab.angles_deg, own, label=f"{d.width_mm:g} mm")
    ax1.set_yscale("log")
    ax1.axhline(CROSSTALK_FLOOR_PERCENT, color="0.6", lw=0.6, ls=":")
    surface = "as printed" if printed is not None else "as designed"
    for ax, title, ylabel in (
        (
            ax1,
            f"Crosstalk per view, lenses {surface} (worst {worst:.3g} %)",
            f"crosstalk (%), log; < {CROSSTALK_FLOOR_PERCENT:g} % drawn at the dotted line",
        ),
        (ax2, f"Light reaching the lens's own pixels, lenses {surface}", "relative luminance"),
    ):
        ax.set_xlabel("viewing angle (deg)")
        ax.set_ylabel(ylabel, fontsize=7)
        ax.set_title(title, fontsize=8)
        ax.legend(fontsize=6, ncol=2)
    fig1.tight_layout()
    fig1.savefig(out / "crosstalk.png")
    fig2.tight_layout()
    fig2.savefig(out / "viewing_angle.png")
    plt.close(fig1)
    plt.close(fig2)
    return data


def solved_viewer_line(layout: Layout, scene) -> str:
    """The viewer the layout was solved for, how far the scene's viewer is from it, and the scanline check."""
    line = _solved_viewer(layout, scene)
    chk = layout.scanline_check
    if chk:
        from .scanline_check import sources_text

        taken = sources_text(chk, "the regular {} px")
        line += (
            f" Every scanline was checked under {Path(chk['scene']).name} ({', '.join(chk['effects'])}) against the "
            f"regular lenticulars and taken from whichever that scene shows best: {taken}."
        )
    return line


def _solved_viewer(layout: Layout, scene) -> str:
    v = layout.viewing or {}
    if layout.error_model != "optics":
        return (
            f"Solved with the {layout.error_model} model (no viewer); this scene's viewer is "
            f"{scene.viewer_distance_mm:g} mm away."
        )
    if v.get("every_direction") or not v:
        return (
            "Solved with every direction of each lens's field alike (no viewer); this scene's viewer is "
            f"{scene.viewer_distance_mm:g} mm away, path {scene.path_mm[0]:g} .. {scene.path_mm[1]:g} mm."
        )
    d, (a, b) = float(v["distance_mm"]), v["path_mm"]
    beyond = max(0.0, a - scene.path_mm[0]) + max(0.0, scene.path_mm[1] - b)
    if v.get("zone_mm"):
        near, far = (float(x) for x in v["zone_mm"])
        D = scene.viewer_distance_mm
        where = "inside" if near <= D <= far else ("nearer than" if D < near else "farther than")
        return (
            f"Solved for a viewing zone {near:g} .. {far:g} mm away, path {a:g} .. {b:g} mm; this scene's viewer is "
            f"{D:g} mm away ({where} the zone), path {scene.path_mm[0]:g} .. {scene.path_mm[1]:g} mm ({beyond:g} mm "
            "of it outside the solve's path)."
        )
    if abs(scene.viewer_distance_mm - d) <= 1e-9 and beyond <= 1e-9 and scene.path_mm == (a, b):
        return f"Solved for this scene's viewer: {d:g} mm away, path {a:g} .. {b:g} mm."
    return (
        f"Solved for a viewer {d:g} mm away, path {a:g} .. {b:g} mm; this scene's viewer is "
        f"{scene.viewer_distance_mm:g} mm away ({scene.viewer_distance_mm / d:.2f}x the solve's distance), path "
        f"{scene.path_mm[0]:g} .. {scene.path_mm[1]:g} mm ({beyond:g} mm of it outside the solve's path). "
        "`lenticad optimize --scene SCENE.toml` solves for the scene's viewer."
    )


class StageClock(NamedTuple):
    """The seconds each stage of a scene's simulation took (name -> (ran, seconds)) and when it started
    (``time.perf_counter()``; None: the table accounts for the stages alone)."""

    stages: dict[str, tuple[bool, float]]
    t_start: float | None = None


def write_scene_report(
    out: Path,
    layout: Layout,
    profile,
    scene,
    sim,
    metrics_all: dict,
    designs: dict,
    clock: StageClock | None = None,
) -> dict[str, Any]:
    """Write views, animation, EPI, PSNR plot, crosstalk figures (only when lenses were simulated),
    ``scene.json`` and ``report.md``. ``clock.stages`` (name -> (ran, seconds)) is completed with the figures'
    time; with ``clock.t_start`` the table accounts for the whole wall time since then."""
    t_fig = time.perf_counter()
    stages = dict(clock.stages) if clock else {}
    _write_view_figures(out, layout, profile, sim, metrics_all)
    lens_widths = sorted({int(w) for w in np.unique(layout.widths)} - {NO_LENS_WIDTH})
    lenses_on = any(d["effect"] == "lenses" and d["on"] for d in sim.decisions)
    stages["figures"] = (True, time.perf_counter() - t_fig)
    crosstalk = {}
    t0 = time.perf_counter()
    if lenses_on and lens_widths:  # the figures come from ray traces: only when the lenses were traced
        from ..optics.printed import PrintedSurfaceModel

        voxels_on = any(d["effect"] == "voxels" and d["on"] for d in sim.decisions)
        crosstalk = crosstalk_figures(
            designs,
            lens_widths,
            profile.clear_refractive_index,
            scene.rays_per_pixel,
            out,
            printed=PrintedSurfaceModel.from_profile(profile) if voxels_on else None,
            angle_steps=scene.angle_steps,
        )
    stages["crosstalk figures"] = (bool(lenses_on and lens_widths), time.perf_counter() - t0)
    wall_s = None
    if clock is not None and clock.t_start is not None:
        wall_s = time.perf_counter() - clock.t_start
        accounted = sum(v for _, v in stages.values())
        stages["other (bookkeeping between stages)"] = (True, max(0.0, wall_s - accounted))
    result = {
        "scene": {k: (list(v) if isinstance(v, tuple) else v) for k, v in scene.__dict__.items()},
        "effects": sim.decisions,
        "timings_s": sim.timings_s,
        "stages": [{"stage": k, "ran": ran, "seconds": sec} for k, (ran, sec) in stages.items()],
        "metrics": metrics_all,
        "crosstalk": crosstalk,
        "trace": getattr(sim, "trace", None),
    }
    if wall_s is not None:
        result["wall_s"] = wall_s  # up to writing scene.json and report.md
    (out / "scene.json").write_text(json.dumps(result, indent=1, default=float) + "\n", encoding="utf-8")
    lines = _report_lines(layout, scene, sim, result, stages) + _metrics_lines(metrics_all)
    figures = "`scene_views/`, `parallax.gif`, `scene_epi.png`, `scene_psnr.png`"
    if crosstalk:
        figures += ", `crosstalk.png`, `viewing_angle.png`"
    lines += ["", f"Figures: {figures}."]
    (out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return result


def _write_view_figures(out: Path, layout: Layout, profile, sim, metrics_all: dict) -> None:
    """The scene's views (PNG each), ``parallax.gif``, ``scene_epi.png`` and ``scene_psnr.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "scene_views").mkdir(exist_ok=True)
    frames = []
    for i, v in enumerate(sim.views):
        img = _display(v, layout.values)
        if img.shape[2] == 1:
            img = np.repeat(img, 3, axis=2)
        img = _aspect(img, profile)
        write_png(out / "scene_views" / f"view_{i:03d}.png", img)
        frames.append(np.clip(img, 0, 1))
    write_animation(frames, out / "parallax.gif")
    mid = layout.rows // 2
    epi = _display(sim.views[:, mid], layout.values)
    write_png(out / "scene_epi.png", np.repeat(np.repeat(epi, 3, axis=2) if epi.shape[2] == 1 else epi, 8, axis=0))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    x = sim.positions_mm
    for key, label in (("adaptive", "adaptive"), ("regular", "best regular")):
        if key in metrics_all:
            ax.plot(x, [p if p is not None else np.nan for p in metrics_all[key]["psnr_db"]], marker="o", label=label)
    ax.set_xlabel("viewer position (mm)")
    ax.set_ylabel("PSNR vs input (dB)")
    if "adaptive" in metrics_all:
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no input light field: no PSNR", ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(out / "scene_psnr.png")
    plt.close(fig)


def _report_lines(layout: Layout, scene, sim, result: dict, stages: dict) -> list[str]:
    """``report.md`` up to the metrics: the scene, the viewer the layout was solved for, the trace, the effects
    and the time per stage."""
    lines = [
        "# Simulation report",
        "",
        f"Scene: {scene.source}; viewer at {scene.viewer_distance_mm:g} mm, "
        f"path {scene.path_mm[0]:g} .. {scene.path_mm[1]:g} mm, {scene.views} views.",
        "",
        solved_viewer_line(layout, scene),
        "",
    ]
    if getattr(sim, "trace", None):
        tr = sim.trace
        lines += [
            f"Views from the physical trace of the print as exported (`trace`): {tr['rays']:,} rays, "
            f"{100 * tr['lost_fraction']:.2f} % of them lost (left through a wall or the top into the dark room).",
            "",
        ]
        if "out_of_gamut_pixels" in tr:
            lines += [
                f"The colour image plane as the colour printer halftones it: {tr['out_of_gamut_pixels']:,} of "
                f"{tr['pixels']:,} pixels are outside its gamut (printed as the nearest mix of its resins).",
                "",
            ]
    lines += [
        "## Effects",
        "",
        "| effect | simulated | why |",
        "|---|---|---|",
    ]
    lines += [f"| {d['effect']} | {'yes' if d['on'] else 'no'} | {d['reason']} |" for d in sim.decisions]
    lines += ["", "## Time per stage", "", "| stage | ran | seconds |", "|---|---|---:|"]
    lines += [f"| {k} | {'yes' if ran else 'no'} | {sec:.3f} |" for k, (ran, sec) in stages.items()]
    if "wall_s" in result:
        lines.append(f"| **total (wall)** | | **{result['wall_s']:.3f}** |")
    return lines


def _metrics_lines(metrics_all: dict) -> list[str]:
    """``report.md``'s tables against the input light field: the adaptive print, the best regular one and every
    regular lenticular under the same scene."""
    lines = ["", "## Against the input light field", "", "| print | mean PSNR (dB) | mean SSIM |", "|---|---:|---:|"]
    for key in ("adaptive", "regular"):
        if key in metrics_all:
            ps = [p for p in metrics_all[key]["psnr_db"] if p is not None]
            lines.append(
                f"| {key}{' (' + str(metrics_all['regular_width']) + ' px)' if key == 'regular' else ''} | "
                f"{np.mean(ps) if ps else math.inf:.2f} | {np.mean(metrics_all[key]['ssim']):.4f} |"
            )
    if "regular_by_width" in metrics_all:
        model = metrics_all["error_model"]
        lines += [
            "",
            f"## Every regular lenticular under the same scene (pixels solved with the {model} model)",
            "",
            "| regular width (px) | mean PSNR (dB) | mean SSIM |",
            "|---:|---:|---:|",
        ]
        for w, m in metrics_all["regular_by_width"].items():
            star = " (best)" if int(w) == metrics_all["regular_width"] else ""
            lines.append(f"| {w}{star} | {_mean(m['psnr_db']):.2f} | {np.mean(m['ssim']):.4f} |")
    if "delta_e2000" in metrics_all.get("adaptive", {}):
        lines += ["", "## Colour difference (mean CIEDE2000, lower is better)", "", "| print | mean CIEDE2000 |"]
        lines.append("|---|---:|")
        for key, m in (("adaptive", metrics_all["adaptive"]), *metrics_all.get("regular_by_width", {}).items()):
            name = key if key == "adaptive" else f"regular {key} px"
            lines.append(f"| {name} | {np.mean(m['delta_e2000']):.2f} |")
    return lines


def regular_scene_metrics(
    layout: Layout, profile, scene, grid: np.ndarray, ref: np.ndarray, decisions: list, progress=None
) -> dict[str, Any]:
    """``{"<w>": {"psnr_db": [...], "ssim": [...]}}``: every regular lenticular of the layout's baselines, its
    pixels solved with the layout's error model, simulated under the same scene, effects and input."""
    return regular_scene_metrics_under(layout, profile, scene, grid, ref, {"": decisions}, progress)[""]


def regular_scene_metrics_under(
    layout: Layout, profile, scene, grid: np.ndarray, ref: np.ndarray, decision_sets: dict, progress=None
) -> dict[str, dict[str, Any]]:
    """:func:`regular_scene_metrics` under several sets of effects at once (each regular layout solved once):
    ``{name: {"<w>": metrics}}`` for every ``name: decisions`` of ``decision_sets``."""
    from ..solver.distribution import regular_layout
    from ..solver.landing import profile_transfer
    from ..solver.lenses import lens_designs
    from .scene import for_layout
    from .simulator import colour_metric_encoding, metrics, needs_designs, simulate_views

    scene = for_layout(scene, layout, profile)  # the lenses the layout was solved for, unless the scene names others
    widths = sorted(layout.regular_error)
    transfer = viewing = None
    if layout.error_model == "optics":
        from ..solver.optics_model import layout_viewing

        transfer = profile_transfer(
            profile, widths, layout.sampling.angular_samples, model=scene.model, image_surface=scene.image_surface
        )
        viewing = layout_viewing(layout, profile)
    out: dict[str, dict[str, Any]] = {name: {} for name in decision_sets}
    need = any(needs_designs(d) for d in decision_sets.values())
    for w in widths:
        reg = regular_layout(
            grid,
            w,
            error_model=layout.error_model,
            transfer=transfer,
            viewing=viewing,
            sampling=layout.sampling,
            values=layout.values,
            profile=layout.profile,
        )
        reg_designs = lens_designs(reg, profile, model=scene.model, image_surface=scene.image_surface) if need else {}
        for name, decisions in decision_sets.items():
            reg_sim = simulate_views(reg, profile, scene, reg_designs, decisions=[dict(d) for d in decisions])
            out[name][str(w)] = metrics(reg_sim.views, ref, colour_metric_encoding(scene, reg))
        if progress:
            progress()
    return out


def _mean(values) -> float:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else math.inf


def run_scene(layout: Layout, profile, scene, out: Path, grid: np.ndarray | None) -> dict[str, Any]:
    """Simulate ``scene`` for the layout (and, given the input grid, every regular lenticular) and write
    everything; lens designs are made only when a chosen effect looks at the lenses."""
    from .scene import for_layout

    scene = for_layout(scene, layout, profile)
    from ..solver.lenses import lens_designs
    from .simulator import (
        choose_effects,
        colour_metric_encoding,
        metrics,
        needs_designs,
        reference_views,
        simulate_views,
    )

    t_start = time.perf_counter()
    stages: dict[str, tuple[bool, float]] = {}
    decisions = choose_effects(scene, layout, {}, profile, None) if scene.simulate != "auto" else None
    t0 = time.perf_counter()
    designs = {}
    if decisions is None or needs_designs(decisions):
        designs = lens_designs(layout, profile, model=scene.model, image_surface=scene.image_surface)
    stages["lens designs"] = (bool(designs), time.perf_counter() - t0)
    t0 = time.perf_counter()
    sim = simulate_views(layout, profile, scene, designs, decisions)
    sim_s = time.perf_counter() - t0
    for name, sec in sim.timings_s.items():
        stages[f"simulation: {name}"] = (True, sec)
    stages["simulation: rest"] = (True, max(0.0, sim_s - sum(sim.timings_s.values())))
    metrics_all: dict[str, Any] = {}
    if grid is not None:
        t0 = time.perf_counter()
        # a gray print over a white backlight is scored against the gray light field; over the colour backlight
        # (which approximates the colours) against the colour one
        gray = any(d["effect"] == "gray" and d["on"] for d in sim.decisions) and scene.backlight == "white"
        ref = reference_views(grid, layout, profile, scene, gray)
        metrics_all["adaptive"] = metrics(sim.views, ref, colour_metric_encoding(scene, layout))
        metrics_all["error_model"] = layout.error_model
        stages["reference and metrics"] = (True, time.perf_counter() - t0)
        t0 = time.perf_counter()
        if layout.regular_error:
            by_width = regular_scene_metrics(layout, profile, scene, grid, ref, sim.decisions)
            metrics_all["regular_by_width"] = by_width
            best = max(by_width, key=lambda w: _mean(by_width[w]["psnr_db"]))
            metrics_all["regular"] = by_width[best]
            metrics_all["regular_width"] = int(best)
        stages["regular lenticulars (same scene)"] = (bool(layout.regular_error), time.perf_counter() - t0)
    return write_scene_report(out, layout, profile, scene, sim, metrics_all, designs, StageClock(stages, t_start))
