"""PrintProfile: the printer and display numbers of one print, read from ``print_profiles/*.toml``.

Every printer number lenticad uses lives in a profile; none is written in code. A profile is
validated completely on load: a missing, unknown or out-of-range field raises
:class:`~lenticad.exceptions.ProfileError` naming the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from .colour_printer import ColourPrinter, parse_colour_section
from .exceptions import ProfileError

SCHEMA_VERSION = 1
DEFAULT_PROFILE = "objet500_connex"

# section -> key -> (type, required)
_SCHEMA: dict[str, dict[str, tuple[type, bool]]] = {
    "printer": {
        "model": (str, True),
        "tray_mm": (list, True),
        "layer_mm": (float, True),
        "min_feature_mm": (float, True),
        "voxel_xy_mm": (float, True),
        "surface_smoothing_mm": (float, False),
        "surface_roughness_rms_mm": (float, False),
        "layer_time_s": (float, False),
    },
    "display": {
        "pixel_pitch_mm": (float, True),
        "scanline_height_mm": (float, True),
        "fov_deg": (float, True),
    },
    "materials": {
        "clear_refractive_index": (float, True),
        "black_max_thickness_mm": (float, True),
        "clear_name": (str, True),
        "black_name": (str, True),
        "black_attenuation_per_mm": (float, True),
    },
    "lenses": {
        "widths_mm": (list, True),
        "no_lens": (bool, True),
        "min_width_mm": (float, True),
    },
    "fabrication": {
        "base_mm": (float, True),
        "margin_mm": (float, True),
        "baffle_mm": (float, True),
        "no_lens_skin_mm": (float, True),
    },
    "tiling": {
        "max_strip_height_mm": (float, True),
    },
}
#: optional sections, each parsed by its own module: ``[colour]`` (a colour printer, :mod:`lenticad.colour_printer`)
_OPTIONAL_SECTIONS = {"colour"}
_TOP_LEVEL = {"schema_version", "name", "description", *_SCHEMA, *_OPTIONAL_SECTIONS}


@dataclass(frozen=True)
class PrintProfile:
    """The numbers of one printer and display geometry (the TOML sections in brackets).

    Attributes hold physical units in their names; ``lens_widths_px`` gives the candidate
    lens widths in whole image-surface pixels.

    Attributes
    ----------
    name, description, printer_model, source : str
        The profile's name and description, the printer ``[printer] model``, the file it came from.
    tray_mm : (3,) float
        Build volume x, y, z (mm).
    layer_mm, voxel_xy_mm, min_feature_mm : float
        Layer height, lateral voxel and smallest printable feature (mm) ``[printer]``.
    surface_smoothing_mm, surface_roughness_rms_mm : float
        The printed-surface model (:mod:`lenticad.optics.printed`): levelling length and roughness (mm).
    layer_time_s : float or None
        Seconds per layer, for the print-time estimate (an assumption; see the shipped profile).
    pixel_pitch_mm, scanline_height_mm, fov_deg : float
        Image-surface pixel width (x), scanline height (y), every lens's full field of view ``[display]``.
    clear_refractive_index, black_max_thickness_mm, black_attenuation_per_mm : float
        Lens resin index; the darkest black's thickness (mm) and its Beer-Lambert attenuation (1/mm).
    clear_name, black_name : str
        Material names as the printer software knows them ``[materials]``.
    lens_widths_mm : tuple of float
        Candidate lens widths (mm, whole pixels); ``no_lens`` also allows bare pixels;
        ``min_lens_width_mm`` the smallest lens the printer forms ``[lenses]``.
    base_mm, margin_mm, baffle_mm, no_lens_skin_mm : float
        Clear floor, clear frame, black wall between scanlines, clear skin over a bare pixel (mm).
    max_strip_height_mm : float
        The longest strip (y, mm) one file holds ``[tiling]``.
    colour : ColourPrinter or None
        A colour printer's resins and lighting ``[colour]`` (:mod:`lenticad.colour_printer`); None for a
        two-material printer.
    """

    name: str
    description: str
    printer_model: str
    tray_mm: tuple[float, float, float]
    layer_mm: float
    min_feature_mm: float
    pixel_pitch_mm: float
    scanline_height_mm: float
    fov_deg: float
    clear_refractive_index: float
    black_max_thickness_mm: float
    lens_widths_mm: tuple[float, ...]
    no_lens: bool
    min_lens_width_mm: float
    voxel_xy_mm: float
    clear_name: str
    black_name: str
    black_attenuation_per_mm: float
    base_mm: float
    margin_mm: float
    baffle_mm: float
    no_lens_skin_mm: float
    max_strip_height_mm: float
    source: str = ""
    #: levelling length of the printed lens surface (:mod:`lenticad.optics.printed`); an assumption
    #: of one lateral voxel unless the profile measured it
    surface_smoothing_mm: float = 0.042
    surface_roughness_rms_mm: float = 0.0
    layer_time_s: float | None = None
    colour: ColourPrinter | None = None

    @property
    def lens_widths_px(self) -> tuple[int, ...]:
        """Candidate lens widths in pixels, ascending."""
        return tuple(int(round(w / self.pixel_pitch_mm)) for w in self.lens_widths_mm)

    @property
    def candidate_widths_px(self) -> tuple[int, ...]:
        """Every element width the solver may place: the lenses, plus 1 for a bare pixel."""
        widths = set(self.lens_widths_px)
        if self.no_lens:
            widths.add(1)
        return tuple(sorted(widths))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary of every field."""
        d = asdict(self)
        d["tray_mm"] = list(self.tray_mm)
        d["lens_widths_mm"] = list(self.lens_widths_mm)
        if self.colour is None:  # a two-material profile's dictionary is what it was before [colour] existed
            del d["colour"]
        else:
            d["colour"] = self.colour.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PrintProfile:
        """Rebuild a profile saved with :meth:`to_dict` (e.g. inside a layout file)."""
        try:
            d = dict(d)
            d["tray_mm"] = tuple(d["tray_mm"])
            d["lens_widths_mm"] = tuple(d["lens_widths_mm"])
            colour = d.pop("colour", None)
            profile = cls(**d)
        except (TypeError, KeyError) as exc:
            raise ProfileError(f"embedded print profile is invalid: {exc}") from None
        # the same checks as a profile file (a layout's embedded profile may have been edited by hand)
        flat = {"model": "printer_model", "widths_mm": "lens_widths_mm", "min_width_mm": "min_lens_width_mm"}
        data: dict[str, Any] = {
            "schema_version": SCHEMA_VERSION,
            "name": profile.name,
            "description": profile.description,
        }
        for section, keys in _SCHEMA.items():
            data[section] = {}
            for key in keys:
                value = getattr(profile, flat.get(key, key))
                data[section][key] = list(value) if isinstance(value, tuple) else value
        if colour is not None:
            data["colour"] = colour
        checked = parse_profile(data, f"embedded print profile {profile.name!r}")
        return replace(checked, source=profile.source)


def _builtin_dir() -> Path | None:
    """Folder of the shipped profiles: inside the installed package, or the source tree's."""
    packaged = resources.files("lenticad") / "print_profiles"
    if packaged.is_dir():
        return Path(str(packaged))
    source_tree = Path(__file__).resolve().parent.parent / "print_profiles"
    return source_tree if source_tree.is_dir() else None


def available_profiles() -> list[str]:
    """Names of the shipped profiles."""
    folder = _builtin_dir()
    return sorted(p.stem for p in folder.glob("*.toml")) if folder else []


def resolve_profile_path(name_or_path: str | Path) -> Path:
    """A profile's file: a path to a ``.toml`` file, or the name of a shipped profile."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.exists():
        if not candidate.is_file():
            raise ProfileError(f"print profile {candidate}: no such file")
        return candidate
    folder = _builtin_dir()
    if folder is not None and (folder / f"{name_or_path}.toml").is_file():
        return folder / f"{name_or_path}.toml"
    known = ", ".join(available_profiles()) or "none"
    raise ProfileError(f"print profile {name_or_path!r}: not a .toml file and not a shipped profile (shipped: {known})")


def _field(where: str, table: dict[str, Any], key: str, kind: type) -> Any:
    value = table[key]
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProfileError(f"{where}: field {key} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ProfileError(f"{where}: field {key} must be finite, got {value!r}")
        return value
    if not isinstance(value, kind):
        raise ProfileError(f"{where}: field {key} must be a {kind.__name__}, got {value!r}")
    return value


def _positive(where: str, key: str, value: float) -> float:
    if not value > 0:
        raise ProfileError(f"{where}: field {key} must be > 0, got {value!r}")
    return value


def parse_profile(data: dict[str, Any], source: str) -> PrintProfile:
    """Validate a profile's parsed TOML and build the :class:`PrintProfile`."""
    values = _section_values(data, source)
    _check_printer_values(values, source)
    checked = _checked_lens_widths(values, source)
    return _profile_of(data, values, checked, source)


def _section_values(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Every field of the profile's sections by name, each of its kind (unknown and missing fields refused)."""
    unknown = set(data) - _TOP_LEVEL
    if unknown:
        raise ProfileError(f"{source}: unknown field(s) {', '.join(sorted(unknown))}")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ProfileError(f"{source}: schema_version must be {SCHEMA_VERSION}, got {version!r}")
    if not isinstance(data.get("name"), str) or not data["name"]:
        raise ProfileError(f"{source}: field name must be a non-empty string")
    values: dict[str, Any] = {}
    for section, keys in _SCHEMA.items():
        table = data.get(section)
        if not isinstance(table, dict):
            raise ProfileError(f"{source}: missing section [{section}]")
        extra = set(table) - set(keys)
        if extra:
            raise ProfileError(f"{source}: unknown field(s) in [{section}]: {', '.join(sorted(extra))}")
        for key, (kind, required) in keys.items():
            where = f"{source} [{section}]"
            if key not in table:
                if required:
                    raise ProfileError(f"{where}: missing field {key}")
                continue
            values[key] = _field(where, table, key, kind)
    return values


def _check_printer_values(values: dict[str, Any], where: str) -> None:
    """Refuse printer, fabrication, tiling, material and display numbers no print can be made with."""
    tray = values["tray_mm"]
    if len(tray) != 3 or any(isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0 for t in tray):
        raise ProfileError(f"{where} [printer]: field tray_mm must be three positive numbers, got {tray!r}")
    for key in (
        "layer_mm",
        "min_feature_mm",
        "pixel_pitch_mm",
        "scanline_height_mm",
        "black_max_thickness_mm",
        "voxel_xy_mm",
        "black_attenuation_per_mm",
        "base_mm",
        "margin_mm",
        "max_strip_height_mm",
    ):
        _positive(where, key, values[key])
    if values.get("layer_time_s") is not None and not (
        math.isfinite(values["layer_time_s"]) and values["layer_time_s"] > 0
    ):
        raise ProfileError(f"{where} [printer]: field layer_time_s must be > 0 s, got {values['layer_time_s']}")
    for key in ("surface_smoothing_mm", "surface_roughness_rms_mm"):
        if key in values and not (math.isfinite(values[key]) and values[key] >= 0):
            raise ProfileError(f"{where} [printer]: field {key} must be a length >= 0 mm, got {values[key]}")
    if not values["no_lens_skin_mm"] > 0:
        raise ProfileError(f"{where} [fabrication]: field no_lens_skin_mm must be > 0, got {values['no_lens_skin_mm']}")
    if values["baffle_mm"] < values["min_feature_mm"]:
        raise ProfileError(
            f"{where} [fabrication]: baffle_mm = {values['baffle_mm']} is thinner than min_feature_mm = "
            f"{values['min_feature_mm']}"
        )
    if values["baffle_mm"] >= values["scanline_height_mm"]:
        raise ProfileError(
            f"{where} [fabrication]: baffle_mm must be thinner than a scanline ({values['scanline_height_mm']} mm)"
        )
    if values["max_strip_height_mm"] < values["scanline_height_mm"] + 2 * values["margin_mm"]:
        raise ProfileError(f"{where} [tiling]: max_strip_height_mm cannot hold one scanline and its margins")
    for name in ("clear_name", "black_name"):
        if not values[name].strip():
            raise ProfileError(f"{where} [materials]: field {name} must name the printer's material")
    if not 0 < values["fov_deg"] < 180:
        raise ProfileError(f"{where} [display]: field fov_deg must be in (0, 180), got {values['fov_deg']}")
    if not values["clear_refractive_index"] > 1:
        raise ProfileError(
            f"{where} [materials]: field clear_refractive_index must be > 1, got {values['clear_refractive_index']}"
        )


def _checked_lens_widths(values: dict[str, Any], where: str) -> list[float]:
    """The profile's lens widths (mm), each a whole number of pixels, printable and fitting the tray."""
    pitch = values["pixel_pitch_mm"]
    tray = values["tray_mm"]
    widths = values["widths_mm"]
    if not widths:
        raise ProfileError(f"{where} [lenses]: widths_mm is empty: a lenticular print needs at least one lens width")
    checked: list[float] = []
    for w in widths:
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not w > 0:
            raise ProfileError(f"{where} [lenses]: widths_mm must hold positive numbers, got {w!r}")
        px = w / pitch
        if abs(px - round(px)) > 1e-9 * max(1.0, px):
            raise ProfileError(f"{where} [lenses]: lens width {w} mm is not a whole number of {pitch} mm pixels")
        checked.append(float(w))
    _positive(where, "min_width_mm", values["min_width_mm"])
    small = [w for w in checked if w < values["min_width_mm"] - 1e-12]
    if small:
        raise ProfileError(
            f"{where} [lenses]: widths_mm {small} are below min_width_mm = {values['min_width_mm']} (the "
            f"smallest printable lens)"
        )
    if len(set(checked)) != len(checked):
        raise ProfileError(f"{where} [lenses]: widths_mm has duplicates")
    for w in checked:
        check_lens_fits(w, values["fov_deg"], values["clear_refractive_index"], tray, values, f"{where} [lenses]: ")
    return checked


def _profile_of(data: dict[str, Any], values: dict[str, Any], checked: list[float], source: str) -> PrintProfile:
    """The :class:`PrintProfile` of checked ``values`` and lens widths."""
    tray, pitch = values["tray_mm"], values["pixel_pitch_mm"]
    return PrintProfile(
        name=data["name"],
        description=str(data.get("description", "")),
        printer_model=values["model"],
        tray_mm=tuple(float(t) for t in tray),  # type: ignore[arg-type]
        layer_mm=values["layer_mm"],
        min_feature_mm=values["min_feature_mm"],
        pixel_pitch_mm=pitch,
        scanline_height_mm=values["scanline_height_mm"],
        fov_deg=values["fov_deg"],
        clear_refractive_index=values["clear_refractive_index"],
        black_max_thickness_mm=values["black_max_thickness_mm"],
        lens_widths_mm=tuple(sorted(checked)),
        no_lens=values["no_lens"],
        min_lens_width_mm=values["min_width_mm"],
        voxel_xy_mm=values["voxel_xy_mm"],
        clear_name=values["clear_name"],
        black_name=values["black_name"],
        black_attenuation_per_mm=values["black_attenuation_per_mm"],
        base_mm=values["base_mm"],
        margin_mm=values["margin_mm"],
        baffle_mm=values["baffle_mm"],
        no_lens_skin_mm=values["no_lens_skin_mm"],
        max_strip_height_mm=values["max_strip_height_mm"],
        source=source,
        surface_smoothing_mm=values.get("surface_smoothing_mm", values["voxel_xy_mm"]),
        surface_roughness_rms_mm=values.get("surface_roughness_rms_mm", 0.0),
        layer_time_s=values.get("layer_time_s"),
        colour=None if "colour" not in data else parse_colour_section(data["colour"], values["layer_mm"], source),
    )


def min_lens_depth_mm(width_mm: float, fov_deg: float, index: float) -> float:
    """A lower bound on a lens's depth (vertex to image surface): where its marginal view, refracted
    into the resin, crosses the axis (paraxial; the designs are 3-4 % deeper)."""
    inside = math.asin(math.sin(math.radians(fov_deg) / 2) / index)
    return width_mm / (2 * math.tan(inside))


def check_lens_fits(width_mm: float, fov_deg: float, index: float, tray_mm, values: dict, prefix: str = "") -> None:
    """Refuse, before any design work, a lens wider than the tray or deeper than its height allows."""
    tray_x, _, tray_z = (float(t) for t in tray_mm)
    depth = min_lens_depth_mm(width_mm, fov_deg, index)
    below = values["base_mm"] + values["black_max_thickness_mm"]
    if width_mm > tray_x:
        raise ProfileError(f"{prefix}a {width_mm:g} mm lens is wider than the {tray_x:g} mm tray")
    if depth + below > tray_z:
        raise ProfileError(
            f"{prefix}a {width_mm:g} mm lens would be at least {depth:.0f} mm deep (field of view {fov_deg:g} deg, "
            f"n = {index:g}), over the tray's {tray_z:g} mm height; the widest that fits is "
            f"{(tray_z - below) * 2 * math.tan(math.asin(math.sin(math.radians(fov_deg) / 2) / index)):.1f} mm"
        )


def load_profile(name_or_path: str | Path = DEFAULT_PROFILE) -> PrintProfile:
    """Read and validate a print profile.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped profile's name (``objet500_connex``) or the path of a ``.toml`` profile.

    Returns
    -------
    PrintProfile
        Every field checked (units, ranges, lens widths in whole pixels, lenses that fit the tray);
        a bad profile raises :class:`ProfileError` naming the file, section and field.
    """
    path = resolve_profile_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"print profile {path}: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"print profile {path}: not valid TOML ({exc})") from None
    return parse_profile(data, str(path))
