"""The ``[colour]`` section of a print profile: a colour PolyJet printer's resins and the light they pass.

A colour PolyJet printer (Stratasys J-series, Connex3 class) places one of several resins per voxel: cyan,
magenta, yellow, black, white and clear. Under a content-adaptive lens the print's image is then an opaque colour
image plane: at each lens's image surface a colour layer (``colour_layer_mm``) halftoned from the palette, over
an opaque white layer (``white_layer_mm``) that stops every ray there, so light reaches the viewer only from the
pixel the ray lands on. The section says:

* how the print is lit: ``lighting = "front"`` (light from the viewer's side, reflected by the white) or
  ``"back"`` (a backlight through the white, which is then a thin diffuser);
* each material's name as the printer software knows it, the RGB code a voxel slice uses for it (GrabCAD Voxel
  Print maps slice colours to materials), its role (``"colour"``: halftoned in the colour layer, ``"white"``:
  the base under each pixel and a halftone colour of its own, ``"clear"``: the lenses) and its Beer-Lambert
  absorption per linear-RGB channel (1/mm, natural log);
* the white's diffuse reflectance and, for a backlit print, its transmittance, per channel.

A full-coverage patch of a colour resin then looks, in linear RGB, ``white_reflectance * exp(-2 a t)`` front-lit
(the light crosses the colour layer twice) and ``white_transmittance * exp(-a t)`` backlit, ``t`` the colour
layer and ``a`` the resin's absorption (:meth:`ColourPrinter.patch_linear_rgb`). Stratasys publishes none of
these optical numbers: the shipped profile marks each as an assumption to calibrate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import ProfileError

LIGHTINGS = ("front", "back")
ROLES = ("colour", "white", "clear")


@dataclass(frozen=True)
class ColourMaterial:
    """One resin: ``name`` as the printer software knows it, the slice ``rgb_code`` (0-255 each), its ``role``
    (``colour``, ``white`` or ``clear``) and ``absorption_per_mm`` (3,) per linear-RGB channel."""

    name: str
    rgb_code: tuple[int, int, int]
    role: str
    absorption_per_mm: tuple[float, float, float]


@dataclass(frozen=True)
class ColourPrinter:
    """A profile's ``[colour]`` section, checked (see the module docstring for each number's meaning)."""

    lighting: str
    colour_layer_mm: float
    white_layer_mm: float
    white_reflectance: tuple[float, float, float]
    white_transmittance: tuple[float, float, float]
    materials: tuple[ColourMaterial, ...]

    @property
    def halftone_materials(self) -> tuple[ColourMaterial, ...]:
        """The materials a pixel's colour layer is halftoned from: every colour resin and the white."""
        return tuple(m for m in self.materials if m.role in ("colour", "white"))

    @property
    def clear(self) -> ColourMaterial:
        """The lens resin."""
        return next(m for m in self.materials if m.role == "clear")

    def patch_linear_rgb(self) -> np.ndarray:
        """(P, 3) linear RGB of a full-coverage patch of each :attr:`halftone_materials` entry, as lit: front-lit
        ``white_reflectance * exp(-2 a t)``, backlit ``white_transmittance * exp(-a t)`` (``t`` the colour layer;
        a white voxel in the colour layer absorbs nothing beyond the white itself)."""
        return self._lit(np.array([m.absorption_per_mm for m in self.halftone_materials]) * self.colour_layer_mm)

    def colour_layers(self, layer_mm: float) -> int:
        """How many printer layers of ``layer_mm`` the colour layer holds (at least one)."""
        return max(1, int(round(self.colour_layer_mm / layer_mm)))

    def stacks(self, layers: int) -> np.ndarray:
        """(S, P) every voxel column a colour layer of ``layers`` layers can hold: how many of its layers each of
        :attr:`halftone_materials` fills (each row sums to ``layers``; the order within a column does not change
        its colour), in lexicographic order, a single material's full column among them."""
        P = len(self.halftone_materials)
        out: list[tuple[int, ...]] = []

        def fill(prefix: tuple[int, ...], left: int) -> None:
            if len(prefix) == P - 1:
                out.append((*prefix, left))
                return
            for k in range(left, -1, -1):
                fill((*prefix, k), left - k)

        fill((), int(layers))
        return np.array(out, dtype=np.int64)

    def stack_linear_rgb(self, layers: int) -> np.ndarray:
        """(S, 3) linear RGB of a patch of each :meth:`stacks` column, as lit: the light crosses every layer of the
        column (twice front-lit) and the absorptions add (Beer-Lambert), ``base * exp(-passes * t/L * sum n_k a_k)``;
        a column of one material is its :meth:`patch_linear_rgb`."""
        a = np.array([m.absorption_per_mm for m in self.halftone_materials], dtype=np.float64)
        return self._lit(self.stacks(layers) @ a * (self.colour_layer_mm / layers))

    def _lit(self, depth: np.ndarray) -> np.ndarray:
        """(N, 3) linear RGB, as lit, of columns whose absorption times thickness is ``depth`` (N, 3): the white's
        base through them once backlit, down and back up front-lit."""
        passes = 2.0 if self.lighting == "front" else 1.0
        base = np.asarray(self.white_reflectance if self.lighting == "front" else self.white_transmittance)
        return base[None, :] * np.exp(-passes * np.asarray(depth, dtype=np.float64))

    def to_dict(self) -> dict[str, Any]:
        """The section as it reads in a profile file (JSON-ready)."""
        return {
            "lighting": self.lighting,
            "colour_layer_mm": self.colour_layer_mm,
            "white_layer_mm": self.white_layer_mm,
            "white_reflectance": list(self.white_reflectance),
            "white_transmittance": list(self.white_transmittance),
            "materials": [
                {
                    "name": m.name,
                    "rgb_code": list(m.rgb_code),
                    "role": m.role,
                    "absorption_per_mm": list(m.absorption_per_mm),
                }
                for m in self.materials
            ],
        }


_KEYS = {"lighting", "colour_layer_mm", "white_layer_mm", "white_reflectance", "white_transmittance", "materials"}
_MATERIAL_KEYS = {"name", "rgb_code", "role", "absorption_per_mm"}


def _length(where: str, table: dict, key: str, layer_mm: float) -> float:
    """``table[key]`` as a thickness of at least one layer (mm)."""
    value = table.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProfileError(f"{where}: field {key} must be a thickness in mm, got {value!r}")
    if value < layer_mm - 1e-12:
        raise ProfileError(f"{where}: field {key} = {value:g} mm is thinner than one {layer_mm:g} mm layer")
    return float(value)


def _triple(where: str, key: str, value: Any, lo: float, hi: float) -> tuple[float, float, float]:
    """``value`` as three finite numbers in [lo, hi]."""
    ok = isinstance(value, list) and len(value) == 3
    ok = ok and all(not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in value)
    if not ok or not all(lo <= v <= hi for v in value):
        raise ProfileError(f"{where}: field {key} must be three numbers in [{lo:g}, {hi:g}] (R, G, B), got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _material(where: str, entry: Any) -> ColourMaterial:
    """One ``[[colour.materials]]`` entry, checked."""
    if not isinstance(entry, dict):
        raise ProfileError(f"{where}: expected a table, got {entry!r}")
    extra, missing = set(entry) - _MATERIAL_KEYS, _MATERIAL_KEYS - set(entry)
    if extra or missing:
        raise ProfileError(f"{where}: unknown {sorted(extra)} / missing {sorted(missing)} field(s)")
    name = entry["name"]
    if not isinstance(name, str) or not name.strip():
        raise ProfileError(f"{where}: field name must name the printer's material, got {name!r}")
    code = entry["rgb_code"]
    if not (isinstance(code, list) and len(code) == 3 and all(type(c) is int and 0 <= c <= 255 for c in code)):
        raise ProfileError(f"{where} ({name}): field rgb_code must be three whole numbers 0-255, got {code!r}")
    if entry["role"] not in ROLES:
        raise ProfileError(f"{where} ({name}): field role must be one of {', '.join(ROLES)}, got {entry['role']!r}")
    absorption = _triple(f"{where} ({name})", "absorption_per_mm", entry["absorption_per_mm"], 0.0, 1e6)
    return ColourMaterial(name, (code[0], code[1], code[2]), entry["role"], absorption)


def parse_colour_section(table: Any, layer_mm: float, where: str) -> ColourPrinter:
    """The checked :class:`ColourPrinter` of a profile's ``[colour]`` table (``where``: the file, for messages);
    a bad field raises :class:`~lenticad.exceptions.ProfileError` naming it."""
    where = f"{where} [colour]"
    if not isinstance(table, dict):
        raise ProfileError(f"{where}: expected a table")
    extra, missing = set(table) - _KEYS, _KEYS - set(table)
    if extra:
        raise ProfileError(f"{where}: unknown field(s) {', '.join(sorted(extra))}")
    if missing:
        raise ProfileError(f"{where}: missing field(s) {', '.join(sorted(missing))}")
    if table["lighting"] not in LIGHTINGS:
        raise ProfileError(f"{where}: field lighting must be one of {', '.join(LIGHTINGS)}, got {table['lighting']!r}")
    entries = table["materials"]
    if not isinstance(entries, list) or not entries:
        raise ProfileError(f"{where}: materials must be a list of [[colour.materials]] tables")
    materials = tuple(_material(f"{where} materials[{i}]", e) for i, e in enumerate(entries))
    roles = [m.role for m in materials]
    if roles.count("white") != 1 or roles.count("clear") != 1 or "colour" not in roles:
        raise ProfileError(f"{where}: materials need exactly one white, exactly one clear and at least one colour")
    for field in ("name", "rgb_code"):
        values = [getattr(m, field) for m in materials]
        if len(set(values)) != len(values):
            raise ProfileError(f"{where}: two materials share a {field} (a voxel slice could not tell them apart)")
    return ColourPrinter(
        lighting=table["lighting"],
        colour_layer_mm=_length(where, table, "colour_layer_mm", layer_mm),
        white_layer_mm=_length(where, table, "white_layer_mm", layer_mm),
        white_reflectance=_triple(where, "white_reflectance", table["white_reflectance"], 1e-3, 1.0),
        white_transmittance=_triple(where, "white_transmittance", table["white_transmittance"], 1e-3, 1.0),
        materials=materials,
    )
