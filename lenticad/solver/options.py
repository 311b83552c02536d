"""The solve's options as one object: what :func:`lenticad.optimize` solves for, validated once where it is made.

The CLI builds a :class:`SolveOptions` from its flags; :func:`lenticad.pipeline.optimize` takes it (or the same
fields as keywords). Each field's meaning is in :func:`lenticad.pipeline.optimize`'s docstring.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

from ..exceptions import ParameterError
from ..kinds import ErrorModel


def _whole_width(value, field: str) -> int:
    """``value`` as a whole lens width >= 1 pixel, or a one-line error naming ``field``."""
    try:
        ok = int(value) == value and int(value) >= 1
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ParameterError(f"`{field}`: expected a whole lens width >= 1 pixel, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class SolveOptions:
    """What a solve is for: candidate widths, weighting, print size, error model, lenses and viewer.

    Validated when made: a bad weight, window, error model, viewer or ``regular_px`` raises a one-line
    :class:`~lenticad.exceptions.ParameterError` naming the field. ``weight`` reads back as a float (or None),
    ``regular_px`` as an int (or None).
    """

    widths: tuple[int, ...] | None = None
    weight: float | None = None
    window: int = 0
    width_mm: float | None = None
    height_mm: float | None = None
    filter: str = "cubic"
    error_model: str = "optics"
    model: str = "aspheric"
    image_surface: str = "planar"
    printed_surface: bool = True
    viewer_distance_mm: float | None = None
    viewer_path_mm: tuple[float, float] | None = None
    viewing_zone_mm: tuple[float, float] | None = None
    regular_px: int | None = None
    crossing: bool = True
    check_scene: Any = None  # a Scene (lenticad.simulation.scene) every scanline is checked under, or None
    colour_gamut: bool = False  # map the targets into the profile's colour printer gamut before the solve

    def __post_init__(self) -> None:
        # the solver's own checks, one place each: the weight and error model as distribute checks them, the
        # viewer as the optics model does
        from .distribution import check_error_model, check_weight, check_window
        from .optics_model import check_viewer_model

        if self.widths is not None:
            object.__setattr__(self, "widths", tuple(self.widths))
        object.__setattr__(self, "weight", check_weight(self.weight))
        object.__setattr__(self, "window", check_window(self.window))
        check_error_model(self.error_model, None)
        distance = self.viewer_distance_mm if self.viewing_zone_mm is None else self.viewing_zone_mm
        check_viewer_model(self.error_model, distance, self.viewer_path_mm)
        if self.regular_px is not None:
            object.__setattr__(self, "regular_px", _whole_width(self.regular_px, "regular_px"))

    @property
    def optics(self) -> bool:
        """Whether the solve charges the optics error model (the lenses the export builds, seen by the viewer)."""
        return self.error_model == ErrorModel.optics


_FIELDS = frozenset(f.name for f in fields(SolveOptions))


def solve_options(options: SolveOptions | None, keywords: dict[str, Any]) -> SolveOptions:
    """``options`` (default: :class:`SolveOptions`'s defaults) with ``keywords`` naming its fields applied; an
    unknown keyword is a one-line :class:`ParameterError`."""
    unknown = sorted(set(keywords) - _FIELDS)
    if unknown:
        raise ParameterError(
            f"optimize: unknown option(s) {', '.join(unknown)}; expected fields of SolveOptions "
            f"({', '.join(sorted(_FIELDS))})"
        )
    if options is None:
        return SolveOptions(**keywords)
    return replace(options, **keywords) if keywords else options


def candidate_widths(options: SolveOptions, profile) -> Sequence[int]:
    """The candidate widths a solve uses: the options' or the profile's."""
    return options.widths if options.widths is not None else profile.candidate_widths_px
