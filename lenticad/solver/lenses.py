"""Lens design by ray tracing (paper Section 4.2, Figure 4).

A lenslet is a 1-D plano-convex lens of width ``W`` over ``v`` image-surface pixels (the views),
for a full field of view ``F`` and resin index ``n``. Its vertex sits at ``z = 0``; the image
surface lies below it, inside the resin. For each view ``j`` an orthographic bundle arrives from
the view's centre angle ``θ_j = -F/2 + (j + 1/2) F / v`` (positive towards +x), sampled across the
whole aperture, is refracted into the resin and intersected with the image surface. Pixels are
mirrored under the lens: view ``j`` belongs to pixel ``v - 1 - j`` counted from the left (light from
the left lands on the right). The objective is the mean squared distance of the hits from their
pixel's centre, in pixel widths (the paper's "average focus error normalised to pixel size").

Models: ``spherical`` (curvature, image depth) and ``aspheric`` (curvature, conic, a4, a6[, a8 ...],
image depth), optimised with ``scipy.optimize.least_squares`` under bounds that keep the lens a
graph over its aperture ((1 + k) c² r² < 1: no vertical tangent). Image surfaces, optimised jointly:
``planar``; ``patches`` (one depth per pixel: a stepped surface); ``facets`` (piecewise linear through
depths at the pixel boundaries); ``curve`` (depth d + b2 x² + b4 x⁴).

Designs scale exactly with the width (every length by W, pixel errors unchanged), so each
(F, n, v, model, image surface, rays, asphere terms) is designed once at W = 1 and cached on disk
(:func:`cache_dir`; clear with ``lenticad lenses --clear-cache`` or by deleting that folder).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from ..exceptions import LensDesignError, ManufacturingError, ParameterError
from ..layout import NO_LENS_WIDTH, Layout
from ..optics.image_surfaces import image_surface_kind
from ..optics.lens_models import lens_model
from ..optics.lens_trace import (  # noqa: F401  (also lenticad.solver.lenses.*, as before the move)
    Trace,
    pixel_targets_mm,
    trace_lens,
    view_angles_deg,
)
from ..optics.raytrace import OK
from ..optics.surfaces import Decentred, EvenAsphere
from .lens_cache import (  # noqa: F401  (also lenticad.solver.lenses.*, as before the split)
    _MEMO,
    SHIPPED_DESIGNS_DIR,
    cache_dir,
    cache_path,
    cached_design,
    clear_cache,
    is_cached,
    shipped_path,
    shipped_specs,
    store_design,
)
from .lens_types import (  # noqa: F401  (also lenticad.solver.lenses.*, as before the split)
    DESIGN_VERSION,
    IMAGE_SURFACES,
    MAX_RAY_ANGLE_DEG,
    MODELS,
    DesignSpec,
    ImageSurface,
    LensDesign,
)

_MAX_DECENTRE = 2.0  # a steered lens's vertex stays within two widths of its aperture centre

# --------------------------------------------------------------------------- tracing


def focus_residuals_px(trace: Trace, width_mm: float, views: int, penalty_px: float, image: ImageSurface) -> np.ndarray:
    """(v, N, 2) offset (x, z) of each hit from its pixel centre on the image surface, in pixel widths.

    The pixel centre is the point of the image surface above the centre of the pixel's column, so a
    ray landing on a tilted facet is charged for its distance in z as well (a steep facet cannot
    hide defocus). Failed rays get ``penalty_px`` in x.
    """
    p = width_mm / views
    target = pixel_targets_mm(width_mm, views)
    zc = -image.depth(target, width_mm / 2)[:, None]
    dx = (trace.x_image - target[:, None]) / p
    dz = (trace.z_image - zc) / p
    ok = (trace.status == OK) & np.isfinite(dx) & np.isfinite(dz)
    return np.stack([np.where(ok, dx, penalty_px), np.where(ok, dz, 0.0)], axis=-1)


def _per_view_rms(res: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.sum(res * res, axis=-1), axis=1))


def _mean_square(res: np.ndarray) -> float:
    return float(np.mean(np.sum(res * res, axis=-1)))


# --------------------------------------------------------------------------- optimisation


def _image_count(spec: DesignSpec) -> int:
    return image_surface_kind(spec.image_surface).count(spec.views)


def _n_lens(spec: DesignSpec) -> int:
    """Parameters of the lens surface, the decentre of a rotated lens included."""
    return lens_model(spec.model).count(spec.asphere_terms) + (spec.rotation_deg != 0.0)


def _unpack(spec: DesignSpec, p: np.ndarray, r: float) -> tuple[EvenAsphere, float, ImageSurface]:
    """(surface about its vertex, decentre, image surface) of a parameter vector.

    Upright: ``c [, q, a4, ...], image``. Rotated: ``u | c, q, a4 ..., s, image`` where ``s`` is the
    decentre and the graph bound covers the whole reach ``r + |s|`` from the vertex:
    spherical ``c = u / (r + |s|)`` with ``u < 1``, aspheric ``q = (1 + k) c² (r + |s|)² < 1``.
    """
    steered = spec.rotation_deg != 0.0
    m = _n_lens(spec)
    s = float(p[m - 1]) if steered else 0.0
    reach = r + abs(s)
    c, k, coeffs = lens_model(spec.model).surface(p, spec.asphere_terms, steered, reach)
    image = ImageSurface(spec.image_surface, tuple(float(a) for a in p[m:]))
    return EvenAsphere(c, k, coeffs), s, image


def _bounds(spec: DesignSpec, r: float) -> tuple[np.ndarray, np.ndarray]:
    steered = spec.rotation_deg != 0.0
    lo, hi = lens_model(spec.model).bounds(r, spec.asphere_terms, steered)
    if steered:
        lo += [-_MAX_DECENTRE * 2 * r]
        hi += [_MAX_DECENTRE * 2 * r]
    image_lo, image_hi = image_surface_kind(spec.image_surface).bounds(spec.views)
    return np.asarray(lo + image_lo), np.asarray(hi + image_hi)


def _evaluate(spec: DesignSpec, p: np.ndarray, width: float = 1.0) -> tuple[np.ndarray, Trace]:
    r = width / 2
    base, s, image = _unpack(spec, p, r)
    surface = Decentred(base, s) if s else base
    trace = trace_lens(
        surface,
        image,
        r,
        spec.index,
        view_angles_deg(spec.fov_deg, spec.views) + spec.rotation_deg,
        spec.rays_per_view,
        column_only=spec.rotation_deg == 0.0,
    )
    res = focus_residuals_px(trace, width, spec.views, float(spec.views), image)
    return res, trace


def _mse(spec: DesignSpec, p: np.ndarray) -> float:
    res, _ = _evaluate(spec, p)
    return _mean_square(res)


def _fit(spec: DesignSpec, p0: np.ndarray, depth: float | None = None) -> tuple[np.ndarray, int]:
    lo, hi = _bounds(spec, 0.5)
    if depth is not None and (kind := image_surface_kind(spec.image_surface)).shaped and kind.depths_only:
        # shaped image surfaces stay within +-50 % of the planar design's depth: far from the lens,
        # and no spikes where few rays land
        m = _image_count(spec)
        lo[-m:], hi[-m:] = 0.5 * depth, 1.5 * depth
    span = hi - lo
    p0 = np.clip(p0, lo + 1e-9 * span, hi - 1e-9 * span)
    res = least_squares(
        lambda p: _evaluate(spec, p)[0].ravel(),
        p0,
        bounds=(lo, hi),
        method="trf",
        x_scale="jac",
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
        max_nfev=200 * (p0.size + 1),
    )
    x = res.x if np.all(np.isfinite(res.x)) else p0
    return (x, int(res.nfev)) if _mse(spec, x) <= _mse(spec, p0) else (p0, int(res.nfev))


def _paraxial_start(spec: DesignSpec) -> tuple[float, float]:
    """(c, d) of a thin lens mapping the outermost view to its pixel centre (W = 1), capped to a graph."""
    r = 0.5
    theta = math.radians(spec.fov_deg / 2 * (1 - 1 / spec.views)) if spec.views > 1 else math.radians(spec.fov_deg / 4)
    inside = math.asin(math.sin(theta) / spec.index)
    reach = r * (1 - 1 / spec.views) if spec.views > 1 else r / 2
    d = reach / max(math.tan(inside), 1e-9)
    c = min(spec.index / ((spec.index - 1) * d), 0.9 / r)
    return c, d


def _image_start(spec: DesignSpec, d: float) -> list[float]:
    return image_surface_kind(spec.image_surface).start(d, spec.views)


def _design_normalised(spec: DesignSpec) -> LensDesign:
    if spec.rotation_deg != 0.0:
        return _design_rotated(spec)
    r = 0.5
    c0, d0 = _paraxial_start(spec)
    planar = replace(spec, image_surface="planar")
    sph = replace(planar, model="spherical")
    start = np.array([c0, d0])
    start_mse = _mse(sph, start)
    p_sph, nfev = _fit(sph, start)
    best_spec, best = sph, p_sph
    if lens_model(spec.model).conic:
        zeros = [0.0] * spec.asphere_terms
        from_sphere = np.array([p_sph[0], p_sph[0] ** 2 * r * r] + zeros + [p_sph[1]])
        q_ellipse = (1 - 1 / spec.index**2) * c0 * c0 * r * r
        from_ellipse = np.array([c0, q_ellipse] + zeros + [d0])
        start_mse = min(start_mse, _mse(planar, from_ellipse))
        fits = [_fit(planar, s) for s in (from_sphere, from_ellipse)]
        nfev += sum(f[1] for f in fits)
        best = min((f[0] for f in fits), key=lambda p: _mse(planar, p))
        best_spec = planar
    return _finish(spec, best_spec, best, start_mse, nfev)


def _design_rotated(spec: DesignSpec) -> LensDesign:
    """A lens whose views are centred on ``spec.rotation_deg``, its pixels kept in its column.

    Starts from the upright planar design turned rigidly about its vertex and moved back over its
    pixels: for a sphere of radius R over an image at depth d that is a decentre (d - R) sin φ and a
    depth d cos φ + R (1 - cos φ) below the new top; then lens, decentre and depth are refitted for
    the turned bundles (and the image surface, when shaped). (A second start with no decentre
    converged to the same designs in every case tried, at twice the time, so it is not made.)
    """
    r = 0.5
    planar = replace(spec, image_surface="planar")
    up = design_lens(replace(planar, rotation_deg=0.0), 1.0)
    phi = math.radians(spec.rotation_deg)
    R, d = 1.0 / up.c, float(up.image.params[0])
    s0, d0 = (d - R) * math.sin(phi), d * math.cos(phi) + R * (1 - math.cos(phi))
    reach = r + abs(s0)
    p0 = np.array([*lens_model(spec.model).rotated_start(up.c, up.k, up.coeffs, reach), s0, d0])
    lo, hi = _bounds(planar, r)
    p0 = np.clip(p0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    best, nfev = _fit(planar, p0)
    return _finish(spec, planar, best, _mse(planar, p0), nfev)


def _finish(spec: DesignSpec, best_spec: DesignSpec, best: np.ndarray, start_mse: float, nfev: int) -> LensDesign:
    """Fit the shaped image surface (if any) on top of the planar design ``best``; check; build the design."""
    r = 0.5
    if image_surface_kind(spec.image_surface).shaped:
        lens_part = best[:-1]
        p_img, n2 = _fit(spec, np.concatenate([lens_part, _image_start(spec, float(best[-1]))]), depth=float(best[-1]))
        nfev += n2
        best_spec, best = spec, p_img
    res, trace = _evaluate(best_spec, best)
    mse = _mean_square(res)
    if not math.isfinite(mse) or mse > start_mse * (1 + 1e-12):
        raise LensDesignError(
            f"lens design for F={spec.fov_deg} deg, n={spec.index}, {spec.views} views ({spec.model}, "
            f"{spec.image_surface}, rotated {spec.rotation_deg:g} deg): the optimiser ended worse than its start "
            f"(mse {mse:g} > {start_mse:g})"
        )
    surface, decentre, image = _unpack(best_spec, best, r)
    return LensDesign(
        spec=spec,
        width_mm=1.0,
        c=surface.c,
        k=surface.k,
        coeffs=surface.coeffs,
        image=image,
        per_view_rms_px=tuple(float(v) for v in _per_view_rms(res)),
        mse_px2=mse,
        start_mse_px2=start_mse,
        failed_rays=int(np.sum(trace.status != OK)),
        nfev=nfev,
        decentre_mm=decentre,
    )


def design_lens(spec: DesignSpec, width_mm: float = 1.0, *, use_cache: bool = True) -> LensDesign:
    """Design (or fetch from the cache) the lens of ``spec`` and scale it to ``width_mm``.

    A lens rotated by -φ is the mirror image of the one rotated by +φ; only the latter is designed.

    Parameters
    ----------
    spec : DesignSpec
    width_mm : float
        The lens width (mm); the design is made at 1 mm and scaled.
    use_cache : bool
        Read and write the on-disk cache (:func:`cache_dir`).

    Returns
    -------
    LensDesign
    """
    spec = spec.validate()
    if not (math.isfinite(width_mm) and width_mm > 0):
        raise ParameterError(f"`width_mm`: expected a positive lens width, got {width_mm}")
    if spec.rotation_deg < 0:
        return design_lens(replace(spec, rotation_deg=-spec.rotation_deg), width_mm, use_cache=use_cache).mirrored()
    design = cached_design(spec) if use_cache else None
    if design is None:
        design = _design_normalised(spec)
        if use_cache:
            store_design(spec, design, on_disk=True)
    elif use_cache:
        store_design(spec, design, on_disk=False)
    return design.scaled(width_mm)


def design_lenses(
    profile, *, model: str = "aspheric", image_surface: str = "planar", widths_mm: Sequence[float] | None = None
) -> dict[float, LensDesign]:
    """Design (or fetch from the cache) every lens of a print profile.

    Parameters
    ----------
    profile : PrintProfile
        Field of view, refractive index, pixel pitch and the candidate lens widths.
    model, image_surface : str
        The lens model and image surface (as ``lenticad lenses --model/--image-surface``).
    widths_mm : sequence of float, optional
        Lens widths to design (mm, whole numbers of pixels); default: every width of the profile.

    Returns
    -------
    dict float -> LensDesign
        One design per lens width (mm), scaled to that width.
    """
    out = {}
    for w in widths_mm if widths_mm is not None else profile.lens_widths_mm:
        views = int(round(w / profile.pixel_pitch_mm))
        if views < 1 or abs(views * profile.pixel_pitch_mm - w) > 1e-9:
            raise ParameterError(f"lens width {w} mm: not a whole number of {profile.pixel_pitch_mm} mm pixels")
        spec = DesignSpec(profile.fov_deg, profile.clear_refractive_index, views, model, image_surface)
        out[float(w)] = design_lens(spec, float(w))
    return out


@dataclass(frozen=True)
class LensRotation:
    """Lens axes turned towards a viewer ``viewer_distance_mm`` in front of the print centre.

    Every lens is designed for its tilt rounded to ``step_deg`` (designs are cached per tilt; a
    coarser step means fewer designs and an axis up to ``step_deg / 2`` off the viewer).
    """

    viewer_distance_mm: float
    step_deg: float = 1.0

    def __post_init__(self):
        if not (math.isfinite(self.viewer_distance_mm) and self.viewer_distance_mm > 0):
            raise ParameterError(
                f"`rotation.viewer_distance_mm` (scene [viewer] distance_mm): expected a viewer distance "
                f"> 0 mm, got {self.viewer_distance_mm}"
            )
        if not (math.isfinite(self.step_deg) and 0 < self.step_deg <= 10):
            raise ParameterError(
                f"`rotation.step_deg` (scene [print] rotation_step_deg): expected 0 < step "
                f"<= 10 degrees, got {self.step_deg}"
            )

    def tilt_deg(self, x_centre_mm: float | np.ndarray) -> np.ndarray:
        """Tilt (degrees, towards +x) of lenses centred ``x_centre_mm`` from the print centre, rounded to the step."""
        exact = axis_tilt_deg(x_centre_mm, self.viewer_distance_mm)
        return np.round(np.asarray(exact) / self.step_deg) * self.step_deg + 0.0  # + 0.0: no -0.0


def _rotated_task(spec: DesignSpec) -> tuple:
    return spec, design_lens(spec, 1.0)


def rotated_designs(
    designs: dict,
    widths: np.ndarray,
    x_centre_mm: np.ndarray,
    rotation: LensRotation,
    progress=None,
    profile=None,
    jobs: int | None = None,
) -> dict[tuple[int, float], LensDesign]:
    """The design of every (lens width in pixels, tilt) a print's elements need.

    ``widths`` and ``x_centre_mm`` (E,) describe the elements (bare pixels are skipped); ``designs``
    holds the upright design per width. ``progress(done, total)`` is called after each design.
    With ``profile``, a rotated lens that breaks one of its limits (a turned lens sits deeper) raises
    :class:`ManufacturingError`. Designs missing from the cache are made in ``jobs`` processes
    (default: one per core); each is a pure function of its spec, so where it ran does not matter.
    """
    w = np.asarray(widths, dtype=np.int64)
    lens = w != NO_LENS_WIDTH
    tilts = rotation.tilt_deg(np.asarray(x_centre_mm, dtype=np.float64)[lens])
    pairs = sorted({(int(a), float(b)) for a, b in zip(w[lens].tolist(), tilts.tolist())})
    out = {}
    problems: list[str] = []
    # the designs to make (|tilt|: -tilt is the mirror image), in parallel when there are several
    todo = list(
        dict.fromkeys(replace(designs[width].spec, rotation_deg=abs(tilt)) for width, tilt in pairs if tilt != 0.0)
    )
    todo = [spec for spec in todo if not is_cached(spec)]
    workers = max(1, min(len(todo), jobs or os.cpu_count() or 1))
    made = 0
    if workers > 1:
        from ..executors import ProcessPool

        for spec, d in ProcessPool(workers)(_rotated_task, todo):
            store_design(spec, d, on_disk=False)  # also when the cache cannot be written
            made += 1
            if progress is not None:
                progress(made, len(pairs))
    for i, (width, tilt) in enumerate(pairs):
        d = designs[width] if tilt == 0.0 else designs[width].rotated(tilt)
        out[(width, tilt)] = d
        if profile is not None and tilt != 0.0:
            problems += [f"{p} (turned {tilt:g} deg)" for p in manufacturing_violations(d, profile)]
        if progress is not None:
            progress(max(made, i + 1), len(pairs))
    if problems:
        raise ManufacturingError("; ".join(dict.fromkeys(problems)))
    return out


def axis_tilt_deg(x_centre_mm: float | np.ndarray, viewer_distance_mm: float) -> float | np.ndarray:
    """Tilt of a lens's optical axis so it points at a viewer ``viewer_distance_mm`` in front of x = 0."""
    if not viewer_distance_mm > 0:
        raise ParameterError(f"viewer distance: expected > 0 mm, got {viewer_distance_mm}")
    return np.degrees(np.arctan2(-np.asarray(x_centre_mm, dtype=np.float64), viewer_distance_mm))


def evaluate_design(
    design: LensDesign, angles_deg: Sequence[float] | None = None, rays_per_view: int | None = None
) -> np.ndarray:
    """(len(angles),) rms focus error in pixels of bundles from world ``angles_deg`` (default: the views).

    A rotated design is traced as printed (decentred surface, pixels in the column); its default
    angles are its views, centred on its rotation. Bundle ``j`` is scored against the pixel of view ``j``.
    """
    spec = design.spec
    angles = (
        view_angles_deg(spec.fov_deg, spec.views) + design.rotation_deg
        if angles_deg is None
        else np.asarray(angles_deg)
    )
    trace = trace_lens(
        design.surface,
        design.image,
        design.half_width_mm,
        spec.index,
        angles,
        rays_per_view or spec.rays_per_view,
        column_only=design.rotation_deg == 0.0,
    )
    res = focus_residuals_px(trace, design.width_mm, spec.views, float(spec.views), design.image)
    return _per_view_rms(res)


def evaluate_design_split(design: LensDesign, angles_deg: Sequence[float]) -> dict[str, list[float]]:
    """Per bundle from world ``angles_deg``: the fraction of its rays that miss the lens's own pixel
    column (or the lens), and the rms focus error in pixels of the rays that land — the two things
    :func:`evaluate_design` folds into one number by charging a miss a fixed penalty."""
    spec = design.spec
    trace = trace_lens(
        design.surface,
        design.image,
        design.half_width_mm,
        spec.index,
        np.asarray(angles_deg),
        spec.rays_per_view,
        column_only=True,
    )
    res = focus_residuals_px(trace, design.width_mm, spec.views, np.nan, design.image)
    landed = np.isfinite(res[..., 0])
    sq = np.where(landed, res[..., 0] ** 2 + res[..., 1] ** 2, 0.0)
    n = landed.sum(axis=1)
    rms = np.where(n > 0, np.sqrt(sq.sum(axis=1) / np.maximum(n, 1)), np.nan)
    return {
        "fraction_missed": (1.0 - n / landed.shape[1]).tolist(),
        "rms_px_of_landed_rays": [None if not np.isfinite(v) else float(v) for v in rms],
    }


def manufacturing_violations(design: LensDesign, profile) -> list[str]:
    """Every limit of ``profile`` this lens breaks (empty when it can be printed)."""
    out = []
    w = design.width_mm
    if w < profile.min_lens_width_mm - 1e-12:
        out.append(f"lens {w:g} mm is narrower than the printer's minimum lens width {profile.min_lens_width_mm:g} mm")
    if design.pixel_mm < profile.min_feature_mm - 1e-12:
        out.append(
            f"lens {w:g} mm: its {design.pixel_mm:g} mm pixels are below the minimum feature "
            f"{profile.min_feature_mm:g} mm"
        )
    if design.sag_mm < profile.layer_mm:
        out.append(f"lens {w:g} mm: its height {design.sag_mm:.4f} mm is below one {profile.layer_mm:g} mm layer")
    total = design.thickness_mm + profile.black_max_thickness_mm
    if total > profile.tray_mm[2]:
        out.append(f"lens {w:g} mm: needs {total:.1f} mm of print thickness, the tray allows {profile.tray_mm[2]:g} mm")
    return out


def require_manufacturable(design: LensDesign, profile) -> None:
    """Raise :class:`ManufacturingError` naming the first limit the lens breaks."""
    problems = manufacturing_violations(design, profile)
    if problems:
        raise ManufacturingError("; ".join(problems))


def lens_designs(layout: Layout, profile, *, model: str = "aspheric", image_surface: str = "planar") -> dict:
    """One LensDesign per lens width (pixels) the layout uses, checked against the profile's limits."""
    designs = {}
    problems = []
    for w in sorted({int(v) for v in np.unique(layout.widths)} - {NO_LENS_WIDTH}):
        spec = DesignSpec(profile.fov_deg, profile.clear_refractive_index, w, model, image_surface)
        d = design_lens(spec, w * profile.pixel_pitch_mm)
        problems += manufacturing_violations(d, profile)
        designs[w] = d
    if problems:
        raise ManufacturingError("; ".join(problems))
    return designs
