"""The export estimates its meshes before building them (issue 24): a tolerance no printer resolves, or meshes
that would not fit in memory, are refused in one line before any work; the estimate follows the real size."""

from __future__ import annotations

import time

import pytest
from helpers import make_layout

from lenticad import load_profile
from lenticad.cad.export import export_print, prepare
from lenticad.cad.mesh import estimate_triangles
from lenticad.cli import main
from lenticad.exceptions import ParameterError
from lenticad.layout import save_layout


@pytest.fixture(scope="module")
def layout():
    return make_layout([[2, 5, 2, 1, 10], [5, 5, 10], [2, 2, 2, 2, 2, 10]], seed=5)


@pytest.mark.parametrize("tol", [1e-3, 1e-5])
def test_the_estimate_follows_the_meshes_built(tmp_path, layout, tol):
    profile = load_profile()
    fab = prepare(layout, profile, gray="luminance")
    est = estimate_triangles(fab.geometry, fab.strips[0], tol)
    m = export_print(layout, profile, tmp_path, tolerance_mm=tol, jobs=1, step=False, gray="luminance")
    strip = m["strips"][0]
    stl_print = strip["files"]["stl_print"]["bytes"]
    actual = sum(v["triangles"] for v in strip["materials"].values()) + (stl_print - 84) // 50  # binary STL
    assert 1 / 3 <= est / actual <= 3, (est, actual)


def test_a_tolerance_no_printer_resolves_is_refused_at_once(tmp_path, layout, capsys):
    save_layout(layout, tmp_path / "l")
    for tol, words in (("1e-12", "finer than any printer resolves"), ("1e-9", "finer than any printer resolves")):
        t0 = time.perf_counter()
        code = main(["export", str(tmp_path / "l" / "layout.json"), "--tolerance-mm", tol, "-o", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
        assert time.perf_counter() - t0 < 10 and not (tmp_path / "o").exists()


def test_meshes_that_would_not_fit_are_refused_before_any_is_built(tmp_path, layout):
    profile = load_profile()
    with pytest.raises(ParameterError, match=r"million triangles per strip .* more than `memory_gb` 0.001"):
        export_print(layout, profile, tmp_path / "o", tolerance_mm=1e-5, jobs=1, step=False, memory_gb=0.001)
    assert not (tmp_path / "o").exists()


def test_export_memory_gb_bounds_the_meshes_from_the_command_line(tmp_path, layout, capsys):
    save_layout(layout, tmp_path / "l")
    argv = ["export", str(tmp_path / "l" / "layout.json"), "--tolerance-mm", "1e-5", "--memory-gb", "0.001"]
    code = main([*argv, "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "more than --memory-gb 0.001" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
