"""cad/threemf: meshes written through lib3mf read back unchanged, named after their resin, byte-reproducible."""

from __future__ import annotations

import numpy as np

from lenticad.cad.threemf import write_3mf


def _tetra(shift: float) -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64) + shift
    t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    return v, t


def test_objects_read_back_with_their_names_and_geometry(tmp_path):
    import lib3mf

    meshes = {"clear": _tetra(0.0), "black": _tetra(2.0)}
    names = {"clear": "VeroClear", "black": "VeroBlack"}
    path = tmp_path / "part.3mf"
    write_3mf(path, meshes, names)
    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(path))
    it = model.GetMeshObjects()
    seen = {}
    while it.MoveNext():
        obj = it.GetCurrentMeshObject()
        verts = np.array([[p.Coordinates[i] for i in range(3)] for p in obj.GetVertices()])
        seen[obj.GetName()] = (verts, obj.GetTriangleCount())
    assert set(seen) == {"VeroClear", "VeroBlack"}
    for mat, name in names.items():
        verts, tris = seen[name]
        np.testing.assert_allclose(verts, meshes[mat][0], atol=1e-6)
        assert tris == 4


def test_the_same_meshes_give_the_same_bytes(tmp_path):
    meshes, names = {"clear": _tetra(0.0)}, {"clear": "VeroClear"}
    a, b = tmp_path / "a" / "p.3mf", tmp_path / "b" / "p.3mf"
    a.parent.mkdir()
    b.parent.mkdir()
    write_3mf(a, meshes, names)
    write_3mf(b, meshes, names)
    assert a.read_bytes() == b.read_bytes()
    assert not list(tmp_path.rglob("*.tmp"))  # published atomically: no staging file left
