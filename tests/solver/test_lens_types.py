"""solver/lens_types: a design spec names its bad field; designs scale exactly and mirror."""

from __future__ import annotations

import numpy as np
import pytest

from lenticad.exceptions import ParameterError
from lenticad.solver.lens_types import DesignSpec
from lenticad.solver.lenses import design_lens


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"fov_deg": 0.0}, "field of view"),
        ({"index": 1.0}, "refractive index"),
        ({"views": 0}, "views"),
        ({"model": "parabolic"}, "model"),
    ],
)
def test_a_bad_spec_names_its_field(kwargs, message):
    base = {"fov_deg": 30.0, "index": 1.47, "views": 5, "model": "aspheric"}
    with pytest.raises(ParameterError, match=message):
        DesignSpec(**{**base, **kwargs}).validate()


def test_the_key_follows_every_field():
    a = DesignSpec(30.0, 1.47, 5, "aspheric")
    assert a.key() == DesignSpec(30.0, 1.47, 5, "aspheric").key()
    assert a.key() != DesignSpec(30.0, 1.47, 6, "aspheric").key()
    assert a.key() != DesignSpec(30.0, 1.47, 5, "spherical").key()


def test_designs_scale_exactly_and_mirror_back():
    d = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric"), 2.5)
    big = d.scaled(5.0)
    x = np.linspace(-1.0, 1.0, 11)
    np.testing.assert_allclose(big.surface.sag(2 * x), 2 * d.surface.sag(x), rtol=1e-12, atol=1e-15)
    assert big.image.params[0] == pytest.approx(2 * d.image.params[0], rel=1e-12)
    assert big.per_view_rms_px == d.per_view_rms_px
    assert d.mirrored().mirrored() == d
