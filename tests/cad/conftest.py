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


#: A small colour print: two scanlines of lenses up to 5 pixels and bare pixels, every pixel a random colour
COLOUR_ROWS = [[1, 4, 4, 2, 5, 1, 1, 3, 5, 2, 3, 1], [5, 2, 5, 3, 1, 1, 4, 2, 4, 3, 1, 1]]


@pytest.fixture(scope="session")
def colour_print(tmp_path_factory):
    """(layout, manifest, folder) of the small colour print exported with the polyjet_colour profile (no STEP)."""
    from lenticad.cad.export import export_print

    out = tmp_path_factory.mktemp("colour_print")
    layout = make_layout(COLOUR_ROWS, seed=1)
    manifest = export_print(layout, load_profile("polyjet_colour"), out, jobs=1, step=False)
    return layout, manifest, out
