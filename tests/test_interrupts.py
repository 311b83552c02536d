"""interrupts: a Ctrl-C that a callback swallowed is still a Ctrl-C; without one, nothing changes."""

from __future__ import annotations

import os
import signal
import time

import pytest

from lenticad.interrupts import interrupted, raise_if_interrupted, recording_interrupts


def _swallowed_interrupt() -> None:
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
    except KeyboardInterrupt:
        pass  # as a library's callback would


def test_an_error_after_a_swallowed_interrupt_is_the_interrupt(python_sigint):
    with pytest.raises(KeyboardInterrupt) as info:
        with recording_interrupts():
            _swallowed_interrupt()
            assert interrupted()
            raise RuntimeError("no compiled object yet")  # what numba raised after such an interrupt
    assert isinstance(info.value.__cause__, RuntimeError)
    assert not interrupted() and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_swallowed_interrupt_is_raised_again_where_asked(python_sigint):
    with recording_interrupts():
        _swallowed_interrupt()
        with pytest.raises(KeyboardInterrupt):
            raise_if_interrupted()


def test_without_an_interrupt_errors_pass_through_unchanged(python_sigint):
    with pytest.raises(ValueError, match="plain"):
        with recording_interrupts():
            raise_if_interrupted()  # nothing pending: no effect
            raise ValueError("plain")
    assert not interrupted()
