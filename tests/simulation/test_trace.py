"""The physical trace against an independent tracer (tests/simulation/oracle_tracer.py: no code shared), on a
cross-section with depth steps, black up to the profile's maximum, bare pixels and the print's ends; and
against the exported STL meshes, sliced independently."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import make_layout
from oracle_tracer import from_designs, from_stl, trace

from lenticad import load_profile
from lenticad.fabricate.gray import print_thickness_mm
from lenticad.layout import psnr_db
from lenticad.lightfield import linear_to_srgb
from lenticad.simulation.scene import Scene, validate_scene
from lenticad.simulation.trace import printed_geometry, trace_views
from lenticad.solver.lenses import lens_designs

#: bare pixels (1), lenses of six widths side by side: depth steps everywhere
ROW = [1, 4, 4, 2, 6, 1, 1, 3, 5, 2, 8, 1]
RAYS = 8


@pytest.fixture(scope="module")
def stepped():
    layout = make_layout([ROW], seed=3)
    layout.pixels[0, 10:16] = 0.01  # the darkest gray: black at the profile's 2.1 mm maximum
    layout.pixels[0, 30:33] = 1.0  # white: no black
    profile = load_profile()
    designs = lens_designs(layout, profile)
    return layout, profile, designs


def _oracle_views(hf, profile, eyes):
    n = hf.image_mm.size
    xs = hf.x_pixels_mm + ((np.arange(n)[:, None] + (np.arange(RAYS)[None, :] + 0.5) / RAYS) * hf.pitch_mm).ravel()
    z_top = float(hf.top_mm.max())
    out = []
    for ex, ez in eyes:
        targets = np.stack([xs, np.full(xs.size, z_top)], axis=1)
        v = trace(hf, (ex, ez), targets, profile.clear_refractive_index, profile.black_attenuation_per_mm, 2e-3)
        out.append(v.reshape(n, RAYS).mean(axis=1))
    return np.array(out)


def _agreement_db(ours: np.ndarray, oracle: np.ndarray) -> list[float]:
    a, b = linear_to_srgb(np.clip(ours, 0, 1)), linear_to_srgb(np.clip(oracle, 0, 1))
    return [psnr_db(float(np.mean((a[i] - b[i]) ** 2))) for i in range(len(a))]


@pytest.mark.parametrize(
    "distance_mm, path_mm",
    [(600.0, (-120.0, 120.0)), (150.0, (-160.0, 160.0))],  # the default viewer; a close one, steep at the ends
)
def test_trace_agrees_with_an_independent_tracer(stepped, distance_mm, path_mm):
    layout, profile, designs = stepped
    scene = validate_scene(
        Scene(viewer_distance_mm=distance_mm, path_mm=path_mm, views=3, rays_per_pixel=RAYS, gray="luminance")
    )
    res = trace_views(layout, profile, scene, designs, printed=True)
    geom = printed_geometry(layout, profile, designs, gray="luminance", printed=True)
    _, t_bins, _ = print_thickness_mm(layout.pixels, layout.values, profile, method="luminance")
    assert t_bins.max() == pytest.approx(profile.black_max_thickness_mm, abs=profile.layer_mm)
    hf = from_designs(layout, designs, t_bins, profile, geom.z_top)
    eyes = [(hf.width_mm / 2 + x, geom.z_top + distance_mm) for x in scene.positions_mm()]
    oracle = _oracle_views(hf, profile, eyes)
    ours = res.views_linear[:, 0, :, 0]
    assert np.all(np.isfinite(ours)) and ours.min() >= 0 and ours.max() <= 1
    agreement = _agreement_db(ours, oracle)
    assert min(agreement) >= 40.0, agreement
    # the case is a hard one: the traced views differ from what each lens's own pixels alone would show
    assert np.ptp(ours) > 0.5


@pytest.mark.parametrize("black_lift", [0.0, 1.0])  # as the paper prints it; black raised into the lens bodies
def test_trace_agrees_with_the_exported_meshes_sliced(stepped, tmp_path, black_lift):
    from lenticad.cad.export import export_print

    layout, profile, designs = stepped
    manifest = export_print(
        layout, profile, tmp_path, name="t", jobs=1, step=False, gray="luminance", black_lift=black_lift
    )
    assert manifest["gray"]["black_lift"] == black_lift
    files = {k: tmp_path / v["path"] for k, v in manifest["strips"][0]["files"].items()}
    y_centre = profile.margin_mm + 0.5 * profile.scanline_height_mm
    hf = from_stl(files["stl_clear"], files["stl_black"], y_centre, profile, layout.sampling.columns)
    scene = validate_scene(
        Scene(
            views=3,
            rays_per_pixel=RAYS,
            gray="luminance",
            trace_arcs="meshed",
            trace_tolerance_mm=manifest.get("chordal_mm", 1e-3),
        )
    )
    kw = dict(printed=True, exact=False, tolerance_mm=1e-3)
    res = trace_views(layout, profile, scene, designs, black_lift=black_lift, **kw)
    z_top = float(hf.top_mm.max())
    eyes = [(hf.width_mm / 2 + x, z_top + scene.viewer_distance_mm) for x in scene.positions_mm()]
    oracle = _oracle_views(hf, profile, eyes)
    agreement = _agreement_db(res.views_linear[:, 0, :, 0], oracle)
    assert min(agreement) >= 40.0, agreement
    if black_lift:  # the lift is in the files: the meshes disagree with the unlifted print's trace
        flat = trace_views(layout, profile, scene, designs, **kw).views_linear[:, 0, :, 0]
        assert max(_agreement_db(flat, oracle)) < min(agreement) - 3.0


@pytest.mark.smoke
def test_opaque_image_plane_shows_only_the_landing_pixel(stepped):
    """With an ideal (opaque) image plane a ray sees the pixel it lands on and nothing below: a uniform layout is
    seen uniform over its depth steps, but for the few rays lost at steep lens rims (they leave through a step
    wall into the dark room), which only darken."""
    layout, profile, designs = stepped
    flat = make_layout([ROW], seed=3)
    flat.pixels[:] = 0.6
    scene = validate_scene(Scene(views=3, rays_per_pixel=RAYS, appearance="ideal"))
    res = trace_views(flat, profile, scene, designs, printed=False)
    seen = linear_to_srgb(res.views_linear)
    assert np.all(seen <= 0.6 + 1e-9)
    assert np.mean(np.isclose(seen, 0.6, atol=1e-9)) >= 0.9
    assert 0 < res.lost_fraction < 0.02


def test_dispersion_traces_one_index_per_channel(stepped):
    layout, profile, designs = stepped
    scene = validate_scene(Scene(views=3, rays_per_pixel=RAYS, appearance="ideal", path_mm=(-150.0, 150.0)))
    one = trace_views(layout, profile, scene, designs, printed=False, indices=(1.47, 1.47, 1.47)).views_linear
    base = trace_views(layout, profile, scene, designs, printed=False).views_linear
    np.testing.assert_array_equal(one, base)  # one index for all channels is the plain trace
    spread = trace_views(layout, profile, scene, designs, printed=False, indices=(1.40, 1.47, 1.55)).views_linear
    np.testing.assert_array_equal(spread[..., 1], base[..., 1])  # the middle channel keeps the clear's index
    assert not np.allclose(spread[..., 0], base[..., 0]) and not np.allclose(spread[..., 2], base[..., 2])


def test_trace_through_the_printed_surface_agrees_with_an_independent_tracer(stepped):
    """``voxels`` under the trace: every lens surface as the printer builds it (the layer staircase, levelled). The
    oracle's height field takes the printed polyline's sag over each lens; the designed surface's trace must not
    pass the same check (the printed surface is what is being tested)."""
    from lenticad.optics.printed import PrintedSurfaceModel, printed_sag_mm

    layout, profile, designs = stepped
    model = PrintedSurfaceModel.from_profile(profile)
    scene = validate_scene(Scene(views=3, rays_per_pixel=RAYS, gray="luminance", path_mm=(-150.0, 150.0)))
    geom = printed_geometry(layout, profile, designs, gray="luminance", printed=True)
    _, t_bins, _ = print_thickness_mm(layout.pixels, layout.values, profile, method="luminance")
    hf = from_designs(layout, designs, t_bins, profile, geom.z_top)
    s, pitch, m = 0, profile.pixel_pitch_mm, profile.margin_mm
    for w in layout.scanline_widths(0).tolist():
        if w > 1:
            x0, x1 = m + s * pitch, m + (s + w) * pitch
            sel = (hf.x_mm >= x0) & (hf.x_mm < x1)
            d = designs[w]
            hf.top_mm[sel] = geom.z_top - printed_sag_mm(
                d.surface, d.half_width_mm, model, hf.x_mm[sel] - 0.5 * (x0 + x1)
            )
        s += w
    eyes = [(hf.width_mm / 2 + x, geom.z_top + scene.viewer_distance_mm) for x in scene.positions_mm()]
    oracle = _oracle_views(hf, profile, eyes)
    printed = trace_views(layout, profile, scene, designs, printed=True, printed_surface=model).views_linear
    designed = trace_views(layout, profile, scene, designs, printed=True).views_linear
    agreement = _agreement_db(printed[:, 0, :, 0], oracle)
    assert min(agreement) >= 40.0, agreement
    assert np.mean(_agreement_db(designed[:, 0, :, 0], oracle)) < np.mean(agreement) - 3.0


@pytest.mark.smoke
def test_printed_cross_section_keeps_the_faces_closed_and_follows_the_printed_sag(stepped):
    from lenticad.optics.printed import PrintedSurfaceModel, printed_sag_mm
    from lenticad.simulation.cross_section import cross_section

    layout, profile, designs = stepped
    model = PrintedSurfaceModel.from_profile(profile)
    geom = printed_geometry(layout, profile, designs, gray="luminance", printed=True)
    cs = cross_section(geom, 0, tolerance_mm=1e-3, exact=True, image_plane=False, printed=model)
    for f in np.unique(cs.face):
        seg = cs.segments[cs.face == f]
        np.testing.assert_allclose(seg[1:, :2], seg[:-1, 2:], atol=1e-12)  # each segment starts where one ended
        np.testing.assert_allclose(seg[0, :2], seg[-1, 2:], atol=1e-12)  # and the loop closes
    # a lens's top nodes lie on the printed surface, not on the design, somewhere by more than a micrometre
    w, s = 6, 1 + 4 + 4 + 2  # the 6 px lens of ROW starts at physical pixel 11
    x0 = profile.margin_mm + s * profile.pixel_pitch_mm
    xc = x0 + 0.5 * w * profile.pixel_pitch_mm
    d = designs[w]
    top = cs.segments[(cs.segments[:, 0] > x0 + 1e-6) & (cs.segments[:, 0] < x0 + w * profile.pixel_pitch_mm - 1e-6)]
    top = top[top[:, 1] > geom.z_top - d.sag_mm - 1e-6]
    want = geom.z_top - printed_sag_mm(d.surface, d.half_width_mm, model, top[:, 0] - xc)
    np.testing.assert_allclose(top[:, 1], want, atol=1e-9)
    assert np.max(np.abs(top[:, 1] - (geom.z_top - d.base_surface.sag(top[:, 0] - xc)))) > 1e-3
