"""Simulation of what a print emits."""

from .render import emitted_lightfield, psnr_table, simulate_pinhole

__all__ = ["emitted_lightfield", "psnr_table", "simulate_pinhole"]
