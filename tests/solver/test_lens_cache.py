"""The lens designs' cache: written atomically, read back equal, a damaged entry designed again, the memo first."""

from __future__ import annotations

import pytest

from lenticad.solver import lens_cache
from lenticad.solver.lens_types import DesignSpec


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "lenses"))
    monkeypatch.setattr(lens_cache, "_MEMO", {})
    return tmp_path / "lenses"


def _design(spec):
    from lenticad.solver.lenses import design_lens

    return design_lens(spec, 1.0, use_cache=False)


def test_a_stored_design_is_read_back_equal_from_disk_and_memo(empty_cache):
    spec = DesignSpec(20.0, 1.5, 4, "spherical", "planar")
    assert lens_cache.cached_design(spec) is None and not lens_cache.is_cached(spec)
    design = _design(spec)
    lens_cache.store_design(spec, design, on_disk=True)
    assert lens_cache.cache_path(spec).is_file() and not list(empty_cache.glob("*.tmp"))
    assert lens_cache.cached_design(spec) is design  # the memo first
    lens_cache._MEMO.clear()
    assert lens_cache.cached_design(spec) == design  # then the disk, equal field by field
    assert lens_cache.is_cached(spec)
    assert lens_cache.clear_cache() == 1 and lens_cache.cached_design(spec) is None


def test_a_damaged_entry_is_no_design_and_memo_only_writes_nothing(empty_cache):
    spec = DesignSpec(20.0, 1.5, 4, "spherical", "planar")
    path = lens_cache.cache_path(spec)
    path.parent.mkdir(parents=True)
    path.write_text('{"spec": {"fov_deg": 20')
    assert lens_cache.cached_design(spec) is None
    path.unlink()
    lens_cache.store_design(spec, _design(spec), on_disk=False)
    assert not path.exists() and lens_cache.cached_design(spec) is not None


def test_the_cache_folder_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "x"))
    assert lens_cache.cache_dir() == tmp_path / "x"
    monkeypatch.delenv("LENTICAD_CACHE_DIR")
    assert lens_cache.cache_dir().name == "lenses"
