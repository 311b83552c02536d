"""Lens design: mirrored pixels, aspheres beat spheres, exact scaling, rotation, cache, limits, hard cases."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lenticad.cli import main
from lenticad.optics import OK
from lenticad.profiles import load_profile
from lenticad.solver import lenses as L
from lenticad.solver.lenses import DesignSpec, ManufacturingError, design_lens, evaluate_design, trace_lens


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "cache"))


def test_mirrored_pixel_order():
    d = design_lens(DesignSpec(30.0, 1.47, 5, "spherical"), 5.0)
    trace = trace_lens(d.surface, d.image, d.half_width_mm, 1.47, np.array([12.0, -12.0]), 21)
    assert np.all(trace.status == OK)
    assert np.mean(trace.x_image[0]) < 0 < np.mean(trace.x_image[1])  # from +theta lands on the -x side
    targets = L.pixel_targets_mm(5.0, 5)
    assert targets[0] > 0 > targets[-1]


def test_aspheric_beats_spherical_off_axis():
    sph = design_lens(DesignSpec(30.0, 1.47, 5, "spherical"), 5.0)
    asp = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric"), 5.0)
    assert asp.rms_px < sph.rms_px
    assert max(asp.per_view_rms_px[0], asp.per_view_rms_px[-1]) < max(sph.per_view_rms_px[0], sph.per_view_rms_px[-1])


@pytest.mark.parametrize("surface", ["patches", "facets", "curve"])
def test_image_surfaces_improve_on_planar(surface):
    planar = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric", "planar"), 5.0)
    shaped = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric", surface), 5.0)
    assert shaped.rms_px < planar.rms_px
    reduction = 1 - shaped.rms_px / planar.rms_px
    assert 0.05 < reduction < 0.6  # the paper: 17.5 % (patches), 20.8 % (facets)


def test_designs_scale_exactly_with_width():
    spec = DesignSpec(30.0, 1.47, 6, "aspheric", "facets")
    base = design_lens(spec, 1.0)
    for w in (0.2, 3.0, 25.0):
        scaled = design_lens(spec, w)
        np.testing.assert_allclose(evaluate_design(scaled), base.per_view_rms_px, rtol=1e-7, atol=1e-10)
        assert scaled.thickness_mm == pytest.approx(base.thickness_mm * w, rel=1e-12)
        x = np.linspace(-w / 2, w / 2, 11)
        np.testing.assert_allclose(scaled.surface.sag(x), w * base.surface.sag(x / w), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "fov,n,views,model,surface",
    [
        (60.0, 1.3, 5, "aspheric", "planar"),
        (60.0, 1.8, 5, "spherical", "patches"),
        (5.0, 1.3, 3, "aspheric", "curve"),
        (45.0, 1.5, 1, "spherical", "planar"),
        (60.0, 1.3, 8, "spherical", "facets"),
    ],
)
def test_hard_cases_stay_finite_and_never_worse_than_start(fov, n, views, model, surface):
    d = design_lens(DesignSpec(fov, n, views, model, surface), 1.0, use_cache=False)
    values = [d.c, d.k, *d.coeffs, *d.image.params, *d.per_view_rms_px, d.mse_px2]
    assert np.all(np.isfinite(values))
    assert d.mse_px2 <= d.start_mse_px2
    assert d.surface.is_graph_over(0.5)


def test_near_hemispherical_lens_is_still_a_graph():
    # 60 degrees at n = 1.3 asks for a lens steeper than a hemisphere: the design presses on the bound
    d = design_lens(DesignSpec(60.0, 1.3, 5, "spherical"), 1.0, use_cache=False)
    assert d.c * 0.5 > 0.8 and d.surface.is_graph_over(0.5)
    assert np.isfinite(d.surface.slope(np.array([0.5]))).all()


def test_grazing_bundles_report_status_and_score_as_penalty():
    d = design_lens(DesignSpec(30.0, 1.47, 5, "spherical"), 1.0)
    trace = trace_lens(d.surface, d.image, 0.5, 1.47, np.array([89.0]), 15)
    assert np.any(trace.status != OK)
    for arr in (trace.x_image, trace.z_image, trace.x_surface, trace.z_surface):
        assert np.isfinite(arr).all()
    rms = evaluate_design(d, [89.0, 89.0, 89.0, 89.0, 89.0])
    assert np.all(np.isfinite(rms)) and rms.max() > 1.0


def test_rotation_points_the_axis_at_the_viewer():
    d = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric"), 5.0)
    x_lens, distance = 200.0, 600.0
    tilt = float(L.axis_tilt_deg(x_lens, distance))
    assert tilt == pytest.approx(-np.degrees(np.arctan(200 / 600)))
    seen = L.view_angles_deg(30.0, 5) + tilt  # the views around the direction to the viewer
    rotated = d.rotated(tilt)
    assert rotated.rotation_deg == tilt and rotated.width_mm == 5.0
    # traced as printed (decentred surface, pixels in the lens's own column), by default at its views
    np.testing.assert_allclose(evaluate_design(rotated), rotated.per_view_rms_px, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(evaluate_design(rotated, seen), rotated.per_view_rms_px, rtol=1e-9, atol=1e-12)
    upright_seen = evaluate_design(d, seen)
    assert np.all(np.isfinite(upright_seen))
    assert upright_seen.mean() > 5 * np.mean(rotated.per_view_rms_px)  # upright lens, seen from the viewer: far worse
    assert rotated.decentre_mm < 0  # turned towards -x: the vertex moves to -x over the pixels
    # each view still lands on its own pixel in the lens's own column (a few rim rays of the outer
    # views graze past the column's edge: status MISS when traced column-only)
    tr = trace_lens(rotated.surface, rotated.image, 2.5, 1.47, seen, 65)
    assert np.mean(tr.status != OK) < 0.05
    hit = np.where(tr.status == OK, tr.x_image, np.nan)
    np.testing.assert_allclose(np.nanmean(hit, axis=1), L.pixel_targets_mm(5.0, 5), atol=0.2 * 1.0)
    # a lens turned the other way is its mirror image, and designing it costs nothing more
    other = d.rotated(-tilt)
    assert other.decentre_mm == pytest.approx(-rotated.decentre_mm)
    np.testing.assert_allclose(other.per_view_rms_px, rotated.per_view_rms_px[::-1])
    np.testing.assert_allclose(evaluate_design(other), other.per_view_rms_px, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("model", ["spherical", "aspheric"])
@pytest.mark.parametrize("views,tilt", [(2, 25.0), (10, 3.0), (25, 22.0)])
def test_rotated_designs_stay_stable_and_improve_on_their_start(model, views, tilt):
    d = design_lens(DesignSpec(30.0, 1.47, views, model, rotation_deg=tilt), 1.0)
    assert np.isfinite(d.mse_px2) and d.mse_px2 <= d.start_mse_px2 * (1 + 1e-12)
    assert d.surface.is_graph_over(0.5)
    assert all(np.isfinite(v) for v in (d.c, d.k, d.decentre_mm, *d.coeffs, *d.image.params))
    scaled = d.scaled(7.0)  # still exact under scaling
    np.testing.assert_allclose(evaluate_design(scaled), d.per_view_rms_px, rtol=1e-7, atol=1e-10)


def test_rotation_beyond_the_last_usable_angle_is_refused():
    with pytest.raises(L.ParameterError, match="lens rotation 70 deg"):
        design_lens(DesignSpec(30.0, 1.47, 5, "spherical", rotation_deg=70.0), 1.0)
    with pytest.raises(L.ParameterError, match="`rotation.viewer_distance_mm`"):
        L.LensRotation(0.0)
    r = L.LensRotation(600.0, 1.0)
    np.testing.assert_array_equal(r.tilt_deg(np.array([-200.0, 0.0, 3.0, 200.0])), [18.0, 0.0, 0.0, -18.0])


@pytest.mark.smoke
def test_cache_round_trip_and_clear(monkeypatch):
    spec = DesignSpec(30.0, 1.47, 4, "spherical", "patches")
    first = design_lens(spec, 2.0)
    assert (L.cache_dir() / f"{spec.key()}.json").is_file()
    monkeypatch.setattr(L, "_design_normalised", lambda s: (_ for _ in ()).throw(AssertionError("not cached")))
    again = design_lens(spec, 2.0)
    assert again.per_view_rms_px == first.per_view_rms_px and again.image == first.image
    assert L.clear_cache() == 1
    with pytest.raises(AssertionError, match="not cached"):
        design_lens(spec, 2.0)


def test_manufacturing_limits_name_the_limit():
    prof = load_profile()
    spec = DesignSpec(prof.fov_deg, prof.clear_refractive_index, 1, "spherical")
    with pytest.raises(ManufacturingError, match="narrower than the printer's minimum lens width 1 mm"):
        L.require_manufacturable(design_lens(spec, 0.5), prof)
    fine = design_lens(DesignSpec(prof.fov_deg, prof.clear_refractive_index, 10, "aspheric"), 5.0)
    assert L.manufacturing_violations(fine, prof) == []
    with pytest.raises(ManufacturingError, match="below the minimum feature"):
        L.require_manufacturable(design_lens(DesignSpec(30.0, 1.47, 25, "spherical"), 2.5), prof)
    short = dataclasses.replace(prof, tray_mm=(490.0, 390.0, 10.0))
    with pytest.raises(ManufacturingError, match="the tray allows 10 mm"):
        L.require_manufacturable(fine, short)
    coarse = dataclasses.replace(prof, layer_mm=1.0)
    with pytest.raises(ManufacturingError, match="below one 1 mm layer"):
        L.require_manufacturable(fine, coarse)


def test_cli_lenses(tmp_path, capsys):
    out = tmp_path / "lenses"
    assert (
        main(
            [
                "lenses",
                "--width-mm",
                "2.5",
                "--model",
                "spherical",
                "--image-surface",
                "patches",
                "--viewer-distance-mm",
                "800",
                "--no-compare",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    record = json.loads((out / "lens_2.5mm.json").read_text())
    assert record["spec"]["views"] == 5 and len(record["per_view_rms_px"]) == 5
    assert record["image_surface"]["kind"] == "patches" and len(record["image_surface"]["depths_mm"]) == 5
    assert record["edge_lens"]["tilt_deg"] < 0
    edge = record["edge_lens"]
    # the rotated design in full, as exported, and the upright lens's misses apart from its focus error
    back = L.LensDesign.from_dict(edge["rotated_design"])
    assert back.rotation_deg == pytest.approx(edge["tilt_deg"], abs=1.0) and back.decentre_mm != 0.0
    unrot = edge["unrotated"]
    assert len(unrot["fraction_missed"]) == 5 and all(0.0 <= f <= 1.0 for f in unrot["fraction_missed"])
    assert max(unrot["fraction_missed"]) > 0.0  # seen from the viewer, the upright lens loses light
    assert np.mean(edge["per_view_rms_px_rotated"]) < 1.0
    assert (out / "lens_2.5mm.png").stat().st_size > 0
    capsys.readouterr()
    assert main(["lenses", "--width-mm", "0.5", "-o", str(tmp_path / "bad")]) == 2
    assert "minimum lens width" in capsys.readouterr().err
    assert main(["lenses", "--width-mm", "1.2", "-o", str(tmp_path / "bad")]) == 2
    assert "whole number" in capsys.readouterr().err
    assert main(["lenses", "--width-mm", "2.5", "--model", "toric", "-o", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()


def test_cli_comparison_table(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["lenses", "--width-mm", "2.5", "--rays", "15", "-o", str(out)]) == 0
    rows = json.loads((out / "comparison.json").read_text())
    assert len(rows) == 8
    aspheric = {r["image_surface"]: r for r in rows if r["model"] == "aspheric"}
    assert (
        aspheric["patches"]["paper_reduction_percent"] == 17.5 and aspheric["facets"]["paper_reduction_percent"] == 20.8
    )
    assert all(aspheric[s]["rms_px"] <= aspheric["planar"]["rms_px"] for s in aspheric)
    assert "| aspheric | facets |" in (out / "comparison.md").read_text()


def test_light_leaving_the_resin_at_grazing_angles_reflects_totally():
    from lenticad.optics import TIR, Placed, intersect, refract

    d = design_lens(DesignSpec(30.0, 1.47, 5, "aspheric"), 5.0)
    lens = Placed(d.surface, half_width=d.half_width_mm)
    angles = np.deg2rad(np.array([0.0, 20.0, 70.0, 80.0]))  # light from a pixel travelling up and sideways
    ox = np.zeros(4)
    oz = np.full(4, -d.sag_mm - 0.05)  # just under the lens, inside the resin
    _, x, z, status = intersect(lens, ox, oz, np.sin(angles), np.cos(angles))
    assert np.all(status == OK)
    nx, nz = lens.normal(x)
    _, _, out = refract(np.sin(angles), np.cos(angles), nx, nz, 1.47, 1.0)
    assert out[0] == OK and out[1] == OK and out[-1] == TIR and out[-2] == TIR


def test_rotated_designs_in_parallel_processes_are_the_same(tmp_path, monkeypatch):
    """The designs a rotated print needs, made in two processes, equal those made here; a lens
    turned either way is made once (the mirror image serves the other side)."""
    upright = {w: design_lens(DesignSpec(30.0, 1.47, w, "spherical"), w * 0.5) for w in (2, 5)}
    widths = np.array([2, 5, 2, 5, 1, 2])
    x = np.array([-60.0, -20.0, 0.0, 20.0, 40.0, 61.0])
    rot = L.LensRotation(300.0, 2.0)
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "a"))
    L._MEMO.clear()
    seen = []
    here = L.rotated_designs(upright, widths, x, rot, progress=lambda d, t: seen.append((d, t)), jobs=1)
    monkeypatch.setenv("LENTICAD_CACHE_DIR", str(tmp_path / "b"))
    L._MEMO.clear()
    there = L.rotated_designs(upright, widths, x, rot, jobs=2)
    assert set(here) == set(there) == {(2, 12.0), (5, 4.0), (2, 0.0), (5, -4.0), (2, -12.0)}
    for key in here:
        assert here[key] == there[key]
    assert here[(5, -4.0)] == here[(5, 4.0)].mirrored()
    tilts = sorted(json.loads(f.read_text())["rotation_deg"] for f in (tmp_path / "b").glob("*.json"))
    assert tilts == [0.0, 0.0, 4.0, 12.0]  # the upright starts, +4 and +12 deg: no design for -4 or -12
    assert seen[-1] == (5, 5)


def test_design_lenses_designs_every_width_of_a_profile():
    import lenticad

    profile = lenticad.load_profile()
    designs = lenticad.design_lenses(profile, widths_mm=[1.0, 2.5])
    assert sorted(designs) == [1.0, 2.5]
    assert designs[2.5].spec.views == 5 and designs[2.5].width_mm == 2.5
    assert lenticad.design_lens(designs[2.5].spec, 2.5) == designs[2.5]
    with pytest.raises(lenticad.ParameterError, match="whole number"):
        lenticad.design_lenses(profile, widths_mm=[0.75])


def test_cli_reports_the_edge_lens_tilted_towards_a_viewer(tmp_path):
    # lenses --viewer-distance-mm: the print's edge lens turned towards the viewer, its design and both errors
    out = tmp_path / "edge"
    assert (
        main(["lenses", "--lens-width-mm", "2.5", "--viewer-distance-mm", "600", "--no-compare", "-o", str(out)]) == 0
    )
    edge = json.loads((out / "lens_2.5mm.json").read_text())["edge_lens"]
    x = 490.0 / 2 - 2.5 / 2  # the tray's edge (objet500_connex), the lens centred on its last width
    assert edge["x_mm"] == pytest.approx(x) and edge["viewer_distance_mm"] == 600
    assert edge["tilt_deg"] == pytest.approx(-np.degrees(np.arctan2(x, 600)))  # towards the print's centre
    assert edge["rotated_design"]["rotation_deg"] == pytest.approx(edge["tilt_deg"])
    assert edge["rotated_design"]["decentre_mm"] != 0.0
    views = edge["rotated_design"]["spec"]["views"]
    assert len(edge["per_view_rms_px_rotated"]) == len(edge["unrotated"]["fraction_missed"]) == views
    # seen from the viewer the upright edge lens loses most views out of its column and blurs the rest; the
    # rotated design keeps every view in focus (under a pixel)
    assert np.mean(edge["unrotated"]["fraction_missed"]) > 0.5
    landed = [r for r in edge["unrotated"]["rms_px_of_landed_rays"] if r is not None]
    assert max(edge["per_view_rms_px_rotated"]) < 1.0 < min(landed)
