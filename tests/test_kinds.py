"""lenticad.kinds: one set of choices for the library and the CLI."""

from __future__ import annotations

import json

from lenticad import kinds
from lenticad.cli import ErrorModelChoice, FilterChoice, GrayChoice, ImageSurfaceChoice, ModelChoice, StepWriterChoice
from lenticad.fabricate.gray import GRAY_METHODS
from lenticad.lightfield import RESAMPLING_FILTERS
from lenticad.solver.distribution import ERROR_MODELS
from lenticad.solver.lenses import IMAGE_SURFACES, MODELS


def test_the_library_and_the_cli_share_one_set_of_names():
    assert RESAMPLING_FILTERS == kinds.names(kinds.ResamplingFilter) == ("cubic", "linear", "box", "lanczos3")
    assert MODELS == kinds.names(kinds.LensModel) == ("spherical", "aspheric")
    assert IMAGE_SURFACES == kinds.names(kinds.ImageSurfaceKind) == ("planar", "patches", "facets", "curve")
    assert GRAY_METHODS == kinds.names(kinds.GrayMethod) == ("color2gray", "luminance", "value")
    assert set(ERROR_MODELS) == {"optics", "pinhole"} == set(kinds.names(kinds.ErrorModel))
    assert (FilterChoice, ModelChoice, ImageSurfaceChoice, GrayChoice, ErrorModelChoice, StepWriterChoice) == (
        kinds.ResamplingFilter,
        kinds.LensModel,
        kinds.ImageSurfaceKind,
        kinds.GrayMethod,
        kinds.ErrorModel,
        kinds.StepWriter,
    )


def test_a_member_is_its_string():
    # what the CLI passes on is recorded and compared as the plain string the library uses
    member = kinds.LensModel.aspheric
    assert member == "aspheric" and str(member) == "aspheric" and hash(member) == hash("aspheric")
    assert json.dumps({"lens_model": member}) == json.dumps({"lens_model": "aspheric"})
    assert all(isinstance(n, str) and type(n) is str for n in kinds.names(kinds.StepWriter))
