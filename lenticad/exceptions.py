"""Every error class of the package. Errors a user can cause (:class:`LenticadError`): the CLI prints their
message on one line and exits with code 2. Crashes (:class:`InternalError`, and any other exception): one line
asking for a report, the traceback in a log file, exit code 1.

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


class OutputError(LenticadError):
    """The output folder cannot be written (it is a file, lies under a file, or is not writable)."""


class FolderInUseError(LenticadError):
    """Another lenticad command holds the output folder."""


class SceneError(LenticadError):
    """A scene file is unreadable or has an invalid field."""


class LensDesignError(LenticadError):
    """A lens could not be designed (the optimiser failed to improve on its start)."""


class ManufacturingError(LenticadError):
    """A lens breaks a limit of the print profile."""


class InternalError(Exception):
    """Not caused by the input: a crash (worker processes dying, a bug). The CLI asks for a report, exit code 1."""


class WorkerError(InternalError):
    """Worker processes kept dying, or could not start: the tasks could not be finished."""


class WorkerStartError(WorkerError, LenticadError):
    """Worker processes cannot start in this setup (the main module cannot be imported again): the caller's to fix."""
