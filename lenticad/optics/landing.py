"""What a lens does to light: where each emitted direction of a lens comes from.

One definition shared by the optics-aware solver (:mod:`lenticad.solver.optics_model`), the scene
simulator and the reports. A bundle leaving the lens towards angle ``θ`` (world frame, degrees,
positive towards +x) is traced backwards through the lens as built (designed or printed surface)
onto its image surface, and the fraction of its rays landing on each physical pixel is counted:
pixel offset ``k - w`` from the lens's left edge for ``k = 0 .. 3w - 1`` (its own pixels are
``k = w .. 2w - 1``, the others its neighbours'). Rays lost at the rim (missing the lens, total
internal reflection) land nowhere, so a row can sum to less than one.

A lens is any :class:`DesignedLens` (the solver's :class:`~lenticad.solver.lens_types.LensDesign` is one):
this module reads its surfaces and sizes and designs nothing, so it sits in ``optics`` below the solver, which
makes the designs (:func:`lenticad.solver.landing.profile_transfer`: the transfer matrices of a profile's lenses).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from .lens_trace import trace_lens
from .printed import PrintedSurfaceModel, printed_surface
from .raytrace import OK
from .surfaces import Surface


class DesignedLens(Protocol):
    """What the landing tables read of a lens design: its spec (``views``, ``fov_deg``, ``key()``), image surface
    (``type.graph``, ``params``), lens surface and sizes (:class:`lenticad.solver.lens_types.LensDesign`)."""

    spec: Any
    image: Any
    width_mm: float

    @property
    def half_width_mm(self) -> float:
        """Half the lens width (mm)."""
        ...

    @property
    def pixel_mm(self) -> float:
        """The pixel pitch under the lens (mm)."""
        ...

    @property
    def rotation_deg(self) -> float:
        """The lens axis's turn towards +x (deg)."""
        ...

    @property
    def surface(self) -> Surface:
        """The lens surface about the aperture centre (decentred for a rotated lens)."""
        ...


#: Angles of the simulator's landing tables over -F .. F (F the full field of view).
ANGLE_STEPS = 481


def image_graph(design: DesignedLens) -> Surface:
    """The design's image surface as a graph (sag = depth below the vertex) any ray can meet."""
    return design.image.type.graph(design.image.params, design.half_width_mm, design.spec.views)


def lens_surface(design: DesignedLens, printed: PrintedSurfaceModel | None) -> Surface:
    """The lens surface light meets: the design's, or as ``printed`` builds it."""
    return design.surface if printed is None else printed_surface(design.surface, design.half_width_mm, printed)


def landing_fractions(
    design: DesignedLens, index: float, rays: int, angles_deg: np.ndarray, printed: PrintedSurfaceModel | None = None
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
    design: DesignedLens,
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
    design: DesignedLens,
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
