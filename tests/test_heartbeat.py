"""Progress where stderr is no terminal: a line when a stage starts and one at least every interval, so a
cold start piped into a log never looks hung."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lenticad.heartbeat import Heartbeat, watch_compiles

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def test_a_line_once_a_stage_has_run_a_while_then_one_every_interval():
    lines: list[str] = []
    with Heartbeat(lines.append, interval_s=0.3, delay_s=0.2) as beat:
        beat.stage("quick")  # over before its delay: never said
        time.sleep(0.05)
        tick = beat.stage("solving scanlines", 10)
        tick(3, 10)
        time.sleep(1.5)
    assert lines and all(line.startswith("lenticad: solving scanlines: ") for line in lines), lines
    assert len(lines) >= 3 and all("3 of 10" in line for line in lines)
    count = len(lines)
    time.sleep(0.6)
    assert len(lines) == count  # closed: no more lines


def test_a_stage_that_starts_late_in_the_interval_does_not_add_its_delay_to_the_silence():
    # the cold start's log went 9.7 s without a line: a stage began 7.7 s after the last line and waited its
    # own 2 s delay; the interval counts from the last line of any stage
    stamps: list[float] = []
    t0 = time.monotonic()
    with Heartbeat(lambda line: stamps.append(time.monotonic() - t0), interval_s=1.0, delay_s=2.0) as beat:
        beat.stage("first")
        while not stamps:
            time.sleep(0.01)
        time.sleep(0.9)  # just before the next interval line
        beat.stage("second")
        time.sleep(2.5)
    gaps = np.diff([0.0, *stamps])
    assert len(stamps) >= 3 and gaps[1:].max() < 1.0 + 0.5 + 0.3, stamps  # interval + a look's sleep + slack


def test_compiles_are_counted_with_the_kernel_compiling_now():
    import numba

    @numba.njit
    def twice(x):
        return 2 * x

    with watch_compiles() as count:
        assert count.text() == ""
        twice(np.arange(3))
    assert count.done >= 1 and count.text().startswith(f"{count.done} compiled")


@pytest.mark.slow
def test_a_piped_run_says_what_it_does(tmp_path):
    """``lenticad optimize`` with stderr a pipe: a long stage is named on stderr while it runs."""
    env = {**os.environ, "LENTICAD_CACHE_DIR": str(tmp_path / "lenses")}
    # lenses on patches: their designs do not ship with the package, so they are designed here (~6 s)
    solve = ["optimize", str(SAMPLES / "layered_planes"), "--image-surface", "patches", "--widths-px", "1,5,10"]

    def lenticad(*args):
        return subprocess.run(
            [sys.executable, "-m", "lenticad", *args], capture_output=True, text=True, timeout=600, env=env
        )

    done = lenticad(*solve, "-o", str(tmp_path / "o"))
    assert done.returncode == 0, done.stderr[-2000:]
    # designing lenses into an empty cache takes seconds: said (Rich draws nothing on a pipe)
    assert "lenticad: designing lenses (cached after the first run): " in done.stderr
    quiet = lenticad("-q", *solve, "-o", str(tmp_path / "q"))
    assert quiet.returncode == 0 and "lenticad: " not in quiet.stderr
