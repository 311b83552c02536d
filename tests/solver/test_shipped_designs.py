"""The lens designs that ship with the package (``lenticad/data/lens_designs``) are the designs this code makes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lenticad.profiles import available_profiles, load_profile
from lenticad.solver import lenses
from lenticad.solver.lenses import SHIPPED_DESIGNS_DIR, LensDesign, design_lens, shipped_path, shipped_specs

SPECS = [(name, spec) for name in available_profiles() for spec in shipped_specs(load_profile(name))]
REGENERATE = "regenerate them: python scripts/ship_lens_designs.py"


def test_every_shipped_profile_lens_ships_and_nothing_else_does():
    wanted = {shipped_path(spec).name for _, spec in SPECS}
    present = {p.name for p in SHIPPED_DESIGNS_DIR.glob("*.json")}
    assert wanted - present == set(), f"designs missing from the package: {sorted(wanted - present)}; {REGENERATE}"
    assert present - wanted == set(), f"shipped designs no profile needs (stale keys): {sorted(present - wanted)}"


@pytest.mark.parametrize(("name", "spec"), SPECS, ids=[f"{n}-{s.views}px" for n, s in SPECS])
def test_a_shipped_design_is_what_the_code_designs_today(name, spec):
    shipped = LensDesign.from_dict(json.loads(shipped_path(spec).read_text()))
    fresh = lenses._design_normalised(spec)
    assert shipped.spec == fresh.spec
    got = np.array([shipped.c, shipped.k, *shipped.coeffs, *shipped.image.params])
    want = np.array([fresh.c, fresh.k, *fresh.coeffs, *fresh.image.params])
    assert np.allclose(got, want, rtol=1e-9, atol=1e-12), f"{name} {spec.views} px differs; {REGENERATE}"
    assert np.allclose(shipped.per_view_rms_px, fresh.per_view_rms_px, rtol=1e-9, atol=1e-12)


def test_a_first_run_reads_the_shipped_designs_instead_of_designing(tmp_path, monkeypatch):
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "empty-cache"))
    monkeypatch.setattr(lenses, "_MEMO", {})

    def no_designing(spec):
        raise AssertionError(f"designed {spec} although its design ships")

    monkeypatch.setattr(lenses, "_design_normalised", no_designing)
    profile = load_profile()
    for spec in shipped_specs(profile):
        d = design_lens(spec, spec.views * profile.pixel_pitch_mm)
        assert d.spec == spec and d.width_mm == pytest.approx(spec.views * profile.pixel_pitch_mm)
    # a spec that does not ship (another image surface) is still designed
    other = shipped_specs(profile)[0]
    other = type(other)(other.fov_deg, other.index, other.views, other.model, "patches")
    with pytest.raises(AssertionError, match="designed"):
        design_lens(other)
