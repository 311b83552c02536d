"""Color2Gray speed at the paper's image-surface size (1916 x 1272) and what its settings cost.

    python benchmarks/bench_gray.py      # updates the bench_gray section of benchmarks/RESULTS.md

Accuracy: the largest difference in CIELAB lightness from the same neighbourhood solved to a
relative residual of 1e-8 (a converged reference), on a smooth random colour image.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402

from lenticad.fabricate.gray import color2gray, luminance, rgb_to_lab  # noqa: E402


def lightness(g: np.ndarray) -> np.ndarray:
    return rgb_to_lab(np.repeat(g[..., None], 3, axis=2))[..., 0]


def main() -> None:
    rng = np.random.default_rng(0)
    img = ndimage.gaussian_filter(rng.random((1272, 1916, 3)), (3, 3, 0))
    img = (img - img.min()) / (img.max() - img.min())
    color2gray(img[:16, :16])  # JIT warm-up
    t = time.perf_counter()
    luminance(img)
    t_lum = time.perf_counter() - t
    lines = [
        "## Color2Gray (`benchmarks/bench_gray.py`)",
        "",
        machine_line(),
        "Image: 1916 x 1272, smooth random colours.",
        "",
        "| setting | time (s) | max lightness error vs converged (L*) |",
        "|---|---:|---:|",
        f"| plain luminance | {t_lum:.2f} | (not Color2Gray) |",
    ]
    for mu in (2, 4, 8):
        ref = color2gray(img, mu=mu, tol=1e-8, max_iter=2000)
        for tol in (1e-3, 1e-4):
            t = time.perf_counter()
            g = color2gray(img, mu=mu, tol=tol)
            dt = time.perf_counter() - t
            err = float(np.max(np.abs(lightness(g) - lightness(ref))))
            default = " (default)" if (mu, tol) == (4, 1e-4) else ""
            lines.append(f"| mu = {mu}, CG tolerance {tol:g}{default} | {dt:.2f} | {err:.3f} |")
    lines += ["", f"Rerun: `python benchmarks/bench_gray.py` (measured {time.strftime('%Y-%m-%d')})."]
    text = "\n".join(lines)
    print(text)
    update_section("bench_gray", text)


if __name__ == "__main__":
    main()
