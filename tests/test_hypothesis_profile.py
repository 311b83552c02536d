"""The README's promise: the test command draws the same property-based examples on every run."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings


def test_hypothesis_draws_are_deterministic_unless_asked_to_explore():
    if os.environ.get("HYPOTHESIS_PROFILE", "deterministic") != "deterministic":
        pytest.skip(f"HYPOTHESIS_PROFILE={os.environ['HYPOTHESIS_PROFILE']}: exploring on purpose")
    assert settings.default.derandomize is True
    assert settings.default.database is None  # nothing carried over from an earlier run either
