"""pipeline: the stages composed: the print's sampling, the solve told through its stages, the other model's
scores, and a print too large for memory refused before anything is built."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import SAMPLES

from lenticad import load_lightfield, load_profile
from lenticad.exceptions import ParameterError
from lenticad.pipeline import check_print_size, optimize, other_model_errors, prepare


def test_prepare_samples_the_print_at_the_profiles_pitch():
    lf, profile = load_lightfield(SAMPLES / "layered_planes"), load_profile()
    problem = prepare(lf, profile, widths=[1, 2, 5], width_mm=20.0, height_mm=5.0)
    U, rows, n, C = problem.grid.shape
    assert n == round(20.0 / profile.pixel_pitch_mm) and rows == round(5.0 / profile.scanline_height_mm)
    assert U == min(5, lf.views.shape[0]) and C == 3 and tuple(problem.widths) == (1, 2, 5)


def test_the_solve_says_each_stage_and_records_the_other_models_scores():
    lf, profile = load_lightfield(SAMPLES / "layered_planes"), load_profile()
    stages = []
    layout, grid = optimize(
        lf, profile, width_mm=15.0, height_mm=3.0, on_stage=lambda name, total: stages.append(name) or None
    )
    assert layout.error_model == "optics" and any("solving scanlines" in s for s in stages)
    other = other_model_errors(layout, grid, profile)
    adaptive, regular = other["pinhole"]
    assert np.isfinite(adaptive) and set(regular) == set(layout.regular_error)


def test_a_print_too_large_for_memory_is_refused_up_front():
    profile = load_profile()
    with pytest.raises(ParameterError, match="needs about"):
        check_print_size(10**6, 10**5, profile.candidate_widths_px, profile, 25, 3)
