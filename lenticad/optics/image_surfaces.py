"""The registry of image-surface kinds: what each shape the pixels of a lens sit on means, in one place.

Every kind carries its parameter count, bounds and starting values for the lens design, its depth below
the vertex, how it scales, mirrors and is traced, and the per-pixel depths the CAD export prints. Parameters
are depths below the lens vertex (mm, positive down):

* ``planar``  ``(d,)``: one depth for every pixel;
* ``patches`` ``(d_0 .. d_{v-1})``: one depth per pixel, left to right (a stepped surface);
* ``facets``  ``(d_0 .. d_v)``: depths at the pixel boundaries, left to right, joined by straight lines;
* ``curve``   ``(d, b2, b4)``: the depth ``d + b2 x² + b4 x⁴`` (designed and simulated, never printed).

Callers look a kind up with :func:`image_surface_kind` and ask it; nothing outside this module tests a
kind's name.
"""

from __future__ import annotations

import numpy as np

from .surfaces import EvenPolynomial, Polyline, Surface

#: Bounds of every depth parameter in the lens design (mm at a 1 mm lens): above the vertex is impossible
DEPTH_BOUNDS_MM = (1e-4, 1e3)


class ImageSurfaceType:
    """One kind of image surface (see the module docstring); subclasses fill in the shape.

    Attributes
    ----------
    name : str
        The kind's name, as layouts, designs and ``--image-surface`` spell it.
    shaped : bool
        False for the planar surface every design starts from; True where the surface is refined on top of it.
    printable : bool
        Whether the CAD export can build it (pixels of straight segments).
    stepped : bool
        Whether the depth jumps at pixel boundaries (a plot draws it as steps).
    depths_only : bool
        Whether every parameter is a depth (the design keeps those near the planar design's depth).
    parameter_key : str
        The key its parameters are saved under in a design's dictionary.
    """

    name = ""
    shaped = True
    printable = True
    stepped = False
    depths_only = True
    parameter_key = "depths_mm"

    def count(self, views: int) -> int:  # pragma: no cover - interface
        """Number of parameters for a lens of ``views`` pixels."""
        raise NotImplementedError

    def bounds(self, views: int) -> tuple[list[float], list[float]]:
        """(lower, upper) bounds of the parameters in the lens design (a 1 mm lens)."""
        m = self.count(views)
        return [DEPTH_BOUNDS_MM[0]] * m, [DEPTH_BOUNDS_MM[1]] * m

    def start(self, depth_mm: float, views: int) -> list[float]:
        """Starting parameters for a refinement from the planar design at ``depth_mm``."""
        return [depth_mm] * self.count(views)

    def depth(self, params: np.ndarray, x: np.ndarray, half_width: float) -> np.ndarray:  # pragma: no cover
        """Depth below the vertex (mm) at ``x`` (mm from the lens centre); same shape as ``x``."""
        raise NotImplementedError

    def scaled(self, params: np.ndarray, factor: float) -> np.ndarray:
        """The parameters of the surface with every length multiplied by ``factor``."""
        return params * factor

    def mirrored(self, params: tuple[float, ...]) -> tuple[float, ...]:
        """The parameters of the surface reflected in x = 0."""
        return params

    def aim_depths(self, params: tuple[float, ...], views: int, rays_per_view: int) -> np.ndarray | None:
        """(views * rays,) depth each design ray is intersected at (a flat surface), or None: trace :meth:`graph`."""
        return None

    def design_graph(self, params: tuple[float, ...], half_width: float) -> Surface:  # pragma: no cover
        """The surface as a graph the lens design intersects its rays with (kinds :meth:`aim_depths` leaves)."""
        raise NotImplementedError

    def graph(self, params: tuple[float, ...], half_width: float, views: int) -> Surface:
        """The surface as a graph (sag = depth below the vertex) a ray from any angle can meet."""
        return self.design_graph(params, half_width)

    def pixel_edge_depths(self, params: tuple[float, ...], count: int) -> tuple[np.ndarray, np.ndarray]:
        """(count,) depths at the left and right edge of each pixel, as the CAD export prints them."""
        raise NotImplementedError(f"the {self.name} image surface is not printable")  # pragma: no cover


class Planar(ImageSurfaceType):
    """One depth for every pixel."""

    name = "planar"
    shaped = False

    def count(self, views):
        """One depth."""
        return 1

    def depth(self, params, x, half_width):
        """The one depth everywhere."""
        return np.full_like(x, params[0])

    def aim_depths(self, params, views, rays_per_view):
        """Every ray meets the plane at the one depth."""
        return np.full(views * rays_per_view, params[0])

    def graph(self, params, half_width, views):
        """A flat segment over the lens."""
        return Polyline((-half_width, half_width), (params[0], params[0]))

    def pixel_edge_depths(self, params, count):
        """Every pixel at the one depth."""
        d = np.full(count, params[0])
        return d, d.copy()


class Patches(ImageSurfaceType):
    """One depth per pixel: a stepped surface."""

    name = "patches"
    stepped = True

    def count(self, views):
        """One depth per pixel."""
        return views

    def depth(self, params, x, half_width):
        """The depth of the pixel ``x`` lies over."""
        v = params.size
        i = np.clip(np.floor((x + half_width) / (2 * half_width) * v).astype(int), 0, v - 1)
        return params[i]

    def mirrored(self, params):
        """The pixels in reverse order."""
        return params[::-1]

    def aim_depths(self, params, views, rays_per_view):
        """Each view's bundle meets its own pixel's patch (view j belongs to pixel v - 1 - j)."""
        pix = (
            np.repeat(np.arange(views)[::-1], rays_per_view)
            if len(params) == views
            else np.zeros(views * rays_per_view, int)
        )
        return np.asarray(params)[pix]

    def graph(self, params, half_width, views):
        """Flat steps with near-vertical risers (1e-7 of the width) so the graph stays single-valued."""
        r = half_width
        edges = np.linspace(-r, r, views + 1)
        eps = 1e-7 * 2 * r
        xs: list[float] = []
        zs: list[float] = []
        for i, depth in enumerate(params):
            xs += [edges[i] + (eps if i else 0.0), edges[i + 1] - (eps if i < views - 1 else 0.0)]
            zs += [depth, depth]
        return Polyline(tuple(xs), tuple(zs))

    def pixel_edge_depths(self, params, count):
        """Each pixel flat at its own depth."""
        d = np.asarray(params)
        return d, d.copy()


class Facets(ImageSurfaceType):
    """Depths at the pixel boundaries joined by straight lines."""

    name = "facets"

    def count(self, views):
        """A depth at each of the ``views + 1`` pixel boundaries."""
        return views + 1

    def depth(self, params, x, half_width):
        """Linear between the boundary depths."""
        xs = np.linspace(-half_width, half_width, params.size)
        return np.interp(x, xs, params)

    def mirrored(self, params):
        """The boundaries in reverse order."""
        return params[::-1]

    def design_graph(self, params, half_width):
        """The polyline through the boundary depths."""
        return Polyline(tuple(np.linspace(-half_width, half_width, len(params))), tuple(params))

    def pixel_edge_depths(self, params, count):
        """Each pixel from its left boundary's depth to its right one's."""
        d = np.asarray(params)
        return d[:-1], d[1:]


class Curve(ImageSurfaceType):
    """The depth ``d + b2 x² + b4 x⁴``."""

    name = "curve"
    printable = False
    depths_only = False
    parameter_key = "d_b2_b4_mm"

    def count(self, views):
        """``d``, ``b2`` and ``b4``."""
        return 3

    def bounds(self, views):
        """The depth as any kind's; the even coefficients of either sign."""
        return [DEPTH_BOUNDS_MM[0], -1e3, -1e4], [DEPTH_BOUNDS_MM[1], 1e3, 1e4]

    def start(self, depth_mm, views):
        """Flat at ``depth_mm``."""
        return [depth_mm, 0.0, 0.0]

    def depth(self, params, x, half_width):
        """The even polynomial."""
        return params[0] + params[1] * x**2 + params[2] * x**4

    def scaled(self, params, factor):
        """``d`` scales with lengths, ``b2`` as 1/length and ``b4`` as 1/length³."""
        return np.array([params[0] * factor, params[1] / factor, params[2] / factor**3])

    def design_graph(self, params, half_width):
        """The even polynomial as a surface."""
        return EvenPolynomial(tuple(params))


#: Every kind, by name, in the order ``--image-surface`` lists them.
IMAGE_SURFACE_KINDS: dict[str, ImageSurfaceType] = {k.name: k for k in (Planar(), Patches(), Facets(), Curve())}


def image_surface_kind(name: str) -> ImageSurfaceType:
    """The kind called ``name``; ``KeyError`` naming the known ones when there is none."""
    try:
        return IMAGE_SURFACE_KINDS[str(name)]
    except KeyError:
        raise KeyError(f"image surface {name!r}: expected one of {', '.join(IMAGE_SURFACE_KINDS)}") from None
