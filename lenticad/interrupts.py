"""Ctrl-C that is never lost.

Python raises :class:`KeyboardInterrupt` wherever the main thread happens to be when SIGINT arrives. If
that is a weakref callback, a ``__del__`` or a library's cleanup hook, the interpreter prints "Exception
ignored" and carries on, and a run the user interrupted would then publish its output and exit 0. The
handler installed here also records the interrupt, and :func:`raise_if_interrupted` (called before
anything is published, and by the CLI before it returns) turns a swallowed one back into an interrupt.

A swallowed interrupt can also leave the library it landed in half-done, so that the library fails later
with an error of its own: numba, interrupted inside LLVM's object-cache callback, goes on to raise
``RuntimeError: no compiled object yet``. Inside :func:`recording_interrupts` any exception raised after
an interrupt is therefore reported as the interrupt (chained to it), and the "Exception ignored"
traceback Python would print for the swallowed :class:`KeyboardInterrupt` is not printed.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

_pending = False


def _on_sigint(signum: int, frame: object) -> None:
    """Record the interrupt, then raise it as Python's own handler does."""
    global _pending
    _pending = True
    raise KeyboardInterrupt


def interrupted() -> bool:
    """Whether SIGINT arrived inside the current :func:`recording_interrupts`."""
    return _pending


def raise_if_interrupted() -> None:
    """Raise :class:`KeyboardInterrupt` when an interrupt arrived, even one a callback swallowed."""
    if _pending:
        raise KeyboardInterrupt


def _quiet_unraisable(previous: Callable[[Any], object]) -> Callable[[Any], None]:
    """An unraisable hook that drops a recorded :class:`KeyboardInterrupt` and passes the rest on."""

    def hook(unraisable: Any) -> None:
        if _pending and isinstance(unraisable.exc_value, KeyboardInterrupt):
            return  # recorded: it is raised again where it can be, so its traceback is noise
        previous(unraisable)

    return hook


@contextlib.contextmanager
def recording_interrupts() -> Iterator[None]:
    """Record SIGINT for the duration (main thread only; an ignored SIGINT stays ignored).

    Raises
    ------
    KeyboardInterrupt
        In place of any exception raised in the block after SIGINT arrived (the original is its cause).
    """
    global _pending
    _pending = False
    installed = False
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
        # ignored, or someone else's handler: leave it alone
        installed = previous is signal.default_int_handler
    previous_hook = sys.unraisablehook
    if installed:
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _quiet_unraisable(previous_hook)
    try:
        yield
    except Exception as exc:  # KeyboardInterrupt is not an Exception: it passes through as it is
        if _pending:  # the interrupt broke the code it landed in, which failed later: it is still Ctrl-C
            raise KeyboardInterrupt from exc
        raise
    finally:
        if installed:
            signal.signal(signal.SIGINT, previous)
            sys.unraisablehook = previous_hook
        _pending = False  # recorded for this call only: code run later (outside the CLI) starts clean
