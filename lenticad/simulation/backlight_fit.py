"""The colour backlight fitted through the print as built.

The paper's approximated colour (Section 5; :func:`lenticad.fabricate.backlight.backlight_image`) puts one
colour under each lens: the mean of its pixels, scaled to a largest channel of 1. But the backlight lies at
the print's bottom, not on the lenses' image surfaces: a ray focused on pixel ``k`` goes on down through the
black below it (and a deeper neighbour's) and meets the backlight somewhere else, farther the shallower its
lens. Here the backlight is instead the one that reproduces the layout's colours best *through the print*:
rays from the viewers the layout was solved for are traced twice through each scanline's cross-section
(:mod:`lenticad.simulation.trace`), once to the opaque image plane (the pixel the ray is focused on: its target
colour ``c``) and once through the printed black to the bottom (its transmittance ``T`` and the backlight
column ``b`` it meets). Each column's colour is the least-squares answer to ``T * light[b] = c`` over the rays
that meet it, ``sum(T c) / sum(T^2)``, clipped to ``[0, 1]`` per channel (a backlight cannot be brighter than
full); a column no ray of any viewer reaches keeps the per-lens colour. Columns are independent, so the fit is
exact for the rays it traces.
"""

from __future__ import annotations

import math

import numpy as np

from ..color import to_linear
from ..kinds import BacklightFit
from ..layout import Layout, physical_pixels
from ..optics.printed import PrintedSurfaceModel
from .cross_section import cross_section
from .trace import eye_rays, printed_geometry, trace_section

#: Rays per pixel column and viewpoint of the fit (stratified across the column).
FIT_RAYS_PER_PIXEL = 2
#: Viewpoints along the path at each distance (a single viewer: :data:`VIEWER_POSITIONS`).
ZONE_POSITIONS = 5
VIEWER_POSITIONS = 9
#: How far (mm) a viewer that sees every direction alike stands for the fit (its path spans the field).
FAR_VIEWER_MM = 1.0e4


def fit_viewpoints(layout: Layout, profile) -> list[tuple[float, float]]:
    """(distance_mm, x_mm) eye positions for the fit: the viewer ``layout`` was solved for
    (:func:`~lenticad.solver.optics_model.layout_viewing`): a viewing zone's nearest, middle and farthest
    distances, :data:`ZONE_POSITIONS` along its path each; one viewer at :data:`VIEWER_POSITIONS` on its path;
    every direction alike: a far viewer sweeping the field of view."""
    from ..solver.optics_model import layout_viewing

    viewing = layout_viewing(layout, profile)
    if viewing is None:
        half = FAR_VIEWER_MM * math.tan(math.radians(profile.fov_deg / 2))
        return [(FAR_VIEWER_MM, float(x)) for x in np.linspace(-half, half, VIEWER_POSITIONS)]
    distances = viewing.distances_mm()
    if len(distances) > 1:
        distances = (distances[0], distances[len(distances) // 2], distances[-1])
    count = VIEWER_POSITIONS if len(distances) == 1 else ZONE_POSITIONS
    a, b = viewing.path_mm
    return [(float(d), float(x)) for d in distances for x in np.linspace(a, b, count)]


def traced_backlight(
    layout: Layout,
    profile,
    designs: dict,
    *,
    gray: str,
    rotation=None,
    black_lift: float = 0.0,
    viewpoints: list[tuple[float, float]] | None = None,
    progress=None,
) -> np.ndarray:
    """(rows, n, 3) linear RGB backlight under each physical pixel column, fitted through the print that
    ``export --gray gray`` builds (its lens surfaces as the printer levels them, ``rotation`` and
    ``black_lift`` as exported) for ``viewpoints`` (:func:`fit_viewpoints` by default), with
    :data:`FIT_RAYS_PER_PIXEL` rays across each pixel column.

    A gray layout (one channel) gets white, like :func:`~lenticad.fabricate.backlight.backlight_image`.
    ``progress(done, total)`` is called per scanline.
    """
    from ..fabricate.backlight import backlight_image
    from .trace_kernel import BACKLIGHT, IMAGE

    per_lens = backlight_image(layout)
    if layout.pixels.shape[2] == 1:
        return per_lens
    eyes = fit_viewpoints(layout, profile) if viewpoints is None else viewpoints
    common = dict(gray=gray, rotation=rotation, black_lift=black_lift)
    printed = printed_geometry(layout, profile, designs, printed=True, **common)
    plane = printed_geometry(layout, profile, designs, printed=False, **common)
    surface = PrintedSurfaceModel.from_profile(profile)
    target = to_linear(physical_pixels(layout, layout.pixels), layout.values)
    rows, n = layout.rows, layout.sampling.columns
    pitch = profile.pixel_pitch_mm
    R = FIT_RAYS_PER_PIXEL
    offsets = ((np.arange(n)[:, None] + (np.arange(R)[None, :] + 0.5) / R) * pitch).ravel()
    index, atten = profile.clear_refractive_index, profile.black_attenuation_per_mm
    out = per_lens.copy()
    for r in range(rows):
        sections = [
            cross_section(g, r, tolerance_mm=1e-3, exact=True, image_plane=g is plane, printed=surface)
            for g in (printed, plane)
        ]
        num = np.zeros((n, 3))
        den = np.zeros(n)
        for distance_mm, x_mm in eyes:
            res = []
            for g, cs in zip((printed, plane), sections):
                origin, d = eye_rays(cs, g.x_pixels + offsets, g.width_mm / 2 + x_mm, distance_mm)
                res.append(trace_section(cs, origin, d, index, atten))
            down, seen = res
            ok = (down[:, 0] == BACKLIGHT) & (seen[:, 0] == IMAGE)
            T = down[ok, 1]
            col = np.clip(np.floor((down[ok, 2] - printed.x_pixels) / pitch).astype(np.int64), 0, n - 1)
            np.add.at(num, col, T[:, None] * target[r, seen[ok, 3].astype(np.int64)])
            np.add.at(den, col, T * T)
        reached = den > 1e-9
        out[r, reached] = np.clip(num[reached] / den[reached, None], 0.0, 1.0)
        if progress is not None:
            progress(r + 1, rows)
    return out


def backlight_for(layout: Layout, profile, designs: dict, fit: str, **kwargs) -> np.ndarray:
    """The backlight ``export --backlight fit`` writes: :func:`traced_backlight` or the paper's per-lens
    colours (:func:`~lenticad.fabricate.backlight.backlight_image`)."""
    from ..fabricate.backlight import backlight_image

    if BacklightFit(fit) is BacklightFit.per_lens:
        return backlight_image(layout)
    return traced_backlight(layout, profile, designs, **kwargs)
