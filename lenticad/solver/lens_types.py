"""The lens design's types: what a design depends on (:class:`DesignSpec`), the image surface the pixels sit on
(:class:`ImageSurface`) and the design itself (:class:`LensDesign`), with their JSON form.

Pure data and closed-form geometry; the ray tracing and the optimiser are in :mod:`lenticad.solver.lenses`, the
on-disk cache in :mod:`lenticad.solver.lens_cache`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from ..exceptions import ParameterError
from ..kinds import ImageSurfaceKind, LensModel, names
from ..optics.image_surfaces import ImageSurfaceType, image_surface_kind
from ..optics.surfaces import Decentred, EvenAsphere

MODELS = names(LensModel)
IMAGE_SURFACES = names(ImageSurfaceKind)
DESIGN_VERSION = 2
MAX_RAY_ANGLE_DEG = 75.0  # the outermost view of a rotated lens arrives at most this far from the normal


@dataclass(frozen=True)
class DesignSpec:
    """What a normalised design (a lens 1 mm wide, scaled to its width afterwards) depends on.

    Attributes
    ----------
    fov_deg : float
        Full field of view of the lens (degrees), split into ``views`` equal view angles.
    index : float
        Refractive index of the clear resin.
    views : int
        Pixels under the lens (= its width in image-surface pixels).
    model : "spherical" or "aspheric"
        Lens surface: a circle, or a conic with ``asphere_terms`` even polynomial terms.
    image_surface : "planar", "patches", "facets" or "curve"
        Shape of the black-resin image surface, optimised with the lens.
    rays_per_view : int
        Rays per view bundle across the aperture in the optimisation.
    asphere_terms : int
        Even terms beyond the conic (2 = a4, a6; up to 5).
    rotation_deg : float
        Tilt of the lens's views towards a viewer (paper "Lens Rotation"); 0 upright.
    """

    fov_deg: float
    index: float
    views: int
    model: str = "aspheric"
    image_surface: str = "planar"
    rays_per_view: int = 33
    asphere_terms: int = 2  # a4, a6; 3 adds a8, up to 5 (a12)
    rotation_deg: float = 0.0  # axis turned towards +x by this much (lens rotation); 0: upright

    def validate(self) -> DesignSpec:
        """This spec, or :class:`ParameterError` naming the field that cannot be designed."""
        if not 0 < self.fov_deg < 180:
            raise ParameterError(f"field of view: expected 0 < F < 180 degrees, got {self.fov_deg}")
        if not self.index > 1:
            raise ParameterError(f"refractive index: expected n > 1, got {self.index}")
        if int(self.views) != self.views or self.views < 1:
            raise ParameterError(f"views: expected a whole number >= 1, got {self.views}")
        if self.model not in MODELS:
            raise ParameterError(f"lens `model`: expected one of {', '.join(MODELS)}, got {self.model!r}")
        if self.image_surface not in IMAGE_SURFACES:
            raise ParameterError(
                f"image surface: expected one of {', '.join(IMAGE_SURFACES)}, got {self.image_surface!r}"
            )
        if self.rays_per_view < 2:
            raise ParameterError(f"rays per view: expected >= 2, got {self.rays_per_view}")
        if not 1 <= self.asphere_terms <= 5:
            raise ParameterError(f"asphere terms: expected 1..5 (a4 .. a12), got {self.asphere_terms}")
        if self.fov_deg / 2 >= MAX_RAY_ANGLE_DEG:
            raise ParameterError(
                f"field of view {self.fov_deg:g} deg: its outermost views would leave the lens at "
                f"{self.fov_deg / 2:g} deg, beyond the {MAX_RAY_ANGLE_DEG:g} deg a lens is designed for; give a field "
                f"of view below {2 * MAX_RAY_ANGLE_DEG:g} deg (a profile's [display] fov_deg)"
            )
        if not (math.isfinite(self.rotation_deg) and abs(self.rotation_deg) + self.fov_deg / 2 < MAX_RAY_ANGLE_DEG):
            raise ParameterError(
                f"lens rotation {self.rotation_deg:g} deg: with a {self.fov_deg:g} deg field of view the "
                f"outermost view "
                f"would arrive beyond {MAX_RAY_ANGLE_DEG:g} deg; place the viewer further away"
            )
        return self

    def key(self) -> str:
        """The cache key: a stable hash of every field and the design code's version."""
        fields = asdict(self)
        if fields["rotation_deg"] == 0.0:  # upright designs keep the keys they had before rotation existed
            del fields["rotation_deg"]
        text = json.dumps({"v": DESIGN_VERSION, **fields}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]


@dataclass(frozen=True)
class ImageSurface:
    """The surface the pixels sit on, as depths below the lens vertex (mm, positive down).

    ``params``: planar ``(d,)``; patches ``(d_0 .. d_{v-1})`` per pixel, left to right; facets
    ``(d_0 .. d_v)`` at the pixel boundaries, left to right; curve ``(d, b2, b4)``.
    """

    kind: str
    params: tuple[float, ...]

    @property
    def type(self) -> ImageSurfaceType:
        """The kind's entry in the registry (:mod:`lenticad.optics.image_surfaces`): what the shape means."""
        return image_surface_kind(self.kind)

    def depth(self, x: np.ndarray, half_width: float) -> np.ndarray:
        """Depth below the vertex at ``x`` (mm)."""
        return self.type.depth(np.asarray(self.params), np.asarray(x, dtype=np.float64), half_width)

    def scaled(self, factor: float) -> ImageSurface:
        """The image surface scaled by ``factor`` (designs are made at 1 mm and scaled to their width)."""
        p = self.type.scaled(np.asarray(self.params, dtype=np.float64), factor)
        return ImageSurface(self.kind, tuple(float(v) for v in p))

    def mirrored(self) -> ImageSurface:
        """The image surface reflected in x = 0."""
        return ImageSurface(self.kind, self.type.mirrored(self.params))


@dataclass(frozen=True)
class LensDesign:
    """A designed lenslet of ``width_mm``: lens surface, image surface and focus errors.

    ``c`` (1/mm), ``k`` and ``coeffs`` (a4, a6, ... in mm^(1-2i)) give the lens surface sag; the
    image surface is given as depths below the vertex. ``per_view_rms_px`` is the rms focus error
    of each view's bundle in pixel widths (view order: θ from -F/2 to +F/2, plus the rotation).

    A rotated lens (``spec.rotation_deg`` φ, towards +x) serves views centred on φ while its pixels
    stay in its own column: its surface is the asphere with its vertex moved ``decentre_mm`` from the
    aperture centre, designed for the turned bundles (a decentred sphere is exactly a sphere turned
    about its centre). Turning a whole cell rigidly would carry its pixels ``d sin φ`` into the
    neighbour's column, which cannot be printed.

    Attributes
    ----------
    spec : DesignSpec
        What the design was made for.
    width_mm : float
        Lens width (mm).
    c, k : float
        Vertex curvature (1/mm) and conic constant of the lens surface.
    coeffs : tuple of float
        Even asphere coefficients a4, a6, ... (mm^(1-2i)).
    image : ImageSurface
        The image surface (kind and depths below the vertex, mm).
    per_view_rms_px : tuple of float
        (views,) rms focus error of each view's bundle (pixel widths).
    mse_px2, start_mse_px2 : float
        Mean squared focus error of the design and of the optimiser's start (px²).
    failed_rays, nfev : int
        Rays that missed in the final trace; cost evaluations the optimiser made.
    decentre_mm : float
        Offset of a rotated lens's vertex from the aperture centre (mm; 0 upright).
    """

    spec: DesignSpec
    width_mm: float
    c: float
    k: float
    coeffs: tuple[float, ...]
    image: ImageSurface
    per_view_rms_px: tuple[float, ...]
    mse_px2: float
    start_mse_px2: float
    failed_rays: int = 0
    nfev: int = 0
    decentre_mm: float = 0.0

    @property
    def half_width_mm(self) -> float:
        """Half the lens width (mm)."""
        return 0.5 * self.width_mm

    @property
    def pixel_mm(self) -> float:
        """Width of one pixel under the lens (mm)."""
        return self.width_mm / self.spec.views

    @property
    def rms_px(self) -> float:
        """RMS focus error over all views (pixels)."""
        return math.sqrt(self.mse_px2)

    @property
    def rotation_deg(self) -> float:
        """The lens's tilt towards the viewer (degrees; 0 upright)."""
        return self.spec.rotation_deg

    @property
    def base_surface(self) -> EvenAsphere:
        """The lens surface about its own vertex."""
        return EvenAsphere(self.c, self.k, self.coeffs)

    @property
    def surface(self):
        """The lens surface over its aperture (x from the aperture centre): decentred when rotated."""
        base = self.base_surface
        return Decentred(base, self.decentre_mm) if self.decentre_mm else base

    @property
    def sag_mm(self) -> float:
        """Lens height: sag at the lower rim below the vertex."""
        r = self.half_width_mm
        return float(np.max(self.surface.sag(np.array([-r, r]))))

    @property
    def thickness_mm(self) -> float:
        """Deepest point of the image surface below the vertex."""
        x = np.linspace(-self.half_width_mm, self.half_width_mm, 4 * self.spec.views + 1)
        return float(np.max(self.image.depth(x, self.half_width_mm)))

    def scaled(self, width_mm: float) -> LensDesign:
        """The same design at another width (every length scales, pixel errors do not)."""
        f = width_mm / self.width_mm
        coeffs = tuple(a / f ** (3 + 2 * i) for i, a in enumerate(self.coeffs))
        return replace(
            self,
            width_mm=float(width_mm),
            c=self.c / f,
            coeffs=coeffs,
            image=self.image.scaled(f),
            decentre_mm=self.decentre_mm * f,
        )

    def rotated(self, rotation_deg: float, *, use_cache: bool = True) -> LensDesign:
        """The design of this lens with its axis turned by ``rotation_deg`` (designed, or from the cache)."""
        from .lenses import design_lens

        return design_lens(replace(self.spec, rotation_deg=float(rotation_deg)), self.width_mm, use_cache=use_cache)

    def mirrored(self) -> LensDesign:
        """The design reflected in x = 0: rotation, decentre and the image surface change side."""
        return replace(
            self,
            spec=replace(self.spec, rotation_deg=-self.spec.rotation_deg),
            decentre_mm=-self.decentre_mm,
            image=self.image.mirrored(),
            per_view_rms_px=self.per_view_rms_px[::-1],
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (coefficients in mm), as cached and written into manifests."""
        return {
            "spec": asdict(self.spec),
            "width_mm": self.width_mm,
            "lens": {
                "c_per_mm": self.c,
                "radius_mm": (1 / self.c if self.c else None),
                "k": self.k,
                "coeffs_mm": {f"a{4 + 2 * i}": a for i, a in enumerate(self.coeffs)},
                "sag_mm": self.sag_mm,
            },
            "image_surface": {
                "kind": self.image.kind,
                self.image.type.parameter_key: list(self.image.params),
            },
            "thickness_mm": self.thickness_mm,
            "pixel_mm": self.pixel_mm,
            "rotation_deg": self.rotation_deg,
            "decentre_mm": self.decentre_mm,
            "per_view_rms_px": list(self.per_view_rms_px),
            "rms_px": self.rms_px,
            "mse_px2": self.mse_px2,
            "start_mse_px2": self.start_mse_px2,
            "failed_rays": self.failed_rays,
            "nfev": self.nfev,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LensDesign:
        """The design saved with :meth:`to_dict`."""
        img = d["image_surface"]
        params = img.get("depths_mm", img.get("d_b2_b4_mm"))
        return cls(
            spec=DesignSpec(**d["spec"]),
            width_mm=d["width_mm"],
            c=d["lens"]["c_per_mm"],
            k=d["lens"]["k"],
            coeffs=tuple(d["lens"]["coeffs_mm"].values()),
            image=ImageSurface(img["kind"], tuple(params)),
            per_view_rms_px=tuple(d["per_view_rms_px"]),
            mse_px2=d["mse_px2"],
            start_mse_px2=d["start_mse_px2"],
            failed_rays=d.get("failed_rays", 0),
            nfev=d.get("nfev", 0),
            decentre_mm=d.get("decentre_mm", 0.0),
        )
