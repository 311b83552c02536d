"""The printed-surface model: staircase at zero smoothing, the designed surface at large smoothing, no slope spikes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad import load_profile
from lenticad.optics.printed import PrintedSurfaceModel, printed_surface
from lenticad.optics.surfaces import EvenAsphere

LAYER, VOXEL = 0.016, 0.042
LENS = EvenAsphere(c=1 / 3.0, k=-0.5, coeffs=(0.001,))  # a 5 mm lens, radius 3 mm at the vertex
R = 2.5


def test_zero_smoothing_is_the_layer_staircase_over_voxel_columns():
    surf = printed_surface(LENS, R, PrintedSurfaceModel(LAYER, VOXEL, 0.0))
    columns = math.ceil(2 * R / VOXEL)
    centres = np.minimum(-R + (np.arange(columns) + 0.5) * VOXEL, R)
    # a quarter of a column either side of its centre: flat, exactly a whole number of layers
    for dx in (-VOXEL / 4, 0.0, VOXEL / 4):
        x = np.clip(centres[:-1] + dx, -R, R)
        z = surf.sag(x)
        expect = np.round(LENS.sag(centres[:-1]) / LAYER) * LAYER
        assert np.allclose(z, expect, atol=1e-12)
    layers = surf.sag(centres) / LAYER
    assert np.allclose(layers, np.round(layers), atol=1e-9)


def test_large_smoothing_converges_to_the_designed_surface():
    x = np.linspace(-0.8 * R, 0.8 * R, 2001)
    errs = []
    for s in (0.0, 0.02, 0.042, 0.1, 0.3, 1.0, 3.0):
        surf = printed_surface(LENS, R, PrintedSurfaceModel(LAYER, VOXEL, s))
        errs.append(float(np.max(np.abs(surf.sag(x) - LENS.sag(x)))))
    assert errs[0] >= LAYER / 2 * 0.9  # the raw staircase is up to half a layer off
    assert all(b <= a + 1e-12 for a, b in zip(errs, errs[1:]))  # monotone
    assert errs[-1] < 0.02 * LAYER


@settings(max_examples=20, deadline=None)
@given(st.floats(0.01, 0.3))
def test_slope_never_spikes(smoothing_mm):
    """A levelled one-layer step has slope at most layer/(s*sqrt(2 pi)) on top of the design's own slope."""
    surf = printed_surface(LENS, R, PrintedSurfaceModel(LAYER, VOXEL, smoothing_mm))
    x = np.linspace(-0.9 * R, 0.9 * R, 4001)
    spike = np.max(np.abs(surf.slope(x) - LENS.slope(x)))
    assert spike <= LAYER / (smoothing_mm * math.sqrt(2 * math.pi)) * 1.6 + 0.05 * VOXEL / smoothing_mm


def test_raw_staircase_has_spikes_the_smoothed_surface_has_not():
    raw = printed_surface(LENS, R, PrintedSurfaceModel(LAYER, VOXEL, 0.0))
    smooth = printed_surface(LENS, R, PrintedSurfaceModel(LAYER, VOXEL, VOXEL))
    x = np.linspace(-0.9 * R, 0.9 * R, 20001)
    assert np.max(np.abs(raw.slope(x))) > 1.0  # risers one node wide
    assert np.max(np.abs(smooth.slope(x) - LENS.slope(x))) < 0.25


def test_roughness_has_the_asked_rms_and_is_deterministic():
    m = PrintedSurfaceModel(LAYER, VOXEL, 0.3, roughness_rms_mm=0.001)
    a, b = printed_surface(LENS, R, m), printed_surface(LENS, R, m)
    assert a == b
    smooth = printed_surface(LENS, R, PrintedSurfaceModel(LAYER, VOXEL, 0.3))
    ripple = np.asarray(a.sags) - np.asarray(smooth.sags)
    assert np.sqrt(np.mean(ripple**2)) == pytest.approx(0.001, rel=1e-6)


@pytest.mark.parametrize("field", ["smoothing_mm", "roughness_rms_mm"])
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf])
def test_bad_model_lengths_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        PrintedSurfaceModel(LAYER, VOXEL, **{field: value})


def test_the_shipped_profile_states_its_levelling_length(tmp_path):
    p = load_profile()
    m = PrintedSurfaceModel.from_profile(p)
    assert m.smoothing_mm == p.surface_smoothing_mm == 0.042 and m.roughness_rms_mm == 0.0
    text = tmp_path / "p.toml"
    from lenticad.profiles import resolve_profile_path

    src = resolve_profile_path("objet500_connex").read_text()
    text.write_text(src.replace("surface_smoothing_mm = 0.042", "surface_smoothing_mm = -1"))
    from lenticad.exceptions import ProfileError

    with pytest.raises(ProfileError, match="surface_smoothing_mm"):
        load_profile(text)
    # a profile without the field (older files) gets the stated default of one voxel
    text.write_text(src.replace("surface_smoothing_mm = 0.042\n", ""))
    assert load_profile(text).surface_smoothing_mm == p.voxel_xy_mm
