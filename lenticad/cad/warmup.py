"""The export's compiled kernels, compiled (or loaded) up front on a tiny print.

The export's worker processes each compile the meshing kernels at their first strip unless numba's cache
holds them; on a cold start that is every worker at once, each for 10-20 s. ``lenticad run`` compiles them
here instead, while a second process compiles the solve's kernels (:class:`lenticad.solver.warmup.
BackgroundCompile`), so the workers only load them.
"""

from __future__ import annotations


def meshing_kernels_cached() -> bool:
    """True when the sweep's kernels have a numba cache index (then workers load, not compile, them)."""
    from pathlib import Path

    from ..kernel_cache import cache_folder

    folder = cache_folder(Path(__file__).resolve().parent / "sweep.py")
    return folder is not None and next(folder.glob("sweep.*.nbi"), None) is not None


def warm_up_meshing(profile, gray: str = "color2gray") -> None:
    """Mesh a two-scanline print of the profile's two narrowest lenses and bare pixels (nothing is written):
    every kernel an export strip runs is compiled or loaded, and the gray kernels of ``gray`` too."""
    from ..solver.warmup import tiny_layout
    from .export import prepare
    from .geometry import margin_boxes
    from .mesh import strip_meshes

    made = tiny_layout(profile)
    if made is None:
        return
    layout = made[0]
    import warnings

    with warnings.catch_warnings():  # the made-up print's gray is nobody's concern (e.g. pixels clipped)
        warnings.simplefilter("ignore")
        fab = prepare(layout, profile, gray=gray)
        strip = fab.strips[0]
        strip_meshes(fab.geometry, strip, margin_boxes(fab.geometry, strip), 1e-3, whole=True)
