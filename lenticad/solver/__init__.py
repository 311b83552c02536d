"""Optimal content-adaptive lens distribution (paper Section 4.1)."""

from .distribution import PAPER_REGULAR_VIEWS, DistributeOptions, distribute, distribute_scanline, regular_widths
from .reference import layout_error, naive_distribute_scanline

__all__ = [
    "PAPER_REGULAR_VIEWS",
    "DistributeOptions",
    "distribute",
    "distribute_scanline",
    "layout_error",
    "naive_distribute_scanline",
    "regular_widths",
]
