"""Ctrl-C that is never lost.

Python raises :class:`KeyboardInterrupt` wherever the main thread happens to be when SIGINT arrives. If
that is a weakref callback, a ``__del__`` or a library's cleanup hook, the interpreter prints "Exception
ignored" and carries on, and a run the user interrupted would then publish its output and exit 0. The
handler installed here also records the interrupt, and :func:`raise_if_interrupted` (called before
anything is published, and by the CLI before it returns) turns a swallowed one back into an interrupt.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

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


@contextlib.contextmanager
def recording_interrupts() -> Iterator[None]:
    """Record SIGINT for the duration (main thread only; an ignored SIGINT stays ignored)."""
    global _pending
    _pending = False
    installed = False
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
        # ignored, or someone else's handler: leave it alone
        installed = previous is signal.default_int_handler
    if installed:
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        if installed:
            signal.signal(signal.SIGINT, previous)
        _pending = False  # recorded for this call only: code run later (outside the CLI) starts clean
