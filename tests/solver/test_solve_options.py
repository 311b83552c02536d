"""SolveOptions: validated where made, naming the field; the keyword form of optimize builds the same object."""

from __future__ import annotations

import pytest

from lenticad.exceptions import ParameterError
from lenticad.solver.options import SolveOptions, solve_options


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"weight": 1.5}, "`weight`"),
        ({"weight": -0.1}, "`weight`"),
        ({"error_model": "box"}, "`error_model`"),
        ({"error_model": "pinhole", "viewer_distance_mm": 600.0}, "`viewer_distance_mm`"),
        ({"error_model": "pinhole", "viewing_zone_mm": (400.0, 900.0)}, "`viewer_distance_mm`"),
        ({"regular_px": 0}, "`regular_px`"),
        ({"regular_px": 2.5}, "`regular_px`"),
        ({"regular_px": "five"}, "`regular_px`"),
    ],
)
def test_a_bad_option_is_refused_where_it_is_made_naming_its_field(fields, named):
    with pytest.raises(ParameterError, match=named):
        SolveOptions(**fields)


def test_values_read_back_normalised():
    options = SolveOptions(widths=[5, 2], weight=1, regular_px=5.0)
    assert options.widths == (5, 2) and options.weight == 1.0 and isinstance(options.weight, float)
    assert options.regular_px == 5 and isinstance(options.regular_px, int)
    assert options.optics and not SolveOptions(error_model="pinhole").optics


def test_keywords_apply_and_an_unknown_one_is_refused():
    base = SolveOptions(weight=0.5)
    assert solve_options(base, {"window": 1}) == SolveOptions(weight=0.5, window=1)
    assert solve_options(base, {}) is base
    assert solve_options(None, {"crossing": False}) == SolveOptions(crossing=False)
    with pytest.raises(ParameterError, match="unknown option.*viewer_distance"):
        solve_options(None, {"viewer_distance": 600})


def test_optimize_refuses_an_unknown_keyword_before_any_work():
    from lenticad.pipeline import optimize

    with pytest.raises(ParameterError, match="unknown option"):
        optimize(None, None, windows=2)  # type: ignore[arg-type]


@pytest.mark.parametrize("window", [-1, 1.5, "two"])
def test_the_window_is_checked_once_for_every_entry_point(window):
    # one check (distribution.check_window) behind SolveOptions (optimize, optimize_streaming, the CLI) and
    # DistributeOptions (distribute): the same message, naming the field
    from lenticad.solver.distribution import DistributeOptions, check_window
    from lenticad.solver.options import SolveOptions

    for make in (check_window, lambda w: SolveOptions(window=w), lambda w: DistributeOptions(window=w)):
        with pytest.raises(ParameterError, match=r"^`window`: expected a whole number >= 0"):
            make(window)
    assert SolveOptions(window=2.0).window == 2 and isinstance(SolveOptions(window=2.0).window, int)
