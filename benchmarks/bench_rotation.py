"""What lens rotation buys, and what its tilt step costs in time and accuracy.

    python benchmarks/bench_rotation.py        # updates the bench_rotation section of benchmarks/RESULTS.md

A rotated lens (paper "Lens Rotation") is designed for its tilt towards a viewer at distance D in
front of the print centre, with its pixels kept in its column (a decentred surface, see
``lenticad.solver.lenses``). Every design here is computed afresh (an empty cache per measurement).

* Edge lens: the outermost lens of a tray-wide print (490 mm) seen from D = 600 mm. "upright" is the
  ordinary lens traced at the viewer's views (its field centred 22 deg away from them); "rotated" is
  the design for its exact tilt.
* Tilt step: lenses are designed per (width, tilt rounded to the step). For a 490 mm print the
  table gives the number of designs all 12 profile widths need, the measured design time for three
  of them (2, 10 and 25 views), and the rms focus error of the rounded design seen from the
  viewer's exact views at 12 random (fixed seed) positions across the print, against the exact design's.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402

from lenticad.profiles import load_profile  # noqa: E402
from lenticad.solver.lenses import (
    DesignSpec,
    LensRotation,
    axis_tilt_deg,
    design_lens,
    evaluate_design,
    view_angles_deg,
)  # noqa: E402

DISTANCE_MM = 600.0
PRINT_MM = 490.0


def fresh_cache() -> None:
    os.environ["LENTICAD_CACHE_DIR"] = tempfile.mkdtemp(prefix="lenticad-bench-")
    from lenticad.solver import lenses

    lenses._MEMO.clear()


def rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(v) ** 2)))


def main() -> None:
    prof = load_profile()
    F, n = prof.fov_deg, prof.clear_refractive_index
    lines = [
        "## Lens rotation (`benchmarks/bench_rotation.py`)",
        "",
        machine_line(),
        f"F = {F:g} deg, n = {n:g}, aspheric lenses, planar image surface, viewer {DISTANCE_MM:g} mm in front of a "
        f"{PRINT_MM:g} mm wide print.",
        "",
    ]
    lines += [
        "### The edge lens, seen from the viewer",
        "",
        "| width (mm) | views | tilt (deg) | upright rms (px) | rotated rms (px) | upright design rms at its "
        "own views (px) | "
        "decentre (mm) | depth upright / rotated (mm) | design time (s) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    fresh_cache()
    for w_px in prof.lens_widths_px:
        if w_px < 2:
            continue
        w = w_px * prof.pixel_pitch_mm
        up = design_lens(DesignSpec(F, n, w_px, "aspheric"), w)
        tilt = float(axis_tilt_deg(PRINT_MM / 2 - w / 2, DISTANCE_MM))
        seen = view_angles_deg(F, w_px) + tilt
        t = time.perf_counter()
        rot = up.rotated(tilt)
        dt = time.perf_counter() - t
        lines.append(
            f"| {w:g} | {w_px} | {tilt:.2f} | {rms(evaluate_design(up, seen)):.3f} | {rot.rms_px:.3f} | "
            f"{up.rms_px:.3f} | "
            f"{rot.decentre_mm:.3f} | {up.thickness_mm:.2f} / {rot.thickness_mm:.2f} | {dt:.2f} |"
        )
    lines += [
        "",
        "### Tilt step: designs, time, accuracy",
        "",
        "| step (deg) | designs for all 12 widths | design time for 2, 10, 25 views (s) | worst axis error (deg) | "
        "worst axis miss at the viewer (mm) | rms, rounded tilt (px) | rms, exact tilt (px) | worst increase (px) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    pitch = prof.pixel_pitch_mm
    probe_widths = (2, 10, 25)
    positions = np.random.default_rng(3).uniform(-PRINT_MM / 2 + 7, PRINT_MM / 2 - 7, 12)  # tilts off any grid
    fresh_cache()
    exact = {}
    for w_px in probe_widths:
        up = design_lens(DesignSpec(F, n, w_px, "aspheric"), w_px * pitch)
        for x in positions:
            tl = float(axis_tilt_deg(x, DISTANCE_MM))
            exact[(w_px, x)] = (up.rotated(tl).per_view_rms_px, tl)
    for step in (2.0, 1.0, 0.5):
        rot = LensRotation(DISTANCE_MM, step)
        count = 0
        for w_px in prof.lens_widths_px:
            if w_px < 2:
                continue
            xs = np.arange(
                -PRINT_MM / 2 + w_px * pitch / 2, PRINT_MM / 2, w_px * pitch
            )  # a regular array of that width
            count += np.unique(np.abs(rot.tilt_deg(xs))).size  # -tilt is the mirror image: no extra design
        fresh_cache()
        t = time.perf_counter()
        for w_px in probe_widths:
            up = design_lens(DesignSpec(F, n, w_px, "aspheric"), w_px * pitch)
            xs = np.arange(-PRINT_MM / 2 + w_px * pitch / 2, PRINT_MM / 2, w_px * pitch)
            for tl in np.unique(np.abs(rot.tilt_deg(xs))):
                up.rotated(float(tl))
        dt = time.perf_counter() - t
        rounded_rms, exact_rms, worst = [], [], 0.0
        for (w_px, x), (ex, tl) in exact.items():
            up = design_lens(DesignSpec(F, n, w_px, "aspheric"), w_px * pitch)
            d = up.rotated(float(rot.tilt_deg(x)))
            seen = view_angles_deg(F, w_px) + tl
            r = rms(evaluate_design(d, seen))
            rounded_rms.append(r)
            exact_rms.append(rms(ex))
            worst = max(worst, r - rms(ex))
        miss = DISTANCE_MM * np.tan(np.radians(step / 2))
        lines.append(
            f"| {step:g} | {count} | {dt:.1f} | {step / 2:g} | {miss:.1f} | {np.mean(rounded_rms):.4f} | "
            f"{np.mean(exact_rms):.4f} | {worst:.4f} |"
        )
    lines += [
        "",
        "Reading: the upright edge lens seen from the viewer is many pixels out of focus (its views lie 22 deg off "
        "its axis); the rotated lens brings that down to a fraction of a pixel, at the price of being several times "
        "less sharp than an upright lens at its own views (its pixels stay in their column, so its outer views arrive "
        "steeply). The tilt step barely changes the focus error (a lens designed 1 deg off still focuses); what it "
        "costs is where the axes meet: the worst axis misses the viewer by the distance in the table, against views "
        f"{DISTANCE_MM * np.tan(np.radians(F / 25)):.0f} mm apart at the viewer for the widest lens (25 views). The "
        "default step of 1 deg keeps that miss below half a view spacing at the price of about twice the "
        "designs of 2 deg.",
        "",
        f"Rerun: `python benchmarks/bench_rotation.py` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    update_section("bench_rotation", text)


if __name__ == "__main__":
    main()
