"""Image-quality numbers the reports and benchmarks quote."""

from __future__ import annotations

import math


def psnr_db(mse: float, peak: float = 1.0) -> float:
    """10·log10(peak² / mse); ``inf`` for a perfect reproduction."""
    if mse <= 0.0:
        return math.inf
    return 10.0 * math.log10(peak * peak / mse)
