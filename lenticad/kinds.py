"""The names of every choice the library and the CLI share, one enum each.

Each member is a ``StrEnum``: it equals (and hashes, prints and serialises as) its string, so the library
compares and records plain strings and the CLI declares its options with these very classes (``--model``
takes a :class:`LensModel`). Pure Python: the CLI imports it before any numeric library.
"""

from __future__ import annotations

import enum


class ResamplingFilter(enum.StrEnum):
    """How a light field is resampled to the print's sampling (``filter``, ``--filter``)."""

    cubic = "cubic"
    linear = "linear"
    box = "box"
    lanczos3 = "lanczos3"


class LensModel(enum.StrEnum):
    """The lens surface designed for each width (``model``, ``--model``)."""

    spherical = "spherical"
    aspheric = "aspheric"


class ImageSurfaceKind(enum.StrEnum):
    """The shape the pixels of a lens sit on (``image_surface``, ``--image-surface``)."""

    planar = "planar"
    patches = "patches"
    facets = "facets"
    curve = "curve"


class GrayMethod(enum.StrEnum):
    """Colour to the print's gray (``gray``, ``--gray``)."""

    color2gray = "color2gray"
    luminance = "luminance"
    value = "value"


class ErrorModel(enum.StrEnum):
    """What the solve minimises (``error_model``, ``--error-model``)."""

    optics = "optics"
    pinhole = "pinhole"


class StepWriter(enum.StrEnum):
    """Who writes the STEP files (``step_writer``, ``--step-writer``)."""

    lenticad = "lenticad"
    occt = "occt"


class BacklightFit(enum.StrEnum):
    """How the colour backlight's colours are chosen (``backlight_fit``, ``--backlight``)."""

    traced = "traced"  # fitted through the print as built, for the viewers the layout was solved for
    per_lens = "per-lens"  # the paper's: each lens's mean colour


def names(kind: type[enum.StrEnum]) -> tuple[str, ...]:
    """The plain strings of an enum's members, in declaration order."""
    return tuple(member.value for member in kind)
