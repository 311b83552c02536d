"""Scene simulation: only requested effects run, each effect does what it claims, auto is cheaper and close."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import SAMPLES

from lenticad import load_lightfield, load_profile, optimize
from lenticad.cli import main
from lenticad.layout import psnr_db, save_layout
from lenticad.optics import landing
from lenticad.simulation import effects
from lenticad.simulation.scene import EFFECTS, Scene, SceneError, load_scene, validate_scene
from lenticad.simulation.simulator import simulate_views


@pytest.fixture(scope="module", params=["wall_and_discs", "layered_planes"])
def solved(request):
    profile = load_profile()
    lf = load_lightfield(SAMPLES / request.param)
    # the paper's solve: a layout with lenses up to 5 px, whose ray trace differs from the pinhole (the simulator
    # is under test here, not the solver)
    layout, grid = optimize(lf, profile, progress=False, width_mm=48.0, error_model="pinhole")
    from lenticad.solver.lenses import lens_designs

    return layout, grid, profile, lens_designs(layout, profile)


def decisions(on):
    return [{"effect": e, "on": e in on, "reason": "test"} for e in EFFECTS]


def test_scene_validation(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[viewer]\ndistance_mm = -3\n")
    with pytest.raises(SceneError, match="distance_mm"):
        load_scene(path)
    path.write_text('[effects]\nsimulate = ["lenses", "magic"]\n')
    with pytest.raises(SceneError, match="simulate must be"):
        load_scene(path)
    path.write_text("[viewer]\ncolour = 1\n")
    with pytest.raises(SceneError, match="unknown field"):
        load_scene(path)
    with pytest.raises(SceneError, match="no such file"):
        load_scene(tmp_path / "none.toml")
    assert load_scene(None).simulate == "auto"


def test_pinhole_within_the_field_shows_the_layouts_bins(solved):
    layout, grid, profile, designs = solved
    scene = validate_scene(Scene(viewer_distance_mm=1e7, path_mm=(0.0, 0.0), views=1, appearance="ideal"))
    sim = simulate_views(layout, profile, scene, designs, decisions(set()))
    # a viewer straight ahead and very far away sees the central bin of every element (for even
    # widths the one just left or right of the centre, as the element sits right or left of the axis)
    n = layout.sampling.columns
    for r in range(layout.rows):
        for lens in layout.lenses(r):
            x_c = (lens.start + lens.width / 2) * profile.pixel_pitch_mm - n * profile.pixel_pitch_mm / 2
            j = lens.width // 2 - (1 if lens.width % 2 == 0 and x_c > 0 else 0)
            np.testing.assert_allclose(sim.views[0, r, lens.start], layout.pixels[r, lens.start + j])
    assert set(sim.timings_s) <= {"setup", "pinhole"}  # nothing else was computed


def test_effects_change_what_they_claim(solved):
    layout, grid, profile, designs = solved
    base = validate_scene(
        Scene(viewer_distance_mm=300.0, path_mm=(-150.0, 150.0), views=3, vertical_offset_mm=80.0, appearance="ideal")
    )
    ideal = simulate_views(layout, profile, base, designs, decisions(set())).views
    for effect in ("lenses", "fov_overflow", "gray", "baffles", "voxels"):
        on = {effect} | ({"lenses"} if effect == "voxels" else set())
        other = simulate_views(layout, profile, base, designs, decisions(on))
        if effect in ("lenses", "gray", "baffles"):  # stages with their own timing (overflow and voxels live inside)
            assert effect in other.timings_s
        assert not np.allclose(other.views, ideal), effect
        assert np.all(np.isfinite(other.views))
    gray = simulate_views(layout, profile, base, designs, decisions({"gray"})).views
    assert np.allclose(gray[..., 0], gray[..., 1]) and np.allclose(gray[..., 1], gray[..., 2])  # a gray print
    baffled = simulate_views(layout, profile, base, designs, decisions({"baffles"})).views
    assert np.all(baffled <= ideal + 1e-12)  # baffles only remove light


def test_auto_is_close_to_all_effects_and_skips_what_does_not_matter(solved):
    """auto's views are within its stated 40 dB of the all-effects views while it traces fewer landing tables
    (counted, not timed: timings belong in benchmarks/)."""
    layout, grid, profile, designs = solved
    scene = validate_scene(Scene(viewer_distance_mm=600.0, path_mm=(-40.0, 40.0), views=5, appearance="ideal"))
    auto = simulate_views(layout, profile, scene, designs)
    chosen = {d["effect"] for d in auto.decisions if d["on"]}
    # the print has depth steps (lenses of several widths and bare pixels): auto traces the printed geometry,
    # which replaces the per-lens model's lenses and overflow; the printed lens surface (voxels) is the trace's own
    # effect then, chosen by a traced probe, with its reason saying so
    assert "trace" in chosen and not chosen & {"lenses", "fov_overflow"}
    vox = next(d for d in auto.decisions if d["effect"] == "voxels")
    assert "traced through the designed vs the printed lens surface" in vox["reason"]
    every = ["trace", "baffles", "dispersion", "voxels"]  # all physical effects of the trace of an ideal-colour print
    landing._TABLES.clear()
    again = simulate_views(layout, profile, scene, designs, decisions(chosen))  # auto's own simulation, no probes
    assert len(landing._TABLES) == 0 and "trace" in again.timings_s  # no per-lens tables: the trace ran
    full = simulate_views(layout, profile, scene, designs, decisions(set(every)))
    assert np.array_equal(again.views, auto.views)
    agreement = psnr_db(float(np.mean((np.clip(auto.views, 0, 1) - np.clip(full.views, 0, 1)) ** 2)))
    assert agreement >= 40.0  # the stated tolerance: auto's views within 40 dB PSNR of the all-effects views
    assert chosen < set(every)
    assert all(d["reason"] for d in auto.decisions)
    # and the per-lens model it replaced agrees with it on this ideal (opaque image plane) print
    per_lens = simulate_views(
        layout, profile, scene, designs, decisions({"lenses", "fov_overflow", "baffles"} | (chosen & {"voxels"}))
    )
    assert psnr_db(float(np.mean((np.clip(per_lens.views, 0, 1) - np.clip(auto.views, 0, 1)) ** 2))) >= 30.0


def test_auto_without_depth_steps_keeps_the_per_lens_model_and_skips_what_does_not_matter():
    """A regular print with an ideal image plane has no depth steps: auto keeps the per-lens model, within its
    stated 40 dB of the all-effects views while tracing fewer landing tables (counted, not timed)."""
    from helpers import make_layout

    from lenticad.solver.lenses import lens_designs

    layout = make_layout([[4] * 24] * 2)
    profile = load_profile()
    designs = lens_designs(layout, profile)
    scene = validate_scene(Scene(viewer_distance_mm=600.0, path_mm=(-40.0, 40.0), views=5, appearance="ideal"))
    auto = simulate_views(layout, profile, scene, designs)
    chosen = {d["effect"] for d in auto.decisions if d["on"]}
    assert "trace" not in chosen
    every = ["lenses", "fov_overflow", "baffles", "dispersion", "voxels"]  # the per-lens model's every effect
    landing._TABLES.clear()
    again = simulate_views(layout, profile, scene, designs, decisions(chosen))
    tables_auto = len(landing._TABLES)
    landing._TABLES.clear()
    full = simulate_views(layout, profile, scene, designs, decisions(set(every)))
    tables_full = len(landing._TABLES)
    assert np.array_equal(again.views, auto.views)
    agreement = psnr_db(float(np.mean((np.clip(auto.views, 0, 1) - np.clip(full.views, 0, 1)) ** 2)))
    assert agreement >= 40.0
    assert chosen < set(every) and tables_auto < tables_full


def test_cli_scene_report(tmp_path, capsys, solved):
    layout, grid, profile, designs = solved
    save_layout(layout, tmp_path / "solve")
    scene = tmp_path / "scene.toml"
    scene.write_text("[viewer]\ndistance_mm = 500.0\npath_mm = [-60.0, 60.0]\nviews = 4\n")
    out = tmp_path / "sim"
    assert (
        main(
            [
                "simulate",
                str(tmp_path / "solve" / "layout.json"),
                "--scene",
                str(scene),
                "--lightfield",
                str(SAMPLES / "wall_and_discs"),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads((out / "scene.json").read_text())
    assert {d["effect"] for d in result["effects"]} == set(EFFECTS)
    assert len(result["metrics"]["adaptive"]["psnr_db"]) == 4 and "regular" in result["metrics"]
    # like for like: every regular width, its pixels solved with the layout's error model, same scene
    m = result["metrics"]
    by_width = m["regular_by_width"]
    assert m["error_model"] == layout.error_model
    assert set(by_width) == {str(w) for w in layout.regular_error}
    assert all(len(v["psnr_db"]) == 4 and len(v["ssim"]) == 4 for v in by_width.values())
    best = max(by_width, key=lambda w: np.mean(by_width[w]["psnr_db"]))
    assert m["regular_width"] == int(best) and m["regular"] == by_width[best]
    report = (out / "report.md").read_text()
    assert "Every regular lenticular under the same scene" in report and f"| {best} (best) |" in report
    for name in ("report.md", "parallax.gif", "scene_epi.png", "scene_psnr.png"):
        assert (out / name).stat().st_size > 0, name
    lenses_on = {d["effect"]: d["on"] for d in result["effects"]}["lenses"]
    assert (out / "crosstalk.png").exists() == lenses_on == (out / "viewing_angle.png").exists()
    stages = {st["stage"]: st for st in result["stages"]}
    assert stages["crosstalk figures"]["ran"] == lenses_on
    # auto's probes are booked as their own stage, not as setup
    assert stages["simulation: effect choice (auto's probes)"]["seconds"] > 0
    assert "simulation: effect choice (auto's probes)" in report
    assert sum(st["seconds"] for st in result["stages"]) == pytest.approx(result["wall_s"], rel=1e-6)
    assert len(list((out / "scene_views").glob("*.png"))) == 4
    capsys.readouterr()
    bad = tmp_path / "bad.toml"
    bad.write_text("[viewer]\nviews = 0\n")
    assert (
        main(["simulate", str(tmp_path / "solve" / "layout.json"), "--scene", str(bad), "-o", str(tmp_path / "x")]) == 2
    )
    assert "views" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_rotated_lenses_show_the_viewer_its_views(solved):
    """A viewer close to a wide print sees the outer lenses beyond their field; with lenses rotated
    towards it (the designs the CAD builds) every lens is seen within its field, and the ray-traced
    print shows what the layout meant that viewer to see, not its neighbours' pixels."""
    from dataclasses import replace

    layout, grid, profile, _ = solved
    from lenticad.simulation.simulator import choose_effects
    from lenticad.solver.lenses import lens_designs

    designs = lens_designs(layout, profile, model="spherical")
    upright = validate_scene(
        Scene(
            viewer_distance_mm=80.0,
            path_mm=(0.0, 0.0),
            views=1,
            appearance="ideal",
            model="spherical",
            rotation_step_deg=2.0,
        )
    )
    rotated = replace(upright, rotated=True)
    el = effects.elements_of(
        layout, designs, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.no_lens_skin_mm
    )
    on = {d["effect"]: d["on"] for d in choose_effects(upright, layout, designs, profile, el)}
    # the print has depth steps: auto traces it (the trace sees the neighbours' pixels beyond a lens's field)
    assert on["trace"] and not on["fov_overflow"] and not on["rotation"]
    on = {d["effect"]: d["on"] for d in choose_effects(rotated, layout, designs, profile, el)}
    assert on["trace"] and on["rotation"]
    meant = simulate_views(layout, profile, rotated, designs, decisions({"rotation"})).views  # each lens's central view
    physical = {"lenses", "fov_overflow"}
    landing._TABLES.clear()
    seen_rot = simulate_views(layout, profile, rotated, designs, decisions(physical | {"rotation"})).views
    rotated_keys = {k[0] for k in landing._TABLES}
    seen_up = simulate_views(layout, profile, upright, designs, decisions(physical)).views
    assert np.all(np.isfinite(seen_rot))

    def psnr(a, b):
        return psnr_db(float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2)))

    assert psnr(seen_rot, meant) > psnr(seen_up, meant) + 5.0
    # the rotated print's landing tables were traced through rotated designs, not the upright ones
    upright_keys = {d.spec.key() for d in designs.values()}
    assert rotated_keys - upright_keys


@pytest.mark.parametrize(
    "text",
    [
        "[viewer]\nvertical_offset_mm = nan\n",
        "[viewer]\ndistance_mm = inf\npath_mm = [nan, nan]\n",
        "[viewer]\npath_mm = [-inf, inf]\n",
        "[effects]\nindices_rgb = [inf, 1.47, 1.48]\n",
        "[print]\nrotation_step_deg = nan\n",
        "[effects]\nauto_psnr_db = inf\n",
    ],
)
def test_non_finite_scene_fields_are_one_line_and_exit_2(tmp_path, capsys, text, solved):
    layout = solved[0]
    save_layout(layout, tmp_path / "solve")
    scene = tmp_path / "scene.toml"
    scene.write_text(text)
    out = tmp_path / "sim"
    code = main(["simulate", str(tmp_path / "solve" / "layout.json"), "--scene", str(scene), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "finite" in err and str(scene) in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("gray", ["color2gray", "luminance"])
def test_simulated_gray_is_the_exported_gray(solved, gray):
    """The printed appearance is exp(-a t) of exactly the thickness the export builds (same conversion)."""
    from lenticad.cad.export import prepare
    from lenticad.layout import physical_pixels

    layout, _, profile, designs = solved
    scene = validate_scene(Scene(path_mm=(0.0, 0.0), views=1, appearance="printed", gray=gray))
    sim = simulate_views(layout, profile, scene, designs, decisions({"gray"}))
    fab = prepare(layout, profile, gray=gray)
    T = np.exp(-profile.black_attenuation_per_mm * fab.thickness_bins)[..., None]
    from lenticad.lightfield import linear_to_srgb

    expect = linear_to_srgb(np.repeat(T, 3, axis=2)) if layout.values == "srgb" else np.repeat(T, 3, axis=2)
    # a viewer straight in front of the print centre sees, per element, one of its bins; compare per element
    shown = sim.views[0]
    phys = physical_pixels(layout, expect)
    from lenticad.layout import owners

    idx, start, width = owners(layout)
    bare = width == 1
    assert np.allclose(shown[bare], phys[bare], atol=1e-6)
    for r in range(layout.rows):  # every value shown is one of its scanline's printed pixels
        assert np.abs(shown[r, :, 0][:, None] - phys[r, :, 0][None, :]).min(axis=1).max() < 1e-6


@pytest.mark.parametrize(
    "asked", [(), ("gray",), ("fov_overflow",), ("rotation",), ("baffles",), ("lenses",), ("dispersion",), ("voxels",)]
)
def test_every_single_effect_scene_computes_what_it_asks_and_nothing_else(tmp_path, monkeypatch, solved, asked):
    """Counted from outside: lens designs, ray-traced landing tables and crosstalk figures run only for the
    effects that need them; dispersion and voxels alone imply the ray-traced lenses and change the views."""
    from lenticad.optics import landing as landing_mod
    from lenticad.simulation import report, simulator
    from lenticad.solver import lenses as lenses_mod

    layout, grid, profile, _ = solved
    calls = {"lens_designs": 0, "landing": [], "crosstalk": 0}
    real_designs, real_landing, real_cross = (
        lenses_mod.lens_designs,
        landing_mod.landing_fractions,
        report.crosstalk_figures,
    )

    def count_designs(*a, **k):
        calls["lens_designs"] += 1
        return real_designs(*a, **k)

    def count_landing(design, index, rays, angles, printed=None):
        calls["landing"].append((index, printed))
        return real_landing(design, index, rays, angles, printed)

    def count_cross(*a, **k):
        calls["crosstalk"] += 1
        return real_cross(*a, **k)

    monkeypatch.setattr(lenses_mod, "lens_designs", count_designs)
    monkeypatch.setattr(landing_mod, "landing_fractions", count_landing)
    monkeypatch.setattr(report, "crosstalk_figures", count_cross)
    landing._TABLES.clear()
    scene = validate_scene(
        Scene(
            path_mm=(-30.0, 30.0),
            views=3,
            appearance="printed" if "gray" in asked else "ideal",
            simulate=asked,
            rotated="rotation" in asked,
        )
    )
    result = report.run_scene(layout, profile, scene, tmp_path / "sim", None)
    on = {d["effect"]: d for d in result["effects"]}
    ray_traced = bool({"lenses", "dispersion", "voxels"} & set(asked))
    assert on["lenses"]["on"] == ray_traced
    if asked in (("dispersion",), ("voxels",)):
        assert on["lenses"]["reason"] == f"needed by {asked[0]}"
    assert (calls["lens_designs"] > 0) == bool({"lenses", "baffles", "dispersion", "voxels"} & set(asked))
    assert (len(calls["landing"]) > 0) == ray_traced
    assert calls["crosstalk"] == int(ray_traced) and (tmp_path / "sim" / "crosstalk.png").exists() == ray_traced
    if asked == ("voxels",):
        assert all(
            printed is not None for _, printed in calls["landing"][: len(calls["landing"]) - 0] if printed is not None
        ) and any(printed is not None for _, printed in calls["landing"])
    if asked == ("dispersion",) and layout.sampling.channels == 3:
        assert {round(i, 4) for i, _ in calls["landing"]} >= set(scene.indices_rgb)
    if asked in (("dispersion",), ("voxels",)):
        plain = simulator.simulate_views(
            layout,
            profile,
            validate_scene(Scene(path_mm=(-30.0, 30.0), views=3, appearance="ideal", simulate=("lenses",))),
        )
        assert not np.array_equal(plain.views, simulator.simulate_views(layout, profile, scene).views)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["gallery", "close_outside_fov", "colour_backlit", "dispersion", "auto"])
def test_shipped_example_scenes_run(tmp_path, capsys, solved, name):
    """Each scene in samples/scenes (and --scene auto) loads, simulates only what it asks and writes its report."""
    layout = solved[0]
    save_layout(layout, tmp_path / "solve")
    scene = "auto" if name == "auto" else str(SAMPLES / "scenes" / f"{name}.toml")
    out = tmp_path / "sim"
    assert (
        main(
            [
                "simulate",
                str(tmp_path / "solve" / "layout.json"),
                "--scene",
                scene,
                "--lightfield",
                str(SAMPLES / "wall_and_discs"),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads((out / "scene.json").read_text())
    on = {d["effect"]: d["on"] for d in result["effects"]}
    sc = load_scene(None if name == "auto" else scene)
    if sc.simulate != "auto":
        asked = set(sc.simulate)
        # dispersion and voxels need the per-lens ray trace, unless the physical trace handles them
        if ("voxels" in asked or "dispersion" in asked) and "trace" not in asked:
            asked |= {"lenses"}
        assert {e for e, v in on.items() if v} == asked
    assert (out / "report.md").is_file() and len(result["metrics"]["adaptive"]["psnr_db"]) == sc.views
