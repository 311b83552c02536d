"""The export as a whole: valid B-rep, watertight meshes that agree with it, strips that tile, readers that agree
(the arcs themselves: test_brep.py; inspect.scad: test_scad.py)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from helpers import make_layout

from lenticad.cad.brep import check_valid, strip_solids
from lenticad.cad.export import export_print, prepare
from lenticad.cad.geometry import Arc, margin_boxes
from lenticad.cad.mesh import sample_arc, strip_meshes
from lenticad.solver.lenses import DesignSpec, ManufacturingError, design_lens


@pytest.mark.parametrize("grid", [None, 2.0**-13])  # 2**-13 mm: the vertex grid of a 490 mm print
@pytest.mark.parametrize("tol", [1e-1, 1e-2, 1e-3])
def test_mesh_arcs_within_chordal_tolerance(tol, grid):
    # with the vertex grid the deviation is that of the rounded points, still within the tolerance
    d = design_lens(DesignSpec(30.0, 1.47, 25, "aspheric"), 12.5)
    arc = Arc(d, 0.0, 30.0, 6.25, -6.25)
    pts, dev = sample_arc(arc, tol, grid)
    assert dev <= tol
    if grid:
        assert np.array_equal(np.round(pts / grid) * grid, pts)
    xs = np.linspace(pts[0, 0], pts[-1, 0], 20001)  # independent dense check of the polyline
    poly = (
        np.interp(xs[::-1], pts[::-1, 0], pts[::-1, 1])[::-1]
        if pts[0, 0] > pts[-1, 0]
        else np.interp(xs, pts[:, 0], pts[:, 1])
    )
    assert np.max(np.abs(poly - arc.z(xs))) <= tol * (1 + 1e-6)


def _fab(layout, profile, **kw):
    return prepare(layout, profile, **kw)


@pytest.mark.parametrize("surface", ["planar", "patches", "facets"])
def test_brep_valid_and_mesh_volumes_agree(small_layout, profile, surface):
    fab = _fab(small_layout, profile, image_surface=surface)
    strip = fab.strips[0]
    boxes = margin_boxes(fab.geometry, strip)
    solids = strip_solids(fab.geometry, strip, boxes)
    for mat in ("clear", "black"):
        assert solids[mat] and check_valid(solids[mat]) == []
    mesh = strip_meshes(fab.geometry, strip, boxes, 1e-3)
    for mat in ("clear", "black"):
        brep_volume = sum(s.volume for s in solids[mat])
        assert mesh.manifolds[mat].volume() == pytest.approx(brep_volume, rel=1e-4)
        assert mesh.manifolds[mat].status().name == "NoError"
    overlap = mesh.manifolds["clear"] ^ mesh.manifolds["black"]
    assert overlap.volume() < 1e-9 * mesh.manifolds["clear"].volume()
    # together they fill the print's envelope below the top surface
    assert mesh.deviation_mm <= 1e-3


@pytest.mark.smoke
def test_export_files_read_back(tmp_path, small_layout, profile):
    import lib3mf
    from build123d import import_step

    manifest = export_print(small_layout, profile, tmp_path, name="t", jobs=1, gray="luminance", assembly=True)
    entry = manifest["strips"][0]
    files = {k: tmp_path / v["path"] for k, v in entry["files"].items()}
    for mat in ("clear", "black"):
        mesh_volume = entry["materials"][mat]["mesh_volume_mm3"]
        # STEP through OCP
        shape = import_step(str(files[f"step_{mat}"]))
        assert shape.volume == pytest.approx(mesh_volume, rel=1e-4)
        # STEP through gmsh, an independent reader
        gmsh = pytest.importorskip("gmsh")
        gmsh.initialize(["-noenv"])
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add(mat)
            tags = gmsh.model.occ.importShapes(str(files[f"step_{mat}"]))
            gmsh.model.occ.synchronize()
            vol = sum(gmsh.model.occ.getMass(dim, tag) for dim, tag in tags if dim == 3)
        finally:
            gmsh.finalize()
        assert vol == pytest.approx(mesh_volume, rel=1e-4)
    # the assembly holds both materials as named parts
    text = files["step_assembly"].read_text(encoding="latin-1")
    assert profile.clear_name in text and profile.black_name in text
    total = sum(entry["materials"][m]["mesh_volume_mm3"] for m in ("clear", "black"))
    assert import_step(str(files["step_assembly"])).volume == pytest.approx(total, rel=1e-4)
    # 3MF through lib3mf: two named objects, manifold and oriented, the same volumes
    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(files["3mf"]))
    objects = model.GetMeshObjects()
    seen = {}
    while objects.MoveNext():
        obj = objects.GetCurrentMeshObject()
        assert obj.IsManifoldAndOriented()
        v = np.array([p.Coordinates[:] for p in obj.GetVertices()])
        t = np.array([tr.Indices[:] for tr in obj.GetTriangleIndices()])
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        seen[obj.GetName()] = float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6)
    groups = model.GetBaseMaterialGroups()
    assert groups.MoveNext()
    group = groups.GetCurrentBaseMaterialGroup()
    names = {group.GetName(i) for i in group.GetAllPropertyIDs()}
    assert names == {profile.clear_name, profile.black_name}
    for mat, name in (("clear", profile.clear_name), ("black", profile.black_name)):
        assert seen[name] == pytest.approx(entry["materials"][mat]["mesh_volume_mm3"], rel=1e-5)
    # manifest: hashes of real files
    import hashlib

    for v in entry["files"].values():
        assert hashlib.sha256((tmp_path / v["path"]).read_bytes()).hexdigest() == v["sha256"]
    assert (
        (tmp_path / "inspect.scad").is_file()
        and (tmp_path / "backlight.png").is_file()
        and (tmp_path / "backlight.exr").is_file()
    )
    assert json.loads((tmp_path / "manifest.json").read_text())["materials"]["black"] == profile.black_name


def test_strips_tile_without_gap_or_overlap(profile):
    layout = make_layout([[5, 5]] * 30, seed=3)
    short = dataclasses.replace(profile, max_strip_height_mm=20.0)
    fab = _fab(layout, short, gray="luminance")
    strips = fab.strips
    assert len(strips) > 2
    assert strips[0].y0 == 0.0 and strips[-1].y1 == pytest.approx(fab.geometry.depth_mm)
    for a, b in zip(strips, strips[1:]):
        assert a.y1 == b.y0 and a.row_end == b.row_start
    assert all(s.y1 - s.y0 <= 20.0 + 1e-9 for s in strips)
    meshes = [strip_meshes(fab.geometry, s, margin_boxes(fab.geometry, s), 1e-2) for s in strips]
    whole_strip = dataclasses.replace(strips[0], row_end=strips[-1].row_end, y1=strips[-1].y1, last=True)
    whole = strip_meshes(fab.geometry, whole_strip, margin_boxes(fab.geometry, whole_strip), 1e-2)
    for mat in ("clear", "black"):
        parts = [m.manifolds[mat] for m in meshes]
        assert sum(p.volume() for p in parts) == pytest.approx(whole.manifolds[mat].volume(), rel=1e-9)
        for a, b in zip(parts, parts[1:]):
            assert (a ^ b).volume() < 1e-9


def test_impossible_prints_fail_before_geometry(small_layout, profile):
    with pytest.raises(ManufacturingError, match="minimum lens width"):
        prepare(small_layout, dataclasses.replace(profile, min_lens_width_mm=2.0))
    wide = make_layout([[10] * 100], seed=1)
    with pytest.raises(ManufacturingError, match="wide, the tray holds 490 mm .* enable tiling"):
        prepare(wide, profile, tiling=False)
    long = make_layout([[5, 5]] * 200, seed=2)
    with pytest.raises(ManufacturingError, match="enable tiling"):
        prepare(long, profile, tiling=False)
    with pytest.raises(ManufacturingError, match="thicker than the profile allows"):
        prepare(small_layout, profile, max_black_mm=3.0)


def test_rotated_lenses_are_built_as_designed(small_layout, profile):
    """Lens rotation reaches the CAD: each lens is the design for its tilt towards the viewer, its
    vertex decentred over pixels that stay in its own column, and the solids stay valid."""
    from lenticad.cad.geometry import Arc
    from lenticad.solver.lenses import LensRotation

    rotation = LensRotation(40.0, 1.0)  # close viewer: tilts up to ~9 deg over this 13 mm print
    fab = _fab(small_layout, profile, model="spherical", rotation=rotation)
    upright = _fab(small_layout, profile, model="spherical")
    g = fab.geometry
    centre = g.x_pixels + small_layout.sampling.columns * profile.pixel_pitch_mm / 2
    arcs = [seg for sl in g.scanlines for face in sl.slabs[0].faces for seg in face.segments if isinstance(seg, Arc)]
    assert arcs
    tilts = set()
    for arc in arcs:
        x0, x1 = sorted((arc.x_start, arc.x_end))
        cell_centre = 0.5 * (x0 + x1)
        d = arc.design
        assert d.width_mm == pytest.approx(x1 - x0)
        assert d.rotation_deg == float(rotation.tilt_deg(cell_centre - centre))
        assert arc.x_centre - cell_centre == pytest.approx(d.decentre_mm)
        if d.rotation_deg:
            assert np.sign(d.decentre_mm) == np.sign(d.rotation_deg)
        tilts.add(d.rotation_deg)
    assert len(tilts) >= 4 and min(tilts) < 0 < max(tilts)
    # the black pixels are the same columns as in the upright print: pixels never leave their column
    for sl_r, sl_u in zip(g.scanlines, upright.geometry.scanlines):
        xs_r = sorted(
            {p[0] for f in sl_r.slabs[0].faces if f.material == "black" for s in f.segments for p in (s.p0, s.p1)}
        )
        xs_u = sorted(
            {p[0] for f in sl_u.slabs[0].faces if f.material == "black" for s in f.segments for p in (s.p0, s.p1)}
        )
        assert xs_r == xs_u
    strip = fab.strips[0]
    boxes = margin_boxes(g, strip)
    solids = strip_solids(g, strip, boxes)
    for mat in ("clear", "black"):
        assert solids[mat] and check_valid(solids[mat]) == []
    mesh = strip_meshes(g, strip, boxes, 1e-3)
    for mat in ("clear", "black"):
        assert mesh.manifolds[mat].volume() == pytest.approx(sum(s.volume for s in solids[mat]), rel=1e-4)
    assert (mesh.manifolds["clear"] ^ mesh.manifolds["black"]).volume() < 1e-9 * mesh.manifolds["clear"].volume()


def test_assembly_bytes_do_not_depend_on_the_process_history(tmp_path, small_layout, profile):
    """OCCT numbers assembly occurrences from a process-wide counter and initialises its STEP
    controllers lazily; the same solids written twice in one process give the same bytes."""
    from lenticad.cad.step_occt import write_step_assembly

    fab = _fab(small_layout, profile, model="spherical", gray="luminance")
    strip = fab.strips[0]
    boxes = margin_boxes(fab.geometry, strip)
    names = {"clear": profile.clear_name, "black": profile.black_name}
    paths = []
    for i in range(3):
        p = tmp_path / f"a{i}.step"
        write_step_assembly(p, strip_solids(fab.geometry, strip, boxes), names, "demo", pcurves=False)
        paths.append(p.read_bytes())
    assert paths[0] == paths[1] == paths[2]
    assert b"NEXT_ASSEMBLY_USAGE_OCCURRENCE('1'" in paths[0] and b"COLOUR_RGB" not in paths[0]
    coloured = tmp_path / "c.step"
    write_step_assembly(coloured, strip_solids(fab.geometry, strip, boxes), names, "demo", pcurves=False, colours=True)
    assert b"COLOUR_RGB" in coloured.read_bytes()


def _random_rows(rows: int, columns: int, seed: int) -> list[list[int]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(rows):
        row, left = [], columns
        while left:
            w = int(rng.choice([1, 2, 5, 10]))
            w = w if w <= left else 1
            row.append(w)
            left -= w
        out.append(row)
    return out


def test_prints_wider_than_the_tray_are_cut_into_interlocking_tiles(profile, tmp_path):
    """Across x a print is cut at element boundaries (no lens split, a stepped edge per scanline);
    the tiles fit the tray, abut without gap or overlap and add up to the uncut print."""
    layout = make_layout(_random_rows(3, 300, seed=7), seed=7)  # 150 mm of pixels
    small = dataclasses.replace(profile, tray_mm=(60.0, 390.0, 200.0))
    fab = _fab(layout, small, gray="luminance", model="spherical")
    g = fab.geometry
    assert g.columns == 3 and len(fab.strips) == 3 and [s.column for s in fab.strips] == [0, 1, 2]
    cuts = g.source.cuts
    assert not np.all(cuts[:, 1] == cuts[0, 1])  # stepped: the scanlines are cut at their own element boundaries
    for r in range(layout.rows):
        bounds = np.concatenate(([0], np.cumsum(layout.scanline_widths(r))))
        assert set(cuts[r]) <= set(bounds)
    whole = _fab(
        layout, dataclasses.replace(profile, tray_mm=(400.0, 390.0, 200.0)), gray="luminance", model="spherical"
    )
    assert whole.geometry.columns == 1 and whole.geometry.z_top == g.z_top
    tiles = [strip_meshes(g, s, margin_boxes(g, s), 1e-2) for s in fab.strips]
    ref = strip_meshes(whole.geometry, whole.strips[0], margin_boxes(whole.geometry, whole.strips[0]), 1e-2)
    for mat in ("clear", "black"):
        parts = [t.manifolds[mat] for t in tiles]
        # equal up to the pinch notches (a tile's cut can make a pinch the uncut print has not), whose
        # removed volume each mesh reports
        notched = sum(t.notch_volume_mm3[mat] for t in tiles) + ref.notch_volume_mm3[mat]
        assert notched < 1e-3
        gap = abs(sum(p.volume() for p in parts) - ref.manifolds[mat].volume())
        assert gap <= notched + 1e-9 * ref.manifolds[mat].volume()
        for i in range(len(parts)):
            lo, hi = parts[i].bounding_box()[0], parts[i].bounding_box()[3]
            assert hi - lo <= 60.0 + 1e-9  # fits the tray
            for j in range(i + 1, len(parts)):
                assert (parts[i] ^ parts[j]).volume() < 1e-9
    # every lens arc in a tile is a whole lens
    for s in fab.strips:
        for line in g.strip_scanlines(s):
            for face in line.slabs[0].faces:
                for seg in face.segments:
                    if isinstance(seg, Arc):
                        assert abs(seg.x_end - seg.x_start) == pytest.approx(seg.design.width_mm)
    # the B-rep of a middle tile is valid too, and lenticad's STEP of it reads back as those solids
    solids = strip_solids(g, fab.strips[1], margin_boxes(g, fab.strips[1]))
    assert solids["clear"] and check_valid(solids["clear"]) == [] and check_valid(solids["black"]) == []
    from build123d import import_step

    from lenticad.cad.step import write_step_direct

    for mat in ("clear", "black"):
        path = tmp_path / f"middle_{mat}.step"
        write_step_direct(path, g, fab.strips[1], margin_boxes(g, fab.strips[1]), mat)
        read = import_step(str(path)).solids()
        assert len(read) == len(solids[mat]) and check_valid(read) == []
        assert sum(x.volume for x in read) == pytest.approx(sum(x.volume for x in solids[mat]), rel=1e-11)


def test_the_tests_here_carry_the_cad_marker(request):
    # README: `pytest -m cad` selects tests/cad (set by tests/conftest.py)
    assert request.node.get_closest_marker("cad") is not None
