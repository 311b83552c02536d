"""The image-surface and lens-model registries: each kind's parameters, bounds, depth, graph and printing agree."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lenticad.kinds import ImageSurfaceKind, LensModel, names
from lenticad.optics.image_surfaces import IMAGE_SURFACE_KINDS, image_surface_kind
from lenticad.optics.lens_models import GRAPH_MARGIN, LENS_MODELS, lens_model

PACKAGE = Path(__file__).resolve().parents[2] / "lenticad"


def _params(kind_name: str, views: int, draw) -> tuple[float, ...]:
    kind = image_surface_kind(kind_name)
    if kind.depths_only:
        return tuple(draw(st.lists(st.floats(0.1, 3.0), min_size=kind.count(views), max_size=kind.count(views))))
    return (draw(st.floats(0.1, 3.0)), draw(st.floats(-2.0, 2.0)), draw(st.floats(-5.0, 5.0)))


def test_the_registries_hold_exactly_the_kinds_the_library_and_cli_name():
    assert tuple(IMAGE_SURFACE_KINDS) == names(ImageSurfaceKind)
    assert tuple(LENS_MODELS) == names(LensModel)
    with pytest.raises(KeyError, match="planar, patches, facets, curve"):
        image_surface_kind("dome")
    with pytest.raises(KeyError, match="spherical, aspheric"):
        lens_model("fresnel")


@pytest.mark.parametrize("kind_name", names(ImageSurfaceKind))
def test_counts_bounds_and_starts_agree(kind_name):
    kind = image_surface_kind(kind_name)
    for views in (1, 5, 12):
        lo, hi = kind.bounds(views)
        start = kind.start(0.7, views)
        assert len(lo) == len(hi) == len(start) == kind.count(views)
        assert all(a <= s <= b for a, s, b in zip(lo, start, hi, strict=True))
        # the start is the planar design: flat at its depth
        x = np.linspace(-0.5, 0.5, 41)
        np.testing.assert_allclose(kind.depth(np.asarray(start), x, 0.5), 0.7, rtol=0, atol=1e-15)


@given(st.sampled_from(names(ImageSurfaceKind)), st.integers(2, 9), st.floats(0.2, 5.0), st.data())
def test_scaling_multiplies_every_depth_and_mirroring_reflects_it(kind_name, views, factor, data):
    kind = image_surface_kind(kind_name)
    p = _params(kind_name, views, data.draw)
    x = np.linspace(-0.5, 0.5, 4 * views + 1)[1:-1] + 1e-3  # off the pixel boundaries (patches jump there)
    depth = kind.depth(np.asarray(p), x, 0.5)
    scaled = kind.scaled(np.asarray(p, dtype=np.float64), factor)
    np.testing.assert_allclose(kind.depth(scaled, factor * x, 0.5 * factor), factor * depth, rtol=1e-12)
    mirrored = np.asarray(kind.mirrored(p))
    np.testing.assert_allclose(kind.depth(mirrored, -x, 0.5), depth, rtol=1e-12)


@given(st.sampled_from(names(ImageSurfaceKind)), st.integers(2, 9), st.data())
def test_the_traced_graph_is_the_depth(kind_name, views, data):
    kind = image_surface_kind(kind_name)
    p = _params(kind_name, views, data.draw)
    x = (np.arange(views) + 0.5) / views - 0.5  # pixel centres of a 1 mm lens
    depth = kind.depth(np.asarray(p), x, 0.5)
    np.testing.assert_allclose(kind.graph(p, 0.5, views).sag(x), depth, rtol=1e-12)
    rays = 3
    aimed = kind.aim_depths(p, views, rays)
    if aimed is None:  # traced against the design graph, the same surface
        np.testing.assert_allclose(kind.design_graph(p, 0.5).sag(x), depth, rtol=1e-12)
    else:  # view j's bundle is aimed at pixel v - 1 - j, flat at that pixel's depth
        np.testing.assert_allclose(aimed.reshape(views, rays)[::-1, 0], depth, rtol=0)


@given(st.sampled_from([k for k in names(ImageSurfaceKind) if image_surface_kind(k).printable]), st.integers(1, 9))
def test_the_printed_pixel_edges_are_the_depth_at_the_pixel_edges(kind_name, views):
    kind = image_surface_kind(kind_name)
    p = tuple(0.5 + 0.1 * np.arange(kind.count(views)))
    left, right = kind.pixel_edge_depths(p, views)
    edges = np.linspace(-0.5, 0.5, views + 1)
    inside = 1e-9
    np.testing.assert_allclose(left, kind.depth(np.asarray(p), edges[:-1] + inside, 0.5), atol=1e-8)
    np.testing.assert_allclose(right, kind.depth(np.asarray(p), edges[1:] - inside, 0.5), atol=1e-8)


def test_only_the_curve_is_not_printed_and_only_planar_is_unshaped():
    assert [k for k, t in IMAGE_SURFACE_KINDS.items() if not t.printable] == ["curve"]
    assert [k for k, t in IMAGE_SURFACE_KINDS.items() if not t.shaped] == ["planar"]


@pytest.mark.parametrize("model_name", names(LensModel))
@pytest.mark.parametrize("steered", [False, True])
def test_lens_model_counts_bounds_and_rotated_starts_agree(model_name, steered):
    model = lens_model(model_name)
    terms, r = 3, 0.5
    lo, hi = model.bounds(r, terms, steered)
    assert len(lo) == len(hi) == model.count(terms)
    c, k, coeffs = 1.2, -0.4, (0.01, -0.002, 0.0003)
    reach = r + 0.1
    start = model.rotated_start(c, k, coeffs if model.conic else (), reach)
    assert len(start) == model.count(terms)
    c2, k2, coeffs2 = model.surface(np.asarray(start), terms, True, reach)
    if model.conic:  # the same surface, its conic read back through q at the new reach
        assert (c2, coeffs2) == (c, coeffs)
        assert k2 == pytest.approx(k, rel=1e-12)
        assert start[1] < 1 - GRAPH_MARGIN
    else:  # a sphere: u = c reach gives c back
        assert c2 == pytest.approx(c, rel=1e-12) and (k2, coeffs2) == (0.0, ())


def test_no_module_dispatches_on_a_kind_name():
    """Image-surface kinds and lens models are asked through the registries, never by comparing names."""
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Compare) and any(isinstance(o, (ast.Eq, ast.NotEq, ast.In)) for o in node.ops):
                operands = [node.left, *node.comparators]
                kind_attr = any(isinstance(o, ast.Attribute) and o.attr in ("kind", "image_surface") for o in operands)
                kind_name = any(
                    isinstance(o, ast.Constant) and o.value in (*names(ImageSurfaceKind), *names(LensModel))
                    for o in ast.walk(node)
                )
                if kind_attr or kind_name:
                    offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert offenders == []
