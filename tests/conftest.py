"""Shared fixtures. Tests that read ../shared skip with a message when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from helpers import SHARED_LIGHTFIELDS
from hypothesis import settings

# The test command is deterministic: hypothesis draws the same examples on every run and machine, so a pass
# or a failure reproduces. HYPOTHESIS_PROFILE=explore draws fresh random examples (to hunt for new cases).
settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED_LIGHTFIELDS.is_dir():
        pytest.skip(
            f"../shared/lightfields not found at {SHARED_LIGHTFIELDS}: real-data tests need the project's shared folder"
        )
    return SHARED_LIGHTFIELDS


CAD_TESTS = Path(__file__).resolve().parent / "cad"


def pytest_collection_modifyitems(config, items):
    """Every test under tests/cad is marked ``cad`` (B-rep, meshes, STEP/3MF/STL, their independent readers)."""
    for item in items:
        if CAD_TESTS in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.cad)


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test (pytest's, or CI's inherited "ignore", put back after)."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
