"""Plain 2-D optics: surface profiles, ray tracing, a lens traced (``lens_trace``), where its light lands
(``landing``), printed surfaces and the registries of image surfaces and lens models. Imports nothing else of
lenticad."""

from .raytrace import MISS, OK, TIR, Placed, intersect, intersect_plane_z, refract
from .surfaces import Conic, Decentred, EvenAsphere, EvenPolynomial, Plane, Polyline, Surface

__all__ = [
    "MISS",
    "OK",
    "TIR",
    "Conic",
    "Decentred",
    "EvenAsphere",
    "EvenPolynomial",
    "Placed",
    "Plane",
    "Polyline",
    "Surface",
    "intersect",
    "intersect_plane_z",
    "refract",
]
