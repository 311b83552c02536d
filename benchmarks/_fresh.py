"""Run a benchmark as a new user's machine would: a fresh clone of this repository's HEAD, with empty numba
and lens-design caches, so that nothing a warm tree holds (compiled kernels, cached lens designs) can hide
a cost. ``--fresh`` on a benchmark re-runs it that way; its results then say "fresh clone".
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FRESH_ENV = "LENTICAD_BENCH_FRESH"


def cache_state() -> str:
    """How the caches were when this process started, for a results section."""
    if os.environ.get(FRESH_ENV):
        return (
            "Cache state: a fresh clone of HEAD with empty numba and lens-design caches "
            f"(`--fresh`, commit {os.environ[FRESH_ENV]})."
        )
    return "Cache state: this working tree, its numba and lens-design caches as they were (warm unless emptied)."


def rerun_fresh(script: Path, args: list[str]) -> int:
    """Clone HEAD into a temporary folder and run ``script`` (its path relative to the repository) there with
    ``args``, empty ``NUMBA_CACHE_DIR`` and ``LENTICAD_CACHE_DIR``; the clone's RESULTS.md section is copied
    back. Returns the exit code."""
    rel = Path(script).resolve().relative_to(REPO)
    work = Path(tempfile.mkdtemp(prefix="lenticad-fresh-"))
    try:
        clone = work / "lenticad"
        subprocess.run(["git", "clone", "--quiet", str(REPO), str(clone)], check=True)
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=clone, check=True, capture_output=True, text=True
        ).stdout.strip()
        shutil.copy2(REPO / "benchmarks" / "RESULTS.md", clone / "benchmarks" / "RESULTS.md")
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": str(work / "numba"),
            "LENTICAD_CACHE_DIR": str(work / "lenses"),
            "PYTHONPATH": str(clone),
            FRESH_ENV: head,
        }
        mesh_check = REPO.parent / "shared" / "tools" / "mesh_check.py"  # the clone has no ../shared beside it
        if mesh_check.exists():
            env["LENTICAD_MESH_CHECK"] = str(mesh_check)
        code = subprocess.run([sys.executable, str(clone / rel), *args], cwd=clone, env=env).returncode
        shutil.copy2(clone / "benchmarks" / "RESULTS.md", REPO / "benchmarks" / "RESULTS.md")
        return code
    finally:
        shutil.rmtree(work, ignore_errors=True)
