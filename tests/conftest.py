"""Shared fixtures. Tests that read ../shared skip with a message when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import SHARED_LIGHTFIELDS


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED_LIGHTFIELDS.is_dir():
        pytest.skip(
            f"../shared/lightfields not found at {SHARED_LIGHTFIELDS}: real-data tests need the project's shared folder"
        )
    return SHARED_LIGHTFIELDS
