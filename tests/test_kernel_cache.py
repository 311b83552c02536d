"""Compiled kernels are never stale: an edit to a kernel that another module's kernel calls recompiles the caller.

numba keys its cache on the caller's own file only; lenticad.kernel_cache keys every package kernel on the
sources they depend on. Checked in a copy of the package, in fresh processes, as a developer would meet it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import lenticad

PACKAGE = Path(lenticad.__file__).resolve().parent

CALLEE = """
import numba


@numba.njit(cache=True)
def callee(x):
    return x + {step}
"""

CALLER = """
import numba

{register}
from .{callee} import callee


@numba.njit(cache=True)
def caller(x):
    return callee(x) * 10
"""


def _copy_package(tmp_path: Path) -> Path:
    dest = tmp_path / "src" / "lenticad"
    shutil.copytree(PACKAGE, dest, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return dest


def _call(tmp_path: Path, module: str) -> int:
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "src"), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = f"from {module} import caller; print(caller(1))"
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    return int(done.stdout.strip())


def _write(pkg: Path, step: int) -> None:
    """The probe pair in the package copy; the control pair in a package of its own beside it (numba's own
    locators, no lenticad imported)."""
    solver, control = pkg / "solver", pkg.parent / "control"
    control.mkdir(exist_ok=True)
    (control / "__init__.py").write_text("")
    for folder in (solver, control):
        (folder / "kernel_callee.py").write_text(CALLEE.format(step=step))
    (solver / "kernel_caller.py").write_text(
        CALLER.format(register="from .. import kernel_cache  # noqa: F401", callee="kernel_callee")
    )
    (control / "kernel_caller.py").write_text(CALLER.format(register="", callee="kernel_callee"))


@pytest.mark.smoke
def test_editing_a_callee_recompiles_its_cached_caller(tmp_path):
    pkg = _copy_package(tmp_path)
    _write(pkg, step=1)
    assert _call(tmp_path, "lenticad.solver.kernel_caller") == 20
    assert _call(tmp_path, "control.kernel_caller") == 20
    _write(pkg, step=2)  # only the callees change; the callers' files are the same bytes
    assert _call(tmp_path, "lenticad.solver.kernel_caller") == 30
    # the control shows the test can fail: numba's own cache, keyed on the caller's file only, is stale
    assert _call(tmp_path, "control.kernel_caller") == 20


def test_the_hash_follows_kernel_sources_only(tmp_path):
    pkg = _copy_package(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "src"), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = "from lenticad.kernel_cache import sources_hash; print(sources_hash())"

    def current() -> str:
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    first = current()
    with open(pkg / "cli.py", "a") as f:  # the CLI holds no kernel and no kernel imports it
        f.write("\n# an edit\n")
    assert current() == first
    with open(pkg / "layout.py", "a") as f:  # imported by solver/distribution.py at module level
        f.write("\n# an edit\n")
    assert current() != first


def test_package_kernels_are_cached_under_the_hash(tmp_path, monkeypatch):
    from lenticad.kernel_cache import cache_folder, kernel_sources, sources_hash

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    sources = {p.relative_to(PACKAGE).as_posix() for p in kernel_sources()}
    assert {"solver/errors.py", "solver/distribution.py", "cad/sweep.py", "fabricate/gray.py"} <= sources
    assert "cli.py" not in sources
    folder = cache_folder(PACKAGE / "solver" / "errors.py")
    assert folder is not None and folder.name == f"lenticad-{sources_hash()}"


@pytest.mark.parametrize("outside", [__file__])
def test_functions_outside_the_package_keep_numbas_locators(outside):
    from lenticad.kernel_cache import LOCATORS

    assert all(
        cls.from_function(test_functions_outside_the_package_keep_numbas_locators, outside) is None for cls in LOCATORS
    )
