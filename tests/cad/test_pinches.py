"""Parts that touch only along an edge or at a point are notched apart, so a file that welds vertices
by position (STL, every slicer) still sees each edge in exactly two triangles."""

from __future__ import annotations

import numpy as np
import pytest


def _edge_uses(verts, tris):
    """Independent of lenticad: merge vertices by position, count how many triangles use each edge."""
    uniq, inv = np.unique(verts, axis=0, return_inverse=True)
    t = inv.ravel()[tris]
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


@pytest.mark.parametrize(
    "second, touch",
    [(((1.0, 1.0, 0.0), (2.0, 2.0, 1.0)), "edge"), (((1.0, 1.0, 1.0), (2.0, 2.0, 2.0)), "point")],
)
def test_touching_parts_are_notched_apart(second, touch):
    import manifold3d as m3d

    from lenticad.cad.mesh import PINCH_NOTCH_MM, _box, mesh_arrays, notch_pinches

    joined = m3d.Manifold.batch_boolean([_box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), _box(*second)], m3d.OpType.Add)
    v, t = mesh_arrays(joined)
    if touch == "edge":
        assert (_edge_uses(v, t) == 4).sum() == 1  # the pinch as an STL reader sees it
    fixed, notches, arrays = notch_pinches(joined)
    assert notches >= 1
    v, t = mesh_arrays(fixed)
    assert all(np.array_equal(a, b) for a, b in zip(arrays, (v, t)))
    assert np.all(_edge_uses(v, t) == 2)
    assert len(np.unique(v, axis=0)) == len(v)  # no vertex doubled any more
    eps = PINCH_NOTCH_MM
    assert 2.0 - 8 * eps**2 * 1.0 - 1e-12 <= fixed.volume() < 2.0  # only the notch went
    again, none, _ = notch_pinches(fixed)
    assert none == 0 and again.volume() == fixed.volume()


def test_a_solid_without_pinches_is_left_as_it_is():
    from lenticad.cad.mesh import _box, notch_pinches

    box = _box((0.0, 0.0, 0.0), (1.0, 2.0, 3.0))
    same, notches, _ = notch_pinches(box)
    assert notches == 0 and same is box
