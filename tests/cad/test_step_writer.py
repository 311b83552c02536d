"""lenticad's direct STEP writer, checked from outside: OCCT reads every solid back valid, with the volume and
faces of the solid OCCT builds itself from the same profile, lens faces on the designed sag, and bytes that
do not change between writes."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lenticad.cad.brep import check_valid, strip_solids
from lenticad.cad.export import prepare
from lenticad.cad.geometry import Arc, Line, ProfileFace, margin_boxes
from lenticad.cad.step import StepFile, _segments, step_real, write_step_direct
from lenticad.solver.lenses import LensRotation

STEP_REAL = re.compile(r"^[+-]?\d+\.\d*(E[+-]?\d+)?$")  # ISO 10303-21's REAL


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_step_reals_read_back_exactly(v):
    s = step_real(v)
    assert STEP_REAL.match(s), s
    assert float(s) == v


def test_non_finite_coordinates_are_refused():
    for v in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="non-finite"):
            step_real(v)


def _read(path):
    """The solids of a STEP file, through OCCT's reader (not lenticad's code)."""
    from build123d import import_step

    return import_step(str(path)).solids()


def _fab(layout, profile, **kw):
    return prepare(layout, profile, gray="luminance", **kw)


@pytest.mark.parametrize(
    "kw",
    [
        {"image_surface": "planar"},
        {"image_surface": "patches"},
        {"image_surface": "facets"},
        {"model": "spherical", "rotation": LensRotation(40.0, 1.0)},
    ],
    ids=["planar", "patches", "facets", "rotated"],
)
def test_direct_step_reads_back_as_the_solids_occt_builds(tmp_path, small_layout, profile, kw):
    fab = _fab(small_layout, profile, **kw)
    g, strip = fab.geometry, fab.strips[0]
    boxes = margin_boxes(g, strip)
    built = strip_solids(g, strip, boxes)
    for mat in ("clear", "black"):
        path = tmp_path / f"{mat}.step"
        volume = write_step_direct(path, g, strip, boxes, mat)
        read = _read(path)
        assert len(read) == len(built[mat]) > 0
        assert check_valid(read) == []
        # solid by solid (both are written in profile order): the same volume and the same faces
        for a, b in zip(read, built[mat]):
            assert a.volume > 0
            assert a.volume == pytest.approx(b.volume, rel=1e-11, abs=1e-12)
            assert len(a.faces()) == len(b.faces())
            assert tuple(a.center()) == pytest.approx(tuple(b.center()), abs=1e-9)  # centre of mass
        assert volume == pytest.approx(sum(s.volume for s in read), rel=1e-12)


def test_lens_faces_lie_on_the_designed_sag(tmp_path, small_layout, profile):
    """Every curved face read back (a surface of linear extrusion) is the lens sag to 1e-12 mm."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_SurfaceOfExtrusion

    fab = _fab(small_layout, profile)
    g, strip = fab.geometry, fab.strips[0]
    write_step_direct(tmp_path / "clear.step", g, strip, margin_boxes(g, strip), "clear")
    arcs = [
        (slab.y0, s)
        for sl in g.scanlines
        for slab in sl.slabs
        for f in slab.faces
        for s in f.segments
        if isinstance(s, Arc)
    ]
    checked = 0
    for solid in _read(tmp_path / "clear.step"):
        for face in solid.faces():
            surf = BRepAdaptor_Surface(face.wrapped)
            if surf.GetType() != GeomAbs_SurfaceOfExtrusion:
                continue
            u0, u1 = surf.FirstUParameter(), surf.LastUParameter()
            mid = surf.Value(0.5 * (u0 + u1), 0.0)
            (arc,) = [
                a
                for y, a in arcs
                if abs(y - mid.Y()) < 1e-9 and min(a.x_start, a.x_end) < mid.X() < max(a.x_start, a.x_end)
            ]
            for u in np.linspace(u0, u1, 41):
                p = surf.Value(u, 0.0)
                assert abs(p.Z() - float(arc.z(p.X()))) < 1e-12
            checked += 1
            assert BRep_Tool.Surface_s(face.wrapped) is not None
    assert checked == len(arcs)


def test_direct_step_is_byte_identical_and_smaller_than_occts(tmp_path, small_layout, profile):
    from lenticad.cad.step_occt import write_step_plain

    fab = _fab(small_layout, profile)
    g, strip = fab.geometry, fab.strips[0]
    boxes = margin_boxes(g, strip)
    (tmp_path / "again").mkdir()
    a, b, c = tmp_path / "black.step", tmp_path / "again" / "black.step", tmp_path / "occt.step"
    write_step_direct(a, g, strip, boxes, "black")
    write_step_direct(b, g, strip, boxes, "black")
    assert a.read_bytes() == b.read_bytes()
    write_step_plain(c, strip_solids(g, strip, boxes)["black"], pcurves=False)
    assert a.stat().st_size < 0.75 * c.stat().st_size
    text = a.read_text(encoding="ascii")
    # shared geometry: one entity per direction and per point
    directions = re.findall(r"DIRECTION\('',\(([^)]*)\)\)", text)
    points = re.findall(r"CARTESIAN_POINT\('',\(([^)]*)\)\)", text)
    assert len(directions) == len(set(directions)) and len(points) == len(set(points))
    assert "2000-01-01T00:00:00" in text


def test_a_clockwise_loop_is_written_outward(tmp_path):
    """A loop given clockwise still gives a solid with outward faces (positive volume, valid)."""
    square = [(0.0, 0.0), (0.0, 1.0), (2.0, 1.0), (2.0, 0.0)]  # clockwise in x-z
    face = ProfileFace("black", tuple(Line(square[i], square[(i + 1) % 4]) for i in range(4)))
    path = tmp_path / "cw.step"
    with open(path, "w", encoding="ascii") as fh:
        step = StepFile(fh, "cw")
        volume = step.prism(_segments(face), 0.0, 3.0)
        step.close()
    (solid,) = _read(path)
    assert volume == pytest.approx(6.0) and solid.volume == pytest.approx(6.0, rel=1e-12)
    assert check_valid([solid]) == []


@pytest.mark.parametrize("stem", ["Würfel", "print's \\ back", "打印", "emoji\U0001f600"])
def test_any_name_is_written_as_iso_10303_21_text(tmp_path, stem):
    """A non-ASCII or quoting name (``--name``) is encoded as the standard says (``\\X2\\`` ... ``\\X0\\``), the
    file stays ASCII, and OCCT's reader takes it and decodes the product's name."""
    from OCP.STEPControl import STEPControl_Reader

    square = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]
    face = ProfileFace("black", tuple(Line(square[i], square[(i + 1) % 4]) for i in range(4)))
    path = tmp_path / "named.step"
    with open(path, "w", encoding="ascii") as fh:
        step = StepFile(fh, stem)
        step.prism(_segments(face), 0.0, 1.0)
        step.close()
    assert path.read_bytes().isascii()
    reader = STEPControl_Reader()
    assert int(reader.ReadFile(str(path))) == 1  # IFSelect_RetDone
    model = reader.StepModel()
    products = [
        model.Value(i)
        for i in range(1, model.NbEntities() + 1)
        if model.Value(i).DynamicType().Name() == "StepBasic_Product"
    ]
    (product,) = products
    assert product.Name().ToCString() == stem  # OCCT decodes the escapes to UTF-8
    (solid,) = _read(path)
    assert solid.volume == pytest.approx(2.0)


def test_both_materials_in_one_pass_are_the_files_written_one_by_one(tmp_path, small_layout, profile):
    from lenticad.cad.step import write_steps_direct

    fab = _fab(small_layout, profile)
    g, strip = fab.geometry, fab.strips[0]
    boxes = margin_boxes(g, strip)
    (tmp_path / "one").mkdir()
    alone = {m: write_step_direct(tmp_path / "one" / f"{m}.step", g, strip, boxes, m) for m in ("clear", "black")}
    both = write_steps_direct({m: tmp_path / f"{m}.step" for m in ("clear", "black")}, g, strip, boxes)
    assert both == alone
    for m in ("clear", "black"):
        assert (tmp_path / f"{m}.step").read_bytes() == (tmp_path / "one" / f"{m}.step").read_bytes()
    assert not list(tmp_path.glob("*.tmp.step"))


@given(
    st.lists(st.floats(-10, 10), min_size=1, max_size=14),
    st.lists(st.floats(-10, 10), min_size=1, max_size=14),
)
def test_bernstein_products_keep_the_bits_of_the_double_loop(f, g):
    # the STEP files' poles come from these products: the row-wise form must do the plain loop's operations
    from math import comb

    from lenticad.cad.brep import _bern_mul

    f, g = np.array(f), np.array(g)
    m, n = f.size - 1, g.size - 1
    plain = np.zeros(m + n + 1)
    for i in range(m + 1):
        for j in range(n + 1):
            plain[i + j] += comb(m, i) * comb(n, j) / comb(m + n, i + j) * f[i] * g[j]
    assert np.array_equal(_bern_mul(f, g), plain)
