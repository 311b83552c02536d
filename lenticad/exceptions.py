"""Errors a user can cause. The CLI prints their message on one line and exits with code 2.

Library messages name the API's parameters, never CLI flags. A parameter is written between backticks:
`width_mm`, an option object's field as `rotation.step_deg`, a value to pass as `jobs=1` or `crossing=False`.
The CLI shows each as its flag (--width-mm, --jobs 1, --no-crossing) through :func:`with_flags`; an API caller
reads the names it passes.
"""

from __future__ import annotations

import re

#: A parameter named in a library message: `name`, `object.field` or `name=value`, between backticks.
PARAMETER_NAME = re.compile(r"`([a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)?)(?:=([^`\s]+))?`")


def with_flags(message: str, flags: dict[str, tuple[str, str | None]]) -> str:
    """``message`` with every parameter that ``flags`` knows written as its flag; others kept as they are.

    ``flags`` maps a parameter to (its flag, and for an on/off option the flag that turns it off, "" where
    leaving the flag out does, else None): `crossing=False` becomes --no-crossing, `jobs=1` --jobs 1.
    """

    def flag(m: re.Match) -> str:
        name, value = m.group(1), m.group(2)
        if name not in flags:
            return m.group(0)
        on, off = flags[name]
        if value is None:
            return on
        if off is not None and value in ("True", "False"):
            return on if value == "True" else (off or f"no {on}")
        return f"{on} {value}"

    return PARAMETER_NAME.sub(flag, message)


class LenticadError(Exception):
    """Base class of every error caused by user input (files, parameters, impossible prints)."""


class LightFieldError(LenticadError):
    """A light field could not be read or is not valid."""


class ProfileError(LenticadError):
    """A print profile is missing, unreadable, or has an invalid field."""


class LayoutError(LenticadError):
    """A layout file is missing, unreadable, of an unknown schema, or inconsistent."""


class ParameterError(LenticadError):
    """A parameter (CLI option or API argument) is out of its valid range; the message names it in backticks."""
