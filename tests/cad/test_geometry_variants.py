"""The print variants the trace compares (cad/geometry): aligned image planes (paper Figure 5a) and black columns
raised into the lens body. Each keeps the black's amount and closed, counter-clockwise faces."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import make_layout

from lenticad import load_profile
from lenticad.cad.geometry import BLACK, Arc, build_geometry
from lenticad.cad.mesh import face_polygon
from lenticad.exceptions import ParameterError
from lenticad.fabricate.gray import print_thickness_mm
from lenticad.solver.lenses import lens_designs

ROW = [1, 4, 4, 2, 6, 1, 1, 3, 5, 2, 8, 1]


@pytest.fixture(scope="module")
def case():
    layout = make_layout([ROW, ROW[::-1]], seed=5)
    profile = load_profile()
    designs = lens_designs(layout, profile)
    _, t, rep = print_thickness_mm(layout.pixels, layout.values, profile, method="luminance")
    return layout, profile, designs, t, rep.max_thickness_mm


def _faces(geom, row):
    return [f for k in range(geom.columns) for f in geom.source.build(row, k).slabs[0].faces]


def _area(face) -> float:
    p, _ = face_polygon(face, 1e-5)
    x, z = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))


def _variant(case, **kw):
    layout, profile, designs, t, t_max = case
    return build_geometry(layout, designs, t, profile, max_black_mm=t_max, **kw)


@pytest.mark.parametrize("kw", [{}, {"align": "image"}, {"black_lift": 0.5}, {"black_lift": 1.0}])
def test_every_variant_keeps_the_black_and_closed_ccw_faces(case, kw):
    layout, profile, *_ = case
    geom = _variant(case, **kw)
    default = _variant(case)
    for r in range(layout.rows):
        faces = _faces(geom, r)
        for f in faces:
            for a, b in zip(f.segments, f.segments[1:] + f.segments[:1]):
                assert np.allclose(a.p1, b.p0, atol=1e-9)  # closed loops
            assert _area(f) > 0  # counter-clockwise, not degenerate
        black = sum(_area(f) for f in faces if f.material == BLACK)
        assert black == pytest.approx(sum(_area(f) for f in _faces(default, r) if f.material == BLACK), rel=1e-9)


def test_aligned_image_planes_put_every_image_surface_on_one_plane(case):
    layout, profile, designs, *_ = case
    geom = _variant(case, align="image")
    _, left, right = geom.source.image_tops(0)
    assert np.ptp(np.concatenate([left, right])) < 1e-6  # one image plane
    tops = {round(seg.z_top, 6) for f in _faces(geom, 0) for seg in f.segments if isinstance(seg, Arc)}
    assert len(tops) > 1  # the lens vertices are stepped instead
    for seg in (s for f in _faces(geom, 0) for s in f.segments if isinstance(s, Arc)):
        assert seg.z_top - left[0] == pytest.approx(seg.design.thickness_mm, abs=1e-6)  # each focused on it
    with pytest.raises(ParameterError, match="align"):
        _variant(case, align="sideways")


def test_raised_black_sits_above_the_image_surface_and_under_the_lens(case):
    layout, profile, designs, t, _ = case
    geom = _variant(case, black_lift=1.0)
    base = _variant(case)
    _, left, _ = base.source.image_tops(0)
    lifted = 0
    for f in (f for f in _faces(geom, 0) if f.material == BLACK):
        p, _ = face_polygon(f, 1e-5)
        c = np.clip(np.floor((p[:, 0].mean() - geom.x_pixels) / profile.pixel_pitch_mm).astype(int), 0, len(left) - 1)
        top = p[:, 1].max()
        lifted += top > left[c] + 1e-6
        assert top <= geom.z_top + 1e-9
    assert lifted > 0
