"""Every scanline of a solved layout checked under the scene it is solved for, against the regular lenticulars.

The optics solve ranks layouts by its model of a lens (the landing pixels, the crossing of deeper neighbours'
black charged per width step for a typical neighbour). The scene's simulation (the physical trace of the print
as the export builds it, its backlight and gray conversion) is the judge, and it sees more: the neighbours'
actual black, colour backlights, baffles. Each scanline of the print is a cross-section of its own under the
trace, so a scanline can be taken from whichever candidate the judge scores best there: the adaptive solve's
or the same scanline of a regular lenticular whose pixels are solved alike (same error model, lenses and
viewer). The choice maximises the judge's own metric, the mean over views of each view's PSNR, by
coordinate ascent from the best whole candidate; the composed print is simulated again and kept only when it
scores at least that candidate (the gray conversion couples neighbouring scanlines, so composing is checked,
not assumed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from ..layout import Layout

ADAPTIVE = "adaptive"


def scanline_errors(views: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """(V, rows) mean squared error of every scanline in every view, clipped as :func:`metrics` clips.

    ``views`` (V, rows, n, C or 1), ``ref`` (V, rows, n, C)."""
    a, b = np.clip(views, 0.0, 1.0), np.clip(ref, 0.0, 1.0)
    if a.shape[-1] != b.shape[-1] and a.shape[-1] == 1:
        a = np.repeat(a, b.shape[-1], axis=-1)
    return np.mean((a - b) ** 2, axis=(2, 3), dtype=np.float64)


def mean_view_psnr_db(errors: np.ndarray) -> float:
    """Mean over views of each view's PSNR (dB) from (V, rows) scanline errors (a perfect view counts 300 dB)."""
    mse = np.mean(errors, axis=1)
    return float(np.mean(10.0 * np.log10(1.0 / np.maximum(mse, 1e-30))))


def choose_rows(errors: list[np.ndarray], start: int, max_passes: int = 20) -> np.ndarray:
    """(rows,) index into ``errors`` of the candidate each scanline is taken from, maximising the mean view PSNR.

    ``errors`` holds each candidate's (V, rows) scanline errors. Coordinate ascent from every scanline of
    candidate ``start``: a scanline changes only for a strict gain, candidates tried in their order, so the
    result is deterministic and never scores below the start."""
    E = np.stack(errors)  # (K, V, rows)
    K, V, rows = E.shape
    choice = np.full(rows, start, dtype=np.int64)
    total = E[start].sum(axis=1)  # (V,) row-summed errors of the current composite
    for _ in range(max_passes):
        changed = False
        for r in range(rows):
            base = total - E[choice[r], :, r]
            # the metric with scanline r taken from each candidate (the other scanlines as they are)
            trial = base[None, :] + E[:, :, r]  # (K, V)
            score = np.mean(-np.log10(np.maximum(trial / rows, 1e-30)), axis=1)
            best = int(np.argmax(score))
            if score[best] > score[choice[r]] + 1e-12:
                choice[r] = best
                total = base + E[best, :, r]
                changed = True
        if not changed:
            break
    return choice


def compose_rows(layouts: list[Layout], choice: np.ndarray) -> Layout:
    """The print whose scanline ``r`` is scanline ``r`` of ``layouts[choice[r]]`` (metadata of ``layouts[0]``)."""
    first = layouts[0]
    widths, counts, pixels, err, obj = [], [], np.empty_like(first.pixels), np.empty(first.rows), np.empty(first.rows)
    for r, k in enumerate(choice):
        src = layouts[int(k)]
        line = src.scanline_widths(r)
        widths.append(line)
        counts.append(line.size)
        pixels[r] = src.pixels[r]
        err[r] = src.row_error[r]
        obj[r] = src.row_objective[r]
    used = {int(w) for line in widths for w in line}
    return replace(
        first,
        widths=np.concatenate(widths).astype(np.int32),
        row_offsets=np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
        pixels=pixels,
        row_error=err,
        row_objective=obj,
        candidate_widths=tuple(sorted(set(first.candidate_widths) | used)),
    )


def sources_text(record: dict[str, Any], regular: str = "{} px") -> str:
    """ "13 from the adaptive solve, 14 from 4 px": where a checked print's scanlines came from (its record's
    ``scanlines_from``); ``regular`` spells a regular lenticular's width."""
    return ", ".join(
        f"{n} from {'the adaptive solve' if k == ADAPTIVE else regular.format(k)}"
        for k, n in record["scanlines_from"].items()
    )


def check_scanlines(
    layout: Layout,
    grid: np.ndarray,
    profile,
    scene,
    regular_of: Callable[[int], Layout],
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Layout, dict[str, Any]]:
    """``layout`` with each scanline taken from it or from a regular lenticular, whichever ``scene`` shows best.

    Parameters
    ----------
    layout : Layout
        The adaptive solve's layout (its ``regular_error`` names the regular lenticulars to check against).
    grid : (U, rows, n, C) array
        The display grid the layout was solved on (the reference the scene compares with).
    scene : Scene
        The judge: its viewer, appearance, backlight, gray conversion and effects (``auto`` decided once,
        on the adaptive layout, and used for every candidate).
    regular_of : callable(width) -> Layout
        The regular lenticular of a width, its pixels solved as the adaptive print's.

    Returns
    -------
    (Layout, dict)
        The checked print and its record (``Layout.scanline_check``): the judge, each candidate's mean view
        PSNR, how many scanlines come from each and the checked print's PSNR.
    """
    from ..solver.lenses import lens_designs
    from .scene import for_layout
    from .simulator import needs_designs, reference_views, simulate_views

    scene = for_layout(scene, layout, profile)
    widths = sorted(layout.regular_error)
    steps = len(widths) + 2
    done = 0

    def tick():
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, steps)

    def simulate(lay: Layout, decisions):
        designs = (
            lens_designs(lay, profile, model=scene.model, image_surface=scene.image_surface)
            if decisions is None or needs_designs(decisions)
            else {}
        )
        return simulate_views(lay, profile, scene, designs, None if decisions is None else [dict(d) for d in decisions])

    sim = simulate(layout, None)
    decisions = sim.decisions
    gray = any(d["effect"] == "gray" and d["on"] for d in decisions) and scene.backlight == "white"
    ref = reference_views(grid, layout, profile, scene, gray)
    names: list[str] = [ADAPTIVE]
    layouts = [layout]
    errors = [scanline_errors(sim.views, ref)]
    tick()
    for w in widths:
        reg = regular_of(w)
        names.append(str(w))
        layouts.append(reg)
        errors.append(scanline_errors(simulate(reg, decisions).views, ref))
        tick()
    scores = [mean_view_psnr_db(e) for e in errors]
    start = int(np.argmax(scores))
    choice = choose_rows(errors, start)
    checked = compose_rows(layouts, choice)
    # a print taken whole from one candidate was simulated already
    mixed = bool(np.any(choice != start))
    checked_score = (
        mean_view_psnr_db(scanline_errors(simulate(checked, decisions).views, ref)) if mixed else scores[start]
    )
    tick()
    if checked_score < scores[start]:  # composing changed what the judge sees beyond the scanlines taken
        choice = np.full(layout.rows, start, dtype=np.int64)
        checked = compose_rows(layouts, choice)
        checked_score = scores[start]
    counts = np.bincount(choice, minlength=len(names))
    record = {
        "scene": scene.source,
        "viewer": {"distance_mm": scene.viewer_distance_mm, "path_mm": list(scene.path_mm), "views": scene.views},
        "effects": [d["effect"] for d in decisions if d["on"]],
        "metric": "mean over views of each view's PSNR (dB)",
        "candidates_psnr_db": {n: round(s, 4) for n, s in zip(names, scores)},
        "scanlines_from": {n: int(c) for n, c in zip(names, counts) if c},
        "checked_psnr_db": round(checked_score, 4),
    }
    return replace(checked, scanline_check=record), record
