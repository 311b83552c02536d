"""Simulation of what a print emits: scenes, the effects they ask for, the physical trace, reports.

The public function is ``lenticad.simulate`` (:func:`~lenticad.simulation.render.simulate_pinhole`); this package
was ``lenticad.simulate`` until it was renamed, so that the function and the package no longer share a name.
"""

from .render import emitted_lightfield, psnr_table, simulate_pinhole

__all__ = ["emitted_lightfield", "psnr_table", "simulate_pinhole"]
