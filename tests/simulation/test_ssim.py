"""Our SSIM against scikit-image's, the reference implementation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lenticad.simulation.simulator import ssim

skimage_metrics = pytest.importorskip("skimage.metrics", reason="scikit-image (a test dependency) is not installed")


def reference(a, b):
    return skimage_metrics.structural_similarity(
        a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0, channel_axis=-1
    )


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    h=st.integers(12, 40),
    w=st.integers(12, 40),
    c=st.sampled_from([1, 3]),
    noise=st.floats(0.0, 0.5),
)
def test_ssim_matches_skimage(seed, h, w, c, noise):
    rng = np.random.default_rng(seed)
    a = rng.random((h, w, c))
    b = np.clip(a + noise * rng.standard_normal(a.shape), 0, 1)
    assert ssim(a, b) == pytest.approx(reference(a, b), abs=1e-9)


def test_ssim_of_identical_images_is_one_and_float32_is_computed_in_float64():
    a = np.random.default_rng(1).random((20, 30, 3)).astype(np.float32)
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    b = np.clip(a + 0.05, 0, 1).astype(np.float32)
    assert ssim(a, b) == pytest.approx(reference(a.astype(np.float64), b.astype(np.float64)), abs=1e-9)
