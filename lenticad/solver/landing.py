"""The transfer matrices of a profile's lenses: each width designed (:mod:`lenticad.solver.lenses`) and its
landing counted through the lens as printed (:mod:`lenticad.optics.landing`, whose names are re-exported here).
"""

from __future__ import annotations

from collections.abc import Callable

from ..optics.landing import (  # noqa: F401  (also lenticad.solver.landing.*, as before the move)
    ANGLE_STEPS,
    TRANSFER_RAYS,
    TRANSFER_SUB_ANGLES,
    DesignedLens,
    LandingTable,
    LensTransfer,
    image_graph,
    landing_fractions,
    landing_table,
    lens_surface,
    transfer_matrix,
)
from ..optics.printed import PrintedSurfaceModel


def profile_transfer(
    profile,
    widths,
    angular_samples: int,
    *,
    model: str = "aspheric",
    image_surface: str = "planar",
    printed: bool = True,
    rays: int = TRANSFER_RAYS,
    progress: Callable[[int, int], None] | None = None,
) -> dict[int, LensTransfer]:
    """:class:`LensTransfer` of the lens the export builds for each lens width of ``widths`` (pixels):
    the profile's design, traced through its printed surface (``[printer] surface_smoothing_mm``)
    when ``printed``. Bare pixels (width 1) need none. ``progress(done, total)`` is told after each lens."""
    from ..layout import NO_LENS_WIDTH
    from .lenses import DesignSpec, design_lens

    model_p = PrintedSurfaceModel.from_profile(profile) if printed else None
    out = {}
    lens_widths = sorted({int(v) for v in widths} - {NO_LENS_WIDTH})
    for i, w in enumerate(lens_widths):
        spec = DesignSpec(profile.fov_deg, profile.clear_refractive_index, w, model, image_surface)
        d = design_lens(spec, w * profile.pixel_pitch_mm)
        out[w] = transfer_matrix(d, angular_samples, profile.clear_refractive_index, rays, model_p, TRANSFER_SUB_ANGLES)
        if progress is not None:
            progress(i + 1, len(lens_widths))
    return out
