"""A direct STEP (AP214, ISO 10303-21) writer for the print's extruded profiles.

Every printed solid is a prism: a closed profile loop in the x-z plane (lines and exact rational
Bézier lens arcs, see :mod:`lenticad.cad.brep`) swept along y. Its B-rep is known without a modeller:
per loop vertex two vertices, three edges (bottom, top, along y) and one side face (a plane, or a
surface of linear extrusion over an arc), plus the two caps. This module writes that B-rep straight
to STEP, in the entities OCCT itself writes (``MANIFOLD_SOLID_BREP`` of ``ADVANCED_FACE`` on
``PLANE`` / ``SURFACE_OF_LINEAR_EXTRUSION``, edges on ``LINE`` / rational ``B_SPLINE_CURVE``), with:

- geometry shared where it is the same: one ``DIRECTION`` and ``VECTOR`` per direction, one
  ``CARTESIAN_POINT`` per point, one ``PLANE`` per plane (pixel steps lie on a few planes: the layer
  heights and the pixel boundaries), one ``LINE`` per line, the side surface over an arc swept from its
  bottom edge's curve;
- topology shared inside a solid only (solids touch but share nothing, as OCCT's own export of the
  same prisms);
- vertices written at full precision (the shortest decimal that reads back as the same double), the
  inner control points and weights of lens arcs to 15 significant digits (the arc moves by < 1e-13 mm).

OCCT's translator (``STEPControl_Writer``) gives the same solids, but spends most of an export's time
in its transfer and writes every point, direction and surface again for every face that uses it; the
same strip comes out about half the size here, many times faster. It stays one option away
(``step_writer="occt"``), and tests read these files back with OCCT and gmsh and compare them with it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .geometry import Arc, Box, Line, PrintGeometry, ProfileFace
from .tiles import Strip

STEP_TIMESTAMP = "2000-01-01T00:00:00"  # fixed: the same solids give the same bytes
_GL_X, _GL_W = np.polynomial.legendre.leggauss(48)  # quadrature of the area under a lens arc


def step_real(value: float) -> str:
    """A float as a STEP real: the shortest decimal that reads back as the same double (``2.``, ``1.5E-07``)."""
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"STEP cannot hold the non-finite coordinate {v}")
    s = repr(v)
    if "e" in s:
        mantissa, exponent = s.split("e")
        if "." not in mantissa:
            mantissa += "."
        return f"{mantissa}E{exponent}"
    return s[:-1] if s.endswith(".0") else s


class _Segment:
    """One loop segment in x-z: end points and, for an arc, its rational Bézier poles (x, z) and weights."""

    __slots__ = ("p0", "p1", "poles", "weights", "arc")

    def __init__(self, p0, p1, poles=None, weights=None, arc: Arc | None = None):
        self.p0, self.p1, self.poles, self.weights, self.arc = p0, p1, poles, weights, arc

    def reversed(self) -> _Segment:
        if self.poles is None:
            return _Segment(self.p1, self.p0)
        return _Segment(self.p1, self.p0, self.poles[::-1], self.weights[::-1], self.arc)

    def minus_z_dx(self, z_ref: float) -> float:
        """``-∫ (z - z_ref) dx`` along the segment (its share of the loop's area by Green's theorem)."""
        (x0, z0), (x1, z1) = self.p0, self.p1
        if self.arc is None:
            return -0.5 * ((z0 - z_ref) + (z1 - z_ref)) * (x1 - x0)
        half = 0.5 * (x1 - x0)
        xs = 0.5 * (x0 + x1) + half * _GL_X
        return -half * float(np.dot(_GL_W, self.arc.z(xs) - z_ref))


def _segments(face: ProfileFace) -> list[_Segment]:
    from .brep import arc_poles

    out = []
    for s in face.segments:
        if isinstance(s, Line):
            out.append(_Segment(tuple(map(float, s.p0)), tuple(map(float, s.p1))))
        else:
            pts, wts = arc_poles(s)
            p0, p1 = s.p0, s.p1
            pts[0], pts[-1] = p0, p1  # the end poles are the segment's exact end points (as the B-rep)
            out.append(_Segment(p0, p1, [tuple(map(float, p)) for p in pts], [float(w) for w in wts], s))
    return out


def loop_area_mm2(segments: list[_Segment]) -> float:
    """Signed area (mm²) of a closed loop in x-z, positive counter-clockwise (x right, z up)."""
    z_ref = min(min(s.p0[1], s.p1[1]) for s in segments)  # heights about the lowest: no cancellation
    return float(sum(s.minus_z_dx(z_ref) for s in segments))


def _box_segments(box: Box) -> list[_Segment]:
    (x0, _, z0), (x1, _, z1) = box.lo, box.hi
    pts = [(x0, z0), (x1, z0), (x1, z1), (x0, z1)]
    return [_Segment(tuple(map(float, pts[i])), tuple(map(float, pts[(i + 1) % 4]))) for i in range(4)]


def step_string(text: str) -> str:
    """``text`` as the inside of an ISO 10303-21 string literal (plain ASCII on the page): ``'`` and ``\\`` doubled,
    other characters outside printable ASCII as ``\\X2\\`` UTF-16 hex (``\\X4\\`` beyond the BMP) ... ``\\X0\\``
    (ISO 10303-21, 6.4.3), so any ``--name`` makes a file every STEP reader takes."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch in "'\\":
            out.append(ch * 2)
        elif 32 <= code < 127:
            out.append(ch)
        elif code <= 0xFFFF:
            out.append(f"\\X2\\{code:04X}\\X0\\")
        else:
            out.append(f"\\X4\\{code:08X}\\X0\\")
    return "".join(out)


class StepFile:
    """An AP214 part file of prisms, streamed to ``fh`` (entity ids in writing order, references backward)."""

    def __init__(self, fh, stem: str, flush_every: int = 1 << 16):
        self.fh = fh
        self.stem = stem
        self.buf: list[str] = []
        self.flush_every = flush_every
        self.n = 0
        self.solids: list[int] = []
        self._real: dict[float, str] = {}
        self._points: dict[tuple, int] = {}
        self._poles: dict[str, int] = {}
        self._dirs: dict[tuple, int] = {}
        self._vectors: dict[int, int] = {}  # by direction id
        self._planes: dict[tuple, int] = {}
        self._lines: dict[tuple, int] = {}
        self._curves: dict[tuple, int] = {}
        self._header()

    # -- records ---------------------------------------------------------------------------------
    def add(self, text: str) -> int:
        """Write one entity instance (its text without id or ``;``); returns its id."""
        self.n += 1
        self.buf.append(f"#{self.n}={text};\n")
        if len(self.buf) >= self.flush_every:
            self.fh.write("".join(self.buf))
            self.buf.clear()
        return self.n

    def r(self, v: float) -> str:
        """``v`` as a STEP real (:func:`step_real`, cached: coordinates repeat)."""
        s = self._real.get(v)
        if s is None:
            s = self._real[v] = step_real(v)
        return s

    def point(self, p: tuple[float, float, float]) -> int:
        """The id of the ``CARTESIAN_POINT`` at ``p`` (mm), written once per point."""
        i = self._points.get(p)
        if i is None:
            r = self.r
            i = self._points[p] = self.add(f"CARTESIAN_POINT('',({r(p[0])},{r(p[1])},{r(p[2])}))")
        return i

    def pole(self, p: tuple[float, float, float]) -> int:
        """An inner control point of a lens arc, to 15 significant digits: it moves the arc by < 1e-13 mm
        (OCCT writes 13 digits); the arc's end points are its vertices, written exactly."""
        x, z = step_real(float(f"{p[0]:.15g}")), step_real(float(f"{p[2]:.15g}"))
        text = f"CARTESIAN_POINT('',({x},{self.r(p[1])},{z}))"  # y exact: the arc stays in its plane
        i = self._poles.get(text)
        if i is None:
            i = self._poles[text] = self.add(text)
        return i

    def direction(self, d: tuple[float, float, float]) -> int:
        """The id of the ``DIRECTION`` ``d`` (a unit vector), written once per direction."""
        d = tuple(0.0 if c == 0 else c for c in d)  # -0. and 0. are one direction
        i = self._dirs.get(d)
        if i is None:
            r = self.r
            i = self._dirs[d] = self.add(f"DIRECTION('',({r(d[0])},{r(d[1])},{r(d[2])}))")
        return i

    def vector(self, d: tuple[float, float, float]) -> int:
        """The id of the unit ``VECTOR`` along ``d``, written once per direction."""
        di = self.direction(d)
        i = self._vectors.get(di)
        if i is None:
            i = self._vectors[di] = self.add(f"VECTOR('',#{di},1.)")
        return i

    def line(self, p: tuple[float, float, float], d: tuple[float, float, float]) -> int:
        """The infinite line through ``p`` along unit ``d``; lines already written are reused by their
        foot point on the plane through the origin normal to ``d`` (exact for axis directions)."""
        if d == (0.0, 1.0, 0.0):
            key = ("y", p[0], p[2])
        elif d[1] == 0.0 and d[2] == 0.0:
            key = ("x", d[0], p[1], p[2])
        elif d[0] == 0.0 and d[1] == 0.0:
            key = ("z", d[2], p[0], p[1])
        else:
            key = ("p", p, d)
        i = self._lines.get(key)
        if i is None:
            i = self._lines[key] = self.add(f"LINE('',#{self.point(p)},#{self.vector(d)})")
        return i

    def plane(self, normal: tuple[float, float, float], p: tuple[float, float, float], ref) -> int:
        """A plane through ``p`` with unit ``normal`` (shared by every face on it with that normal)."""
        offset = normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2]
        axis_aligned = sum(c != 0.0 for c in normal) == 1
        key = (normal, offset) if axis_aligned else (normal, p)
        i = self._planes.get(key)
        if i is None:
            ax = self.add(f"AXIS2_PLACEMENT_3D('',#{self.point(p)},#{self.direction(normal)},#{self.direction(ref)})")
            i = self._planes[key] = self.add(f"PLANE('',#{ax})")
        return i

    def bezier(self, poles: list[tuple[float, float]], weights: list[float], y: float) -> int:
        """The id of the rational Bézier with ``poles`` (x, z) and ``weights`` in the plane ``y`` (a one-span
        ``B_SPLINE_CURVE``, as OCCT writes it), written once per curve."""
        key = (y, tuple(poles), tuple(weights))
        i = self._curves.get(key)
        if i is None:
            deg = len(poles) - 1
            ids = ",".join(
                f"#{self.point((x, y, z)) if k in (0, deg) else self.pole((x, y, z))}" for k, (x, z) in enumerate(poles)
            )
            w = ",".join(step_real(float(f"{v:.15g}")) for v in weights)
            i = self._curves[key] = self.add(
                f"(BOUNDED_CURVE()B_SPLINE_CURVE({deg},({ids}),.UNSPECIFIED.,.F.,.F.)"
                f"B_SPLINE_CURVE_WITH_KNOTS(({deg + 1},{deg + 1}),(0.,1.),.PIECEWISE_BEZIER_KNOTS.)"
                f"CURVE()GEOMETRIC_REPRESENTATION_ITEM()RATIONAL_B_SPLINE_CURVE(({w}))REPRESENTATION_ITEM(''))"
            )
        return i

    # -- a prism -----------------------------------------------------------------------------------
    def prism(self, segments: list[_Segment], y0: float, y1: float) -> float:
        """Write the solid swept by a closed loop from ``y0`` to ``y1``; returns its volume (mm³)."""
        area = loop_area_mm2(segments)
        if area < 0:
            segments = [s.reversed() for s in reversed(segments)]
            area = -area
        n = len(segments)
        add = self.add
        bottom = [(s.p0[0], y0, s.p0[1]) for s in segments]
        top = [(s.p0[0], y1, s.p0[1]) for s in segments]
        vb = [add(f"VERTEX_POINT('',#{self.point(p)})") for p in bottom]
        vt = [add(f"VERTEX_POINT('',#{self.point(p)})") for p in top]
        y_dir = (0.0, 1.0, 0.0)
        side = [add(f"EDGE_CURVE('',#{vb[i]},#{vt[i]},#{self.line(bottom[i], y_dir)},.T.)") for i in range(n)]
        eb, et, curves_b, dirs = [], [], [], []
        for i, s in enumerate(segments):
            j = (i + 1) % n
            d = None
            if s.poles is None:
                dx, dz = s.p1[0] - s.p0[0], s.p1[1] - s.p0[1]
                length = math.hypot(dx, dz)
                d = (dx / length, 0.0, dz / length)
                cb, ct = self.line(bottom[i], d), self.line(top[i], d)
            else:
                cb, ct = self.bezier(s.poles, s.weights, y0), self.bezier(s.poles, s.weights, y1)
            curves_b.append(cb)
            dirs.append(d)
            eb.append(add(f"EDGE_CURVE('',#{vb[i]},#{vb[j]},#{cb},.T.)"))
            et.append(add(f"EDGE_CURVE('',#{vt[i]},#{vt[j]},#{ct},.T.)"))
        faces = []

        def face(oriented: Iterable[tuple[int, bool]], surface: int, same_sense: bool) -> None:
            oes = [add(f"ORIENTED_EDGE('',*,*,#{e},{'.T.' if fwd else '.F.'})") for e, fwd in oriented]
            loop = add(f"EDGE_LOOP('',({','.join(f'#{i}' for i in oes)}))")
            bound = add(f"FACE_BOUND('',#{loop},.T.)")
            faces.append(add(f"ADVANCED_FACE('',(#{bound}),#{surface},{'.T.' if same_sense else '.F.'})"))

        x_dir = (1.0, 0.0, 0.0)
        # the caps: y0 faces -y (the loop is counter-clockwise seen from there), y1 faces +y
        face([(e, True) for e in eb], self.plane((0.0, -1.0, 0.0), bottom[0], x_dir), True)
        face([(e, False) for e in reversed(et)], self.plane(y_dir, top[0], x_dir), True)
        for i in range(n):
            j = (i + 1) % n
            loop = [(side[i], True), (et[i], True), (side[j], False), (eb[i], False)]
            d = dirs[i]
            if d is not None:
                normal = (d[2], 0.0, -d[0])  # outward: right of the direction of travel
                face(loop, self.plane(normal, bottom[i], y_dir), True)
            else:
                # S(u, v) = C(u) + v y: its normal C' x y points left of the travel, inward
                surface = add(f"SURFACE_OF_LINEAR_EXTRUSION('',#{curves_b[i]},#{self.vector(y_dir)})")
                face(loop, surface, False)
        shell = add(f"CLOSED_SHELL('',({','.join(f'#{f}' for f in faces)}))")
        self.solids.append(add(f"MANIFOLD_SOLID_BREP('',#{shell})"))
        return area * (y1 - y0)

    # -- file frame --------------------------------------------------------------------------------
    def _header(self) -> None:
        stem = step_string(self.stem)
        self.fh.write(
            "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('lenticad print part'),'2;1');\n"
            f"FILE_NAME('{stem}','{STEP_TIMESTAMP}',(''),(''),'lenticad STEP writer','lenticad','');\n"
            "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n"
        )
        add = self.add
        add("APPLICATION_CONTEXT('core data for automotive mechanical design processes')")  # 1
        add("APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#1)")  # 2
        add("PRODUCT_CONTEXT('',#1,'mechanical')")  # 3
        add(f"PRODUCT('{stem}','{stem}','',(#3))")  # 4
        add("PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#4))")  # 5
        add("PRODUCT_DEFINITION_FORMATION('','',#4)")  # 6
        add("PRODUCT_DEFINITION_CONTEXT('part definition',#1,'design')")  # 7
        add("PRODUCT_DEFINITION('design','',#6,#7)")  # 8
        add("PRODUCT_DEFINITION_SHAPE('','',#8)")  # 9
        add("(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.MILLI.,.METRE.))")  # 10
        add("(NAMED_UNIT(*)PLANE_ANGLE_UNIT()SI_UNIT($,.RADIAN.))")  # 11
        add("(NAMED_UNIT(*)SI_UNIT($,.STERADIAN.)SOLID_ANGLE_UNIT())")  # 12
        add("UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#10,'distance_accuracy_value','confusion accuracy')")
        self.context = add(
            "(GEOMETRIC_REPRESENTATION_CONTEXT(3)GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#13))"
            "GLOBAL_UNIT_ASSIGNED_CONTEXT((#10,#11,#12))"
            "REPRESENTATION_CONTEXT('Context #1','3D Context with UNIT and UNCERTAINTY'))"
        )
        origin = self.point((0.0, 0.0, 0.0))
        self.placement = add(
            f"AXIS2_PLACEMENT_3D('',#{origin},#{self.direction((0.0, 0.0, 1.0))},#{self.direction((1.0, 0.0, 0.0))})"
        )

    def close(self) -> None:
        """Write the shape representation of every solid and the file's end."""
        items = ",".join(f"#{i}" for i in [self.placement, *self.solids])
        rep = self.add(f"ADVANCED_BREP_SHAPE_REPRESENTATION('',({items}),#{self.context})")
        self.add(f"SHAPE_DEFINITION_REPRESENTATION(#9,#{rep})")
        self.fh.write("".join(self.buf))
        self.buf.clear()
        self.fh.write("ENDSEC;\nEND-ISO-10303-21;\n")


def write_step_direct(path: Path, geom: PrintGeometry, strip: Strip, boxes: list[Box], material: str) -> float:
    """One material's solids of a strip as a STEP file, written directly; returns their volume (mm³)."""
    return write_steps_direct({material: path}, geom, strip, boxes)[material]


def write_steps_direct(paths: dict[str, Path], geom: PrintGeometry, strip: Strip, boxes: list[Box]) -> dict[str, float]:
    """Each material's solids of a strip as its STEP file (``paths``: material -> file), written directly in one
    pass over the strip's cross-sections (each file as :func:`write_step_direct` writes it alone, byte for byte);
    returns each material's volume (mm³)."""
    from contextlib import ExitStack

    from ..output import published

    volume = dict.fromkeys(paths, 0.0)
    with ExitStack() as stack:
        steps = {}
        for mat, path in paths.items():
            tmp = stack.enter_context(published(path, path.with_suffix(".tmp.step")))
            fh = stack.enter_context(open(tmp, "w", encoding="ascii", newline="\n"))
            steps[mat] = StepFile(fh, path.stem)
        for line in geom.strip_scanlines(strip):
            for slab in line.slabs:
                for face in slab.faces:
                    if face.material in steps:
                        volume[face.material] += steps[face.material].prism(_segments(face), slab.y0, slab.y1)
        for box in boxes:
            if box.material in steps:
                volume[box.material] += steps[box.material].prism(_box_segments(box), box.lo[1], box.hi[1])
        for step in steps.values():
            step.close()
    return volume
