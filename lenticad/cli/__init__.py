"""The ``lenticad`` command.

A user's mistake (bad file, bad option) prints one line, ``lenticad: error: ...``, exits with
code 2 and leaves no partial output: every command writes into a temporary folder beside the
output folder and moves the files into place only when it has succeeded.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer

from .. import run_record  # with the CLI itself: a Ctrl-C in main() must not land in an unguarded import
from ..exceptions import LenticadError
from ..interrupts import raise_if_interrupted, recording_interrupts
from . import calibrate, colour, export, lenses, optimize, run, simulate, ui
from .options import parse_path, parse_widths, parse_zone
from .ui import (
    FLAG_ALIASES,
    BacklightChoice,
    ErrorModelChoice,
    FilterChoice,
    GrayChoice,
    ImageSurfaceChoice,
    ModelChoice,
    StepWriterChoice,
    _make_console,
    app,
    console,
    for_user,
    parameter_flags,
    stdout,
)

#: The commands, one module each, in the order ``lenticad --help`` lists them.
COMMANDS = (
    ("optimize", optimize.optimize_cmd),
    ("simulate", simulate.simulate_cmd),
    ("run", run.run_cmd),
    ("lenses", lenses.lenses_cmd),
    ("export", export.export_cmd),
    ("calibrate", calibrate.calibrate_cmd),
    ("fit-surface", lenses.fit_surface_cmd),
    ("fit-colour", colour.fit_colour_cmd),
)
for _name, _command in COMMANDS:
    app.command(_name)(_command)

__all__ = [
    "COMMANDS",
    "FLAG_ALIASES",
    "BacklightChoice",
    "ErrorModelChoice",
    "FilterChoice",
    "GrayChoice",
    "ImageSurfaceChoice",
    "ModelChoice",
    "StepWriterChoice",
    "app",
    "console",
    "crash_log_dir",
    "for_user",
    "main",
    "parameter_flags",
    "parse_path",
    "parse_widths",
    "parse_zone",
    "stdout",
]


def crash_log_dir() -> Path:
    """Where a crash's traceback is written: ``$LENTICAD_LOG_DIR``, else platformdirs' user log folder."""
    import os

    from platformdirs import user_log_dir

    return Path(os.environ.get("LENTICAD_LOG_DIR") or user_log_dir("lenticad", appauthor=False))


def _crash_line(exc: BaseException, args: list[str]) -> str:
    """The one line a crash prints; its traceback (with the command and versions) goes to a log file, or to
    stderr when no log can be written."""
    import os
    import platform
    import traceback

    from .. import __version__

    what = f"{type(exc).__name__}: {exc}"
    text = (
        f"lenticad {__version__}, Python {platform.python_version()}, {platform.platform()}\n"
        f"command: lenticad {' '.join(args)}\n\n" + "".join(traceback.format_exception(exc))
    )
    try:
        folder = crash_log_dir()
        folder.mkdir(parents=True, exist_ok=True)
        log = folder / f"crash-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        log.write_text(text, encoding="utf-8")
    except OSError:
        sys.stderr.write(text)
        return f"lenticad: internal error: {for_user(what)}; please report it with the traceback above"
    return f"lenticad: internal error: {for_user(what)}; please report it with the log {log}"


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning user mistakes into one line and exit code 2."""
    console.target = _make_console(stderr=True)  # -q/-v/--json of an earlier call in this process do not carry over
    stdout.target = _make_console(stderr=False)
    errors = _make_console(stderr=True)  # never quiet
    args = sys.argv[1:] if argv is None else list(argv)
    for i, a in enumerate(args):  # typer would read an empty -o as "." and write into the current folder
        if (a in ("-o", "--out") and i + 1 < len(args) and not args[i + 1].strip()) or a == "--out=":
            errors.print("lenticad: error: -o/--out: expected an output folder, got an empty name", markup=False)
            return 2
    run_record.ARGV = list(args)
    ui.COMMAND = next((a for a in args if not a.startswith("-")), None)  # the root's own options take no value
    try:
        with recording_interrupts():
            rv = app(args=args, prog_name="lenticad", standalone_mode=False)
            raise_if_interrupted()  # one a callback swallowed ("Exception ignored") is still an interrupt
    except KeyboardInterrupt:
        errors.print("lenticad: interrupted", markup=False)
        return 130
    except LenticadError as exc:
        errors.print(f"lenticad: error: {for_user(exc)}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except typer.TyperException as exc:  # usage errors: unknown option, missing argument, bad value
        if type(exc).__name__ == "NoArgsIsHelpError":  # a bare `lenticad`: the help it asks for, no error
            stdout.print(exc.format_message(), markup=False, highlight=False, soft_wrap=True)
            return 0
        errors.print(f"lenticad: error: {exc.format_message()}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except typer.Abort:
        errors.print("lenticad: aborted", markup=False)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except Exception as exc:  # a crash (InternalError, or a bug): not the user's doing
        errors.print(_crash_line(exc, args), markup=False, highlight=False, soft_wrap=True)
        return 1
    finally:
        run_record.release_output_folder()  # the -o locks this command took (main may run again in this process)
        run_record.ARGV = None
        run_record.WAIT = False
    # click returns the exit code instead of raising in this mode (130 after Ctrl-C): keep it
    return rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
