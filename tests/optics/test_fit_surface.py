"""Calibrating the printed-surface model: the lens strip's guide and fitting a measured lens profile."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lenticad import load_profile
from lenticad.cli import main
from lenticad.optics.printed import PrintedSurfaceModel, fit_surface_smoothing, printed_sag_mm
from lenticad.solver.lenses import DesignSpec, design_lens


def _trace(smoothing_mm, width_mm=5.0, noise_mm=0.5e-3, offset_mm=0.0123, seed=0):
    prof = load_profile()
    d = design_lens(DesignSpec(prof.fov_deg, prof.clear_refractive_index, int(width_mm / 0.5)), width_mm)
    x = np.linspace(-0.95 * d.half_width_mm, 0.95 * d.half_width_mm, 801)
    z = printed_sag_mm(
        d.surface, d.half_width_mm, PrintedSurfaceModel(prof.layer_mm, prof.voxel_xy_mm, smoothing_mm), x
    )
    z = z + offset_mm + noise_mm * np.random.default_rng(seed).standard_normal(x.size)
    return d, x, z


@pytest.mark.parametrize("truth", [0.0, 0.02, 0.06])
def test_the_fit_recovers_the_levelling_length_of_a_synthetic_trace(truth):
    prof = load_profile()
    d, x, z = _trace(truth)
    s, rms, rms_design = fit_surface_smoothing(x, z, d.surface, d.half_width_mm, prof.layer_mm, prof.voxel_xy_mm)
    assert s == pytest.approx(truth, abs=0.004)
    assert rms < 0.7e-3  # down to the measurement noise (0.5 um), offset removed
    assert rms < rms_design  # the model explains the layers better than the design


def test_fit_surface_command_and_its_refusals(tmp_path, capsys):
    d, x, z = _trace(0.03)
    trace = tmp_path / "trace.csv"
    trace.write_text("x_mm,sag_mm\n" + "\n".join(f"{a:.6f},{b:.6f}" for a, b in zip(x, z, strict=True)) + "\n")
    assert main(["fit-surface", str(trace), "--lens-width-mm", "5"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "surface_smoothing_mm =" in ln)
    assert float(line.split("=")[1]) == pytest.approx(0.03, abs=0.004)
    assert "profile's [printer] section" in line  # printed as text, not read as Rich markup
    assert main(["fit-surface", str(trace), "--lens-width-mm", "5.25"]) == 2
    assert "not a lens width" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n4,5,6\n")
    assert main(["fit-surface", str(bad), "--lens-width-mm", "5"]) == 2
    assert "two columns" in capsys.readouterr().err
    wide = tmp_path / "wide.csv"
    wide.write_text("\n".join(f"{a * 3:.6f},{b:.6f}" for a, b in zip(x, z, strict=True)) + "\n")
    assert main(["fit-surface", str(wide), "--lens-width-mm", "5"]) == 2
    assert "beyond the lens" in capsys.readouterr().err
    one = tmp_path / "one.csv"  # one x only: nothing to fit, and no recommendation
    one.write_text("\n".join(f"0.1,{b:.6f}" for b in z[:20]) + "\n")
    assert main(["fit-surface", str(one), "--lens-width-mm", "5"]) == 2
    res = capsys.readouterr()
    assert "distinct x" in res.err and "surface_smoothing_mm =" not in res.out
    # a trace smoother than the design itself (the designed sag, filtered): the search limit is not a fit
    smooth = tmp_path / "smooth.csv"
    zs = d.surface.sag(x) + 0.0123
    smooth.write_text("\n".join(f"{a:.6f},{b:.6f}" for a, b in zip(x, zs, strict=True)) + "\n")
    assert main(["fit-surface", str(smooth), "--lens-width-mm", "5"]) == 2
    res = capsys.readouterr()
    assert "search limit" in res.err and "surface_smoothing_mm =" not in res.out


def test_calibrate_writes_the_lens_strip_guide(tmp_path, capsys):
    out = tmp_path / "cal"
    assert main(["calibrate", "-o", str(out), "--steps", "3"]) == 0
    guide = json.loads((out / "calibration.json").read_text())
    prof = load_profile()
    strip = [r for r in guide["rows"] if r["what"] == "lens strip"]
    assert sorted(r["lens_width_mm"] for r in strip) == sorted(prof.lens_widths_mm)
    layout = json.loads((out / "layout.json").read_text())
    assert len(guide["rows"]) == layout["sampling"]["rows"]
    lines = (out / "lens_profiles.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["lens_width_mm", "x_mm", "designed_sag_mm"] and len(header) == 7
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    assert set(np.round(data[:, 0], 6)) == set(prof.lens_widths_mm)
    raw = data[:, 3]  # smoothing 0: the raw layer staircase, whole layers (but on its one-node risers)
    whole = np.abs(np.round(raw / prof.layer_mm) * prof.layer_mm - raw) < 1e-6
    assert whole.mean() > 0.8
    assert np.max(np.abs(data[:, 5] - data[:, 2])) < np.max(np.abs(raw - data[:, 2]))  # smoothing levels the steps
