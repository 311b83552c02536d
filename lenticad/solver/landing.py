"""What a lens does to light: where each emitted direction of a lens comes from.

One definition shared by the optics-aware solver (:mod:`lenticad.solver.optics_model`), the scene
simulator and the reports. A bundle leaving the lens towards angle ``θ`` (world frame, degrees,
positive towards +x) is traced backwards through the lens as built (designed or printed surface)
onto its image surface, and the fraction of its rays landing on each physical pixel is counted:
pixel offset ``k - w`` from the lens's left edge for ``k = 0 .. 3w - 1`` (its own pixels are
``k = w .. 2w - 1``, the others its neighbours'). Rays lost at the rim (missing the lens, total
internal reflection) land nowhere, so a row can sum to less than one.

This module sits in ``solver`` rather than ``optics`` because it needs the lens designs; the solver
never imports ``simulate``, and ``simulate`` imports this.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..optics.printed import PrintedSurfaceModel, printed_surface
from ..optics.raytrace import OK
from ..optics.surfaces import Surface
from .lenses import LensDesign, trace_lens

#: Angles of the simulator's landing tables over -F .. F (F the full field of view).
ANGLE_STEPS = 481


def image_graph(design: LensDesign) -> Surface:
    """The design's image surface as a graph (sag = depth below the vertex) any ray can meet."""
    return design.image.type.graph(design.image.params, design.half_width_mm, design.spec.views)


def lens_surface(design: LensDesign, printed: PrintedSurfaceModel | None) -> Surface:
    """The lens surface light meets: the design's, or as ``printed`` builds it."""
    return design.surface if printed is None else printed_surface(design.surface, design.half_width_mm, printed)


def landing_fractions(
    design: LensDesign, index: float, rays: int, angles_deg: np.ndarray, printed: PrintedSurfaceModel | None = None
) -> np.ndarray:
    """(A, 3w) fraction of the bundle emitted towards each angle (about the lens's own axis) that
    comes from physical pixel offset ``k - w``; ``rays`` rays per bundle across the aperture."""
    w = design.spec.views
    angles = np.asarray(angles_deg, dtype=np.float64)
    tr = trace_lens(
        lens_surface(design, printed),
        design.image,
        design.half_width_mm,
        index,
        angles + design.rotation_deg,
        rays,
        image_graph=image_graph(design),
    )
    p = design.pixel_mm
    # the bundle continues past the aperture edge into the neighbours: extrapolate along x
    k = np.floor((tr.x_image + design.half_width_mm) / p).astype(np.int64) + w
    ok = (tr.status == OK) & (k >= 0) & (k < 3 * w)
    rows = np.broadcast_to(np.arange(angles.size)[:, None], k.shape)
    frac = np.zeros((angles.size, 3 * w))
    np.add.at(frac, (rows[ok], k[ok]), 1.0)
    return frac / rays


@dataclass
class LandingTable:
    """Fractions of a bundle landing on physical pixel offset k - w (k = 0 .. 3w-1), per angle."""

    angles_deg: np.ndarray  # (A,)
    fractions: np.ndarray  # (A, 3w)
    width: int

    def lookup(self, angles_deg: np.ndarray) -> np.ndarray:
        """(len(angles), 3w) rows of the nearest tabulated angle."""
        step = self.angles_deg[1] - self.angles_deg[0]
        i = np.clip(np.rint((angles_deg - self.angles_deg[0]) / step).astype(int), 0, self.angles_deg.size - 1)
        return self.fractions[i]


_TABLES: dict[tuple, LandingTable] = {}


def landing_table(
    design: LensDesign,
    index: float,
    rays: int,
    printed: PrintedSurfaceModel | None = None,
    angle_steps: int = ANGLE_STEPS,
) -> LandingTable:
    """Landing fractions of ``design`` on ``angle_steps`` angles over -F .. F about its axis (memoised)."""
    key = (
        design.spec.key(),
        design.width_mm,
        float(index),
        int(rays),
        None if printed is None else printed.key(),
        int(angle_steps),
    )
    if key not in _TABLES:
        if len(_TABLES) > 256:
            _TABLES.clear()
        F = design.spec.fov_deg
        angles = np.linspace(-F, F, int(angle_steps))
        _TABLES[key] = LandingTable(angles, landing_fractions(design, index, rays, angles, printed), design.spec.views)
    return _TABLES[key]


class LensTransfer(NamedTuple):
    """What a lens of ``w`` pixels shows a viewer in each of ``U`` angular samples, in bin order.

    ``periodic`` (U, w): the fraction of the light from each of its own pixels, plus what lands on a
    same-width neighbour's pixels counted as if the neighbour held the same values (a regular array).
    ``left`` / ``right`` (U, w): the parts of ``periodic`` that actually land on the left / right
    neighbour's pixels; where that neighbour has another width (another image depth) or is the print's
    edge, that light is the backlight instead (:mod:`lenticad.simulation.effects`, ``fov_overflow``).
    ``cross_left`` / ``cross_right`` (U, w), when known: the light of each own pixel that a step to a deeper
    left / right neighbour absorbs in that neighbour's black below (:mod:`lenticad.simulation.crossing`); at such
    a step the lens shows ``periodic @ p - cross @ p`` (and the spill's backlight).
    """

    periodic: np.ndarray
    left: np.ndarray
    right: np.ndarray
    cross_left: np.ndarray | None = None
    cross_right: np.ndarray | None = None


def transfer_matrix(
    design: LensDesign,
    angular_samples: int,
    index: float,
    rays: int,
    printed: PrintedSurfaceModel | None = None,
    sub_angles: int = 8,
) -> LensTransfer:
    """The lens's :class:`LensTransfer` for ``U = angular_samples`` equal samples of its field
    (``u = 0`` at ``-F/2``). Entry ``[u, j]`` is the fraction of the light a viewer in sample ``u``
    receives from the pixel holding bin ``j`` (physical pixel ``w - 1 - j``, the mirrored order of
    :func:`lenticad.layout.physical_pixels`). Each sample is the mean of ``sub_angles`` bundles spread
    evenly over it; light lost at the rim is lost (rows may sum to less than one).
    """
    w = design.spec.views
    U = int(angular_samples)
    F = design.spec.fov_deg
    q = (np.arange(U)[:, None] + (np.arange(sub_angles)[None, :] + 0.5) / sub_angles) / U
    angles = (-F / 2 + q * F).ravel()
    frac = landing_fractions(design, index, rays, angles, printed).reshape(U, sub_angles, 3 * w).mean(axis=1)
    left, own, right = frac[:, :w], frac[:, w : 2 * w], frac[:, 2 * w :]
    # physical offset k holds bin w - 1 - k, on the lens and (periodically) on its neighbours
    return LensTransfer((left + own + right)[:, ::-1].copy(), left[:, ::-1].copy(), right[:, ::-1].copy())


#: Rays per bundle and bundles per angular sample of the optics model's transfer matrices.
TRANSFER_RAYS = 64
TRANSFER_SUB_ANGLES = 8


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
