"""The ``lenticad`` app, its consoles, progress display and the flags of its options (library parameter -> flag)."""

from __future__ import annotations

import contextlib
import enum
import json
import sys

import typer
from rich.console import Console
from rich.table import Table

from .. import run_record
from ..exceptions import ParameterError, with_flags
from ..kinds import BacklightFit, ErrorModel, GrayMethod, ImageSurfaceKind, LensModel, ResamplingFilter, StepWriter

app = typer.Typer(
    name="lenticad",
    help="Content-adaptive lenticular prints: optimal lens layouts from a light field.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
    epilog="Exit codes: 0 done; 2 a user error (bad file or option; nothing written); 130 interrupted "
    "(Ctrl-C); 1 an internal error (please report it with the log file it names).",
)


def _version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"lenticad {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    quiet: bool = typer.Option(
        False, "-q", "--quiet", help="No progress or messages on stderr; errors and result tables only."
    ),
    verbose: bool = typer.Option(
        False, "-v", "--verbose", help="Progress bars and messages even when stderr is not a terminal."
    ),
    wait: bool = typer.Option(
        False, "--wait", help="When another lenticad command holds the output folder, wait for it instead of refusing."
    ),
) -> None:
    """Content-adaptive lenticular prints: optimal lens layouts from a light field."""
    run_record.WAIT = wait
    if quiet and verbose:
        raise ParameterError("-q/--quiet and -v/--verbose: give one of them")
    if quiet:
        console.target = Console(stderr=True, quiet=True)
    elif verbose:
        console.target = Console(stderr=True, force_terminal=True, soft_wrap=True)


def _make_console(stderr: bool) -> Console:
    """A terminal gets Rich's layout; a pipe or file gets long lines, never wrapped mid-number."""
    stream = sys.stderr if stderr else sys.stdout
    tty = bool(getattr(stream, "isatty", lambda: False)())
    return Console(stderr=stderr, soft_wrap=not tty, width=None if tty else 200)


class _Console:
    """The running command's console (``main`` makes a fresh one per call; ``-q``/``-v``/``--json`` replace it):
    every module of the CLI holds this one object, which forwards to the current :class:`rich.console.Console`."""

    def __init__(self, stderr: bool) -> None:
        self.target = _make_console(stderr)

    def __getattr__(self, name: str):
        return getattr(self.target, name)

    def __enter__(self):  # ``with console:`` (Rich's buffering) looks these up on the type, past __getattr__
        return self.target.__enter__()

    def __exit__(self, *exc) -> None:
        self.target.__exit__(*exc)


console = _Console(stderr=True)
stdout = _Console(stderr=False)


#: Library parameters whose flag belongs to a command parameter of another name.
FLAG_ALIASES = {"rotation.viewer_distance_mm": "rotate_to_mm", "rotation.step_deg": "rotation_step_deg"}


def parameter_flags(command: str | None = None) -> dict[str, tuple[str, str | None]]:
    """The flags of ``command``'s options by the parameter they set (every command's where None), for
    :func:`~lenticad.exceptions.with_flags`: name -> (flag, the flag that turns an on/off option off, "" where
    leaving it out does, None for a valued option). A library message's `width_mm` is shown as --width-mm."""
    group = typer.main.get_command(app) if isinstance(app, typer.Typer) else None
    known = getattr(group, "commands", {})
    commands = [known[command]] if command in known else list(known.values())
    flags: dict[str, tuple[str, str | None]] = {}
    for cmd in commands:
        for p in cmd.params:
            if p.param_type_name != "option" or p.name in flags:
                continue
            longs = [o for o in p.opts if o.startswith("--")] or list(p.opts)
            off = (p.secondary_opts[0] if p.secondary_opts else "") if p.is_flag else None
            flags[p.name] = (longs[0], off)
    flags.update({alias: flags[name] for alias, name in FLAG_ALIASES.items() if name in flags})
    return flags


#: The command now running (``main`` sets it): library messages are shown with its flags.
COMMAND: str | None = None


def for_user(message) -> str:
    """A library message as the CLI shows it: parameters named by the running command's flags."""
    return with_flags(str(message), parameter_flags(COMMAND))


def _v(x):
    """An option's plain value (choices arrive as enum members)."""
    return x.value if isinstance(x, enum.Enum) else x


# the choices are the library's own enums (lenticad.kinds): one set of names for both
FilterChoice = ResamplingFilter
ModelChoice = LensModel
ImageSurfaceChoice = ImageSurfaceKind
GrayChoice = GrayMethod
StepWriterChoice = StepWriter
BacklightChoice = BacklightFit
ErrorModelChoice = ErrorModel


def _print_psnr(table: dict) -> None:
    solved = table.get("error_model", "pinhole")
    models = [m for m in ("optics", "pinhole") if m in table] or [solved]
    t = Table(title=f"PSNR against the input light field (layout optimised for the {solved} model)")
    t.add_column("lenticular")
    for m in models:
        t.add_column(f"{m} model (dB)", justify="right")
    sections = [table.get(m, table) for m in models]
    t.add_row(table.get("layout", "adaptive"), *(f"{sec['adaptive_db']:.2f}" for sec in sections))
    for w in table["regular_db"]:
        t.add_row(f"regular, {w} px", *(f"{sec['regular_db'][w]:.2f}" for sec in sections))
    stdout.print(t)


@contextlib.contextmanager
def _stages():
    """A Rich progress display on stderr for a command's stages: ``stage(name, total)`` starts one (a
    spinner, or a bar when ``total`` is known) and returns its ``progress(done, total)`` callback. Where
    stderr is no terminal (and not ``-q``), a line per stage and at least one every 8 s instead
    (:class:`~lenticad.heartbeat.Heartbeat`), with the kernels compiled so far while they compile."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with (
        Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
            disable=_piped(),  # the heartbeat's plain lines instead
        ) as bar,
        _heartbeat() as beat,
        contextlib.ExitStack() as compiling,
    ):
        current: list = []

        def stage(name: str, total: int | None = None):
            for t in current:
                bar.update(t, visible=False)
            task = bar.add_task(name, total=total)
            current.append(task)
            if beat is not None:
                beat.detail = None
                if name.startswith("compiling"):
                    from ..heartbeat import watch_compiles

                    beat.detail = compiling.enter_context(watch_compiles()).text
                tick = beat.stage(name, total)

                def progress(done, total=total):
                    bar.update(task, completed=done, total=total)
                    tick(done, total)

                return progress
            return lambda done, total=total: bar.update(task, completed=done, total=total)

        yield stage


def _piped() -> bool:
    """Progress goes to stderr as plain lines (:func:`_heartbeat`): stderr is no terminal, and not ``-q``."""
    return not (console.is_terminal or console.quiet)


@contextlib.contextmanager
def _heartbeat():
    """A :class:`~lenticad.heartbeat.Heartbeat` on stderr where it is no terminal and not quiet, else None."""
    if not _piped():
        yield None
        return
    from ..heartbeat import Heartbeat

    def write(line: str) -> None:  # past Rich: a live display on a non-terminal would add blank lines
        console.file.write(line + "\n")
        console.file.flush()

    with Heartbeat(write) as beat:
        yield beat


def _emit_json(doc: dict) -> None:
    """The --json summary, alone on stdout."""
    sys.stdout.write(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    sys.stdout.flush()


def _json_mode(on: bool) -> None:
    """With --json, stdout carries only the JSON: tables are not printed."""
    if on:
        stdout.target = Console(quiet=True)
