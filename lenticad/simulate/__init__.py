"""Simulation of what a print emits.

The package is also the public function ``lenticad.simulate``: calling it is :func:`simulate_pinhole`. One object
is both, so ``lenticad.simulate(layout, out)``, ``import lenticad.simulate.simulator as S`` and
``from lenticad.simulate import scene`` all mean what they say, whichever was loaded first.
"""

import inspect
import sys
import types

from .render import emitted_lightfield, psnr_table, simulate_pinhole

__all__ = ["emitted_lightfield", "psnr_table", "simulate_pinhole"]


class _CallablePackage(types.ModuleType):
    """This package's module type: calling the package is calling :func:`simulate_pinhole`."""

    def __call__(self, *args, **kwargs):
        """:func:`simulate_pinhole` (see there)."""
        return simulate_pinhole(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
# what help(lenticad.simulate) and inspect show for the call: the function's own parameters
__doc__ = f"{__doc__}\nCalled: {simulate_pinhole.__doc__}"
__signature__ = inspect.signature(simulate_pinhole)
