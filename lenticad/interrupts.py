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
    """Whether SIGINT arrived since :func:`recording_interrupts` began."""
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
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.default_int_handler:  # ignored, or someone else's handler: leave it alone
        yield
        return
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
