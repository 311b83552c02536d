"""What lens-design accuracy costs in time, and the paper's image-surface comparison.

    python benchmarks/bench_lenses.py          # updates the bench_lenses section of benchmarks/RESULTS.md

Every design is computed afresh (no cache). "design rms" is the focus error the optimiser saw;
"checked rms" re-traces the same design with 513 rays per view, i.e. its true error, which shows
when too few rays fool the optimiser. Times are wall seconds of one design on this machine.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402

from lenticad.solver.lens_report import comparison, comparison_markdown  # noqa: E402
from lenticad.solver.lenses import DesignSpec, design_lens, evaluate_design  # noqa: E402

CHECK_RAYS = 513


def run(spec: DesignSpec) -> tuple[float, float, float]:
    t = time.perf_counter()
    d = design_lens(spec, 1.0, use_cache=False)
    dt = time.perf_counter() - t
    checked = float(np.sqrt(np.mean(evaluate_design(d, rays_per_view=CHECK_RAYS) ** 2)))
    return d.rms_px, checked, dt


def table(title: str, label: str, rows: list[tuple[str, float, float, float]]) -> list[str]:
    out = [
        f"### {title}",
        "",
        f"| {label} | design rms (px) | checked rms, {CHECK_RAYS} rays (px) | time (s) |",
        "|---|---:|---:|---:|",
    ]
    out += [f"| {name} | {a:.4f} | {b:.4f} | {t:.2f} |" for name, a, b, t in rows]
    return out + [""]


def main() -> None:
    import os
    import tempfile

    os.environ["LENTICAD_CACHE_DIR"] = tempfile.mkdtemp(prefix="lenticad-bench-")  # every design afresh
    lines = [
        "## Lens design (`benchmarks/bench_lenses.py`)",
        "",
        machine_line(),
        "F = 30 deg, n = 1.47 (the Objet500 profile) unless a row says otherwise.",
        "",
    ]
    rows = []
    for rays in (5, 9, 17, 33, 65, 129):
        rows.append((str(rays), *run(DesignSpec(30.0, 1.47, 10, "aspheric", "planar", rays_per_view=rays))))
    lines += table("Rays per view (aspheric, planar, 10 views)", "rays per view", rows)
    rows = []
    for views in (2, 5, 10, 15, 25):
        for model in ("spherical", "aspheric"):
            rows.append((f"{views} views, {model}", *run(DesignSpec(30.0, 1.47, views, model, "planar"))))
    lines += table("Views per lens (planar image surface, 33 rays)", "views, model", rows)
    rows = []
    for terms in (1, 2, 3, 5):
        names = ", ".join(f"a{4 + 2 * i}" for i in range(terms))
        rows.append((f"conic + {names}", *run(DesignSpec(30.0, 1.47, 10, "aspheric", "planar", asphere_terms=terms))))
    rows.append(("sphere", *run(DesignSpec(30.0, 1.47, 10, "spherical", "planar"))))
    lines += table("Asphere order (10 views, planar, 33 rays)", "surface", rows)
    for views in (5, 10):
        t = time.perf_counter()
        cmp_rows = comparison(30.0, 1.47, views, 5.0)
        lines += [
            comparison_markdown(
                cmp_rows, f"Image surfaces against the paper: W = 5 mm, F = 30 deg, n = 1.47, {views} views"
            ),
            "",
            f"({time.perf_counter() - t:.1f} s for the eight designs; reduction = 1 - rms / rms of the same "
            f"model's planar design.)",
            "",
        ]
    lines += [
        "Defaults chosen from these tables: 33 rays per view (the checked error has converged to within a few percent "
        "of 129 rays, at a fraction of the time; 5 rays overfit badly); a4 and a6 (with a planar image surface the "
        "residual is field curvature, which higher orders do not reduce); the aspheric model.",
        "",
        f"Rerun: `python benchmarks/bench_lenses.py` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    update_section("bench_lenses", text)


if __name__ == "__main__":
    main()
