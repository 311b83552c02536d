"""A layout's recorded input and profile, as the commands that read a layout find them."""

from __future__ import annotations

from pathlib import Path


def _layout_source(layout, layout_path: Path) -> Path | None:
    """The input ``layout`` was solved from, if it is still found (from here, or beside the layout)."""
    return _find_source(layout.source_reading.get("path", layout.source), layout_path)


def _read_as_solved(layout, source: Path):
    """The light field at ``source`` read as ``layout`` records its solve read it (--reverse, --grid, ...)."""
    from ..lightfield import load_lightfield

    reading = layout.source_reading
    return load_lightfield(
        source,
        linear=layout.values == "linear",
        reverse=bool(reading.get("reverse", False)),
        grid=None if "grid" not in reading else tuple(reading["grid"]),
        grid_row=reading.get("grid_row"),
        scale=reading.get("scale"),
        background=reading.get("background"),
    )


def _find_source(source: str, layout_path: Path) -> Path | None:
    """The layout's recorded input: as recorded (absolute, or relative to here), or relative to the layout's folder."""
    if not source:
        return None
    p = Path(source)
    candidates = [p] if p.is_absolute() else [p, Path(layout_path).resolve().parent / p]
    return next((c for c in candidates if c.exists()), None)


def _profile_for(layout, profile: str | None):
    from ..profiles import PrintProfile, load_profile

    if profile is not None:
        prof = load_profile(profile)
    elif layout.profile:
        prof = PrintProfile.from_dict(layout.profile)
    else:
        prof = load_profile()
    return prof
