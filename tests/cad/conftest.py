from __future__ import annotations

import pytest
from helpers import make_layout

from lenticad.profiles import load_profile


@pytest.fixture
def profile():
    return load_profile()


@pytest.fixture
def small_layout():
    return make_layout([[1, 1, 5, 2, 10, 1, 2, 1, 1, 1], [2, 2, 1, 10, 5, 1, 1, 1, 1, 1]])
