"""The colour model fitted to a measured chart: a known model comes back exactly from its own patches, closely
from noisy ones, and a chart that cannot determine it is refused."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import colour_chart_patches as patches
from helpers import known_colour_model as known_model

from lenticad import load_profile
from lenticad.fabricate.colour_fit import chart_csv, chart_stacks, fit_colour_model

PROFILE = load_profile("polyjet_colour")


def test_a_known_model_comes_back_from_its_own_patches():
    truth = known_model()
    counts, measured = patches(truth)
    assert counts.shape == (70, 5)
    fit = fit_colour_model(counts, measured, PROFILE.colour, PROFILE.layer_mm)
    want = np.array([m.absorption_per_mm for m in truth.halftone_materials])
    np.testing.assert_allclose(fit.absorption_per_mm, want, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fit.base, truth.white_reflectance, rtol=1e-9)
    assert fit.rms_linear < 1e-9 and fit.patches == 70


def test_noisy_measurements_give_a_close_model_and_a_residual_of_their_size():
    counts, measured = patches(known_model(0.8, 0.9))
    noisy = np.clip(measured + np.random.default_rng(1).normal(0, 0.002, measured.shape), 0, 1)
    fit = fit_colour_model(counts, noisy, PROFILE.colour, PROFILE.layer_mm)
    model = fit.base * np.exp(-2 * (PROFILE.colour.colour_layer_mm / 4) * counts @ fit.absorption_per_mm)
    assert np.sqrt(np.mean((model - measured) ** 2)) < 0.002  # nearer the truth than the noise
    assert 0.001 < fit.rms_linear < 0.004


def test_a_chart_that_cannot_tell_the_resins_apart_is_refused():
    counts, measured = patches(known_model())
    only_cyan = counts[:, 1:4].sum(axis=1) == 0  # patches of cyan and white alone
    with pytest.raises(ValueError, match="do not determine"):
        fit_colour_model(counts[only_cyan], measured[only_cyan], PROFILE.colour, PROFILE.layer_mm)


def test_the_chart_csv_lists_every_stack():
    text = chart_csv(PROFILE.colour, PROFILE.layer_mm).splitlines()
    assert text[0] == "patch," + ",".join(f"layers_{m.name}" for m in PROFILE.colour.halftone_materials)
    rows = np.array([[int(v) for v in line.split(",")] for line in text[1:]])
    assert np.array_equal(rows[:, 0], np.arange(70))
    assert np.array_equal(rows[:, 1:], chart_stacks(PROFILE.colour, PROFILE.layer_mm))
