"""Progress for a stderr that is no terminal (a pipe, a log file): Rich draws nothing there, so a long step
would look hung. :class:`Heartbeat` writes a line for a stage once it has run ``delay_s`` and then one at
least every ``interval_s`` while it runs (its elapsed time, how far it is, and what numba is compiling now);
a quick stage, and a mistake found before any long work, stay silent.

:func:`watch_compiles` counts numba's compilations in this process (numba's event API), so a cold start says
"compiling kernels, once (then cached): 9 compiled, now solve_rows" instead of nothing.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator


class CompileCount:
    """Kernels numba compiled in this process since :func:`watch_compiles` started, and the one compiling now."""

    def __init__(self) -> None:
        self.done = 0
        self.now: list[str] = []

    def text(self) -> str:
        """ "9 compiled, now solve_rows" (empty before the first compilation)."""
        if not self.done and not self.now:
            return ""
        now = f", now {self.now[-1]}" if self.now else ""
        return f"{self.done} compiled{now}"


@contextlib.contextmanager
def watch_compiles() -> Iterator[CompileCount]:
    """Count numba compilations while the block runs (imports numba: use it where kernels run anyway)."""
    from numba.core import event

    count = CompileCount()

    class _Listener(event.Listener):
        def on_start(self, ev) -> None:
            count.now.append(ev.data["dispatcher"].py_func.__qualname__)

        def on_end(self, ev) -> None:
            if count.now:
                count.now.pop()
            count.done += 1

    with event.install_listener("numba:compile", _Listener()):
        yield count


class Heartbeat:
    """Lines on ``write`` for the current stage: when it has run ``delay_s``, then every ``interval_s`` without
    one, whichever stage wrote the last (so stderr is never silent for longer than ``interval_s`` plus the half
    second the thread sleeps between looks).

    Thread-safe: :meth:`stage` and :meth:`update` may be called from any thread; a daemon thread writes the
    periodic lines until :meth:`close`."""

    def __init__(
        self,
        write: Callable[[str], None],
        interval_s: float = 8.0,
        delay_s: float = 2.0,
        prefix: str = "lenticad: ",
    ):
        self.write = write
        self.interval_s = interval_s
        self.delay_s = delay_s
        self.prefix = prefix
        self.detail: Callable[[], str] | None = None
        self._lock = threading.Lock()
        self._name: str | None = None
        self._done: int | None = None
        self._total: int | None = None
        self._started = self._last = time.monotonic()
        self._said = False  # the current stage has had its first line
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lenticad-heartbeat", daemon=True)
        self._thread.start()

    def stage(self, name: str, total: int | None = None) -> Callable[..., None]:
        """Start stage ``name`` (``total`` steps if known); returns its ``progress(done, total)`` callback."""
        with self._lock:
            self._name, self._done, self._total = name, None, total
            self._started = time.monotonic()
            self._said = False
        return self.update

    def update(self, done: int, total: int | None = None) -> None:
        """The current stage has done ``done`` of ``total`` steps (shown in its next periodic line)."""
        with self._lock:
            self._done = done
            if total is not None:
                self._total = total

    def _line_locked(self) -> str:
        parts = [f"{self._name}: {time.monotonic() - self._started:.0f} s"]
        if self._done is not None:
            parts.append(f"{self._done} of {self._total}" if self._total else f"{self._done} done")
        detail = self.detail() if self.detail is not None else ""
        if detail:
            parts.append(detail)
        return self.prefix + ", ".join(parts)

    def _run(self) -> None:
        while not self._stop.wait(min(0.5, self.interval_s, self.delay_s)):
            with self._lock:
                if self._name is None:
                    continue
                now = time.monotonic()
                # a stage's first line after its delay, and a line whenever the last one (of any stage) is an
                # interval old: a stage that starts just before the interval is up does not add its delay to it
                due = (not self._said and now - self._started >= self.delay_s) or now - self._last >= self.interval_s
                if due:
                    self.write(self._line_locked())
                    self._last, self._said = now, True

    def close(self) -> None:
        """Stop the periodic lines."""
        self._stop.set()
        self._thread.join(timeout=2)

    def __enter__(self) -> Heartbeat:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
