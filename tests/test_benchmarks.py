"""The accuracy-against-time benchmark runs (its --quick form) and reports against converged references."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

#: each runs a benchmark script in a subprocess
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent


def test_accuracy_vs_time_quick(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "accuracy_vs_time.py"), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        encoding="utf-8",
        errors="replace",
        timeout=600,
        env={**os.environ, "LC_ALL": "C"},  # the text is UTF-8 whatever the locale
    )
    assert done.returncode == 0, done.stderr[-3000:]
    md = (tmp_path / "accuracy_vs_time.md").read_text(encoding="utf-8")
    rows = [line for line in md.splitlines() if line.startswith("| ") and not line.startswith("| stage")]
    stages = {line.split("|")[1].strip() for line in rows}
    assert stages == {"simulation", "trace", "lens design", "CAD", "solver"}
    assert sum(line.rstrip().endswith("| yes |") for line in rows) == 5  # one default per stage
    for stage in ("simulation", "trace", "lens", "CAD", "solver"):
        assert re.search(rf"- {stage} reference: ", md), stage  # each against its own converged reference
    sim = {
        line.split("|")[2].strip(): float(line.split("|")[3].split()[0]) for line in rows if "| simulation |" in line
    }
    # more rays get closer to the converged simulation, and skipping every effect is far from it
    assert sim["4 rays/pixel, 481 angles"] < sim["16 rays/pixel, 481 angles"]
    assert sim["pinhole (no effects)"] < sim["4 rays/pixel, 481 angles"]
    trace = {line.split("|")[2].strip(): float(line.split("|")[3].split()[0]) for line in rows if "| trace |" in line}
    assert trace["2 rays/pixel, exact arcs"] < trace["16 rays/pixel, exact arcs"]  # the trace converges in rays
    assert (tmp_path / "accuracy_vs_time.png").stat().st_size > 10_000


def test_pinhole_breakdown_runs_and_accounts_for_every_kernel():
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "pinhole_breakdown.py"), "--rows", "4", "--reps", "1"],
        capture_output=True,
        encoding="utf-8",
        errors="replace",
        timeout=600,
        env={**os.environ, "LC_ALL": "C"},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    cumulative = [float(m) for m in re.findall(r"^\| [+a-z][^|]* \| ([0-9.]+) \| [0-9.-]+ \|$", done.stdout, re.M)]
    assert len(cumulative) == 3 and all(v > 0 for v in cumulative)  # centre and energy, table, pixels
    assert "Gflop/s" in done.stdout and "whole solve (`distribute`), 1 thread" in done.stdout
