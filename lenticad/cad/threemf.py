"""3MF (and STL) files through lib3mf: meshes as objects with base materials named after the resins."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from ..output import published
from .geometry import BLACK, CLEAR

#: Display colours (RGBA, 0..1) of the materials in the 3MF, the assembly STEP and ``inspect.scad``.
COLOURS = {CLEAR: (0.80, 0.90, 1.00, 0.45), BLACK: (0.08, 0.08, 0.08, 1.0), "print": (0.6, 0.6, 0.6, 1.0)}


def set_mesh(wrapper, obj, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """Hand lib3mf numpy buffers directly (its per-vertex calls are slow)."""
    import lib3mf

    v = np.ascontiguousarray(vertices, dtype=np.float32)
    t = np.ascontiguousarray(triangles, dtype=np.uint32)
    vbuf = (lib3mf.Position * len(v)).from_buffer(v)
    tbuf = (lib3mf.Triangle * len(t)).from_buffer(t)
    wrapper.checkError(
        obj,
        wrapper.lib.lib3mf_meshobject_setgeometry(
            obj._handle, ctypes.c_uint64(len(v)), vbuf, ctypes.c_uint64(len(t)), tbuf
        ),
    )


def add_mesh_object(model, wrapper, name: str, mesh: tuple[np.ndarray, np.ndarray], prop: tuple[int, int], uuids):
    """Add the mesh (vertices, triangles) to ``model`` as object ``name`` with the object-level property ``prop``
    (resource id, property id) and a build item; ``uuids`` (object's, item's) fixed. Returns the object."""
    obj = model.AddMeshObject()
    obj.SetName(name)
    set_mesh(wrapper, obj, *mesh)
    obj.SetObjectLevelProperty(*prop)
    obj.SetUUID(uuids[0])
    item = model.AddBuildItem(obj, wrapper.GetIdentityTransform())
    item.SetUUID(uuids[1])
    return obj


def write_3mf(
    path: Path, meshes: dict[str, tuple[np.ndarray, np.ndarray]], names: dict[str, str], fmt: str = "3mf"
) -> None:
    """Write meshes as objects of one 3MF (or STL) file, each with a base material named after its resin."""
    import uuid

    import lib3mf

    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    model.SetUnit(lib3mf.ModelUnit.MilliMeter)
    # deterministic UUIDs (lib3mf draws random ones): the same inputs give the same bytes
    ident = lambda *parts: str(uuid.uuid5(uuid.NAMESPACE_URL, "lenticad:" + ":".join(parts)))  # noqa: E731
    model.SetBuildUUID(ident(path.name, "build"))
    group = model.AddBaseMaterialGroup()
    for mat, (verts, tris) in meshes.items():
        r, g, b, a = COLOURS[mat]
        idx = group.AddMaterial(names[mat], w.RGBAToColor(int(r * 255), int(g * 255), int(b * 255), int(a * 255)))
        uuids = (ident(path.name, mat), ident(path.name, mat, "item"))
        add_mesh_object(model, w, names[mat], (verts, tris), (group.GetResourceID(), idx), uuids)
    # 3MF holds decimal text, which lib3mf formats up to ~1 float32 step off at any precision: the meshes'
    # vertices are kept 4 steps apart (cad.sweep.mesh_grid_mm), so no two are read back as one
    with published(path, path.with_suffix(path.suffix + ".tmp")) as tmp:
        model.QueryWriter(fmt).WriteToFile(str(tmp))
