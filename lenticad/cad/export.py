"""Files for the printer and for inspection, per strip, plus a manifest.

Per tile ``NN`` (a strip along y, or with a print wider than the tray a strip of one tile column):
``<name>_tNN_clear.step`` and ``<name>_tNN_black.step`` (exact B-rep, one solid per
face-extrusion, abutting exactly), ``<name>_tNN_assembly.step`` (both, as named parts (coloured with
``assembly_colours``),
for FreeCAD), ``<name>_tNN.3mf`` (two mesh objects with base materials named after the resins, for
the printer software), and ``<name>_tNN_clear.stl`` / ``<name>_tNN_black.stl`` (one object each, for
OpenSCAD, which unions the objects of a multi-object 3MF and would merge the materials). Then
``inspect.scad`` (imports every STL in its colour), the approximated-colour backlight
(``backlight.png``/``.exr``) and ``manifest.json`` (files with sha256, materials, volumes, bounding
boxes, triangle counts, tolerances). Strips are built and written in parallel processes.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ManufacturingError, ParameterError
from ..kinds import StepWriter
from ..kinds import names as kind_names
from ..layout import NO_LENS_WIDTH, Layout
from ..output import atomic_write_bytes, published
from ..solver.lenses import lens_designs
from .geometry import BLACK, CLEAR, PrintGeometry, build_geometry, margin_boxes
from .tiles import Strip, plan_strips

COLOURS = {CLEAR: (0.80, 0.90, 1.00, 0.45), BLACK: (0.08, 0.08, 0.08, 1.0), "print": (0.6, 0.6, 0.6, 1.0)}
#: 2: every lens design in full (``lens_designs``) and the backlight's physical size (``backlight``); no run times.
MANIFEST_SCHEMA_VERSION = 2
STEP_TIMESTAMP = "2000-01-01T00:00:00"  # fixed, so exports are byte-for-byte reproducible


@dataclass
class Fabrication:
    """Everything decided before geometry is built."""

    geometry: PrintGeometry
    strips: list[Strip]
    designs: dict
    thickness_bins: np.ndarray
    thickness_report: Any
    gray: np.ndarray


def prepare(
    layout: Layout,
    profile,
    *,
    model: str = "aspheric",
    image_surface: str = "planar",
    gray: str = "color2gray",
    max_black_mm: float | None = None,
    tiling: bool = True,
    rotation=None,
    progress: Callable[[int, int], None] | None = None,
    black_lift: float = 0.0,
) -> Fabrication:
    """Check that the profile can make the layout, then compute gray, thickness, designs, geometry, strips.

    Raises a clear error before any geometry is built when a lens is narrower than the printer's
    minimum, black would be thicker than allowed, or the print does not fit the tray. With
    ``rotation`` (a :class:`~lenticad.solver.lenses.LensRotation`) every lens is designed for its
    tilt towards the viewer; ``progress(done, total)`` follows those designs.
    """
    from ..fabricate.gray import GRAY_METHODS, print_thickness_mm

    s = layout.sampling
    if s.pixel_pitch_mm is not None and abs(s.pixel_pitch_mm - profile.pixel_pitch_mm) > 1e-12:
        raise ParameterError(
            f"layout pixels are {s.pixel_pitch_mm} mm, profile {profile.name} prints {profile.pixel_pitch_mm} mm"
        )
    if s.scanline_height_mm is not None and abs(s.scanline_height_mm - profile.scanline_height_mm) > 1e-12:
        raise ParameterError(
            f"layout scanlines are {s.scanline_height_mm} mm, profile {profile.name} prints "
            f"{profile.scanline_height_mm} mm"
        )
    narrow = sorted({int(w) for w in np.unique(layout.widths)} - {NO_LENS_WIDTH})
    too_small = [w for w in narrow if w * profile.pixel_pitch_mm < profile.min_lens_width_mm - 1e-12]
    if too_small:
        raise ManufacturingError(
            f"layout uses lenses of {[w * profile.pixel_pitch_mm for w in too_small]} mm, narrower than the printer's "
            f"minimum lens width {profile.min_lens_width_mm:g} mm (profile [lenses] min_width_mm)"
        )
    black_max = profile.black_max_thickness_mm if max_black_mm is None else float(max_black_mm)
    if not black_max > 0:  # also NaN
        raise ManufacturingError(
            f"`max_black_mm` {black_max:g}: expected a thickness > 0 mm (no black at all makes no gray; "
            f"at most {profile.black_max_thickness_mm:g} mm, the profile's)"
        )
    if black_max > profile.black_max_thickness_mm + 1e-12:
        raise ManufacturingError(
            f"`max_black_mm` {black_max:g}: black thicker than the profile allows "
            f"({profile.black_max_thickness_mm:g} mm)"
        )
    width = 2 * profile.margin_mm + s.columns * profile.pixel_pitch_mm
    if not tiling and width > profile.tray_mm[0] + 1e-9:
        raise ManufacturingError(
            f"print is {width:g} mm wide, the tray holds {profile.tray_mm[0]:g} mm (profile [printer] tray_mm); "
            "enable tiling to print it in tiles"
        )
    depth = 2 * profile.margin_mm + s.rows * profile.scanline_height_mm
    if not tiling and depth > profile.tray_mm[1] + 1e-9:
        raise ManufacturingError(
            f"print is {depth:g} mm long, the tray holds {profile.tray_mm[1]:g} mm; enable tiling to print it in strips"
        )
    if gray not in GRAY_METHODS:
        raise ParameterError(f"`gray`: expected one of {', '.join(GRAY_METHODS)}, got {gray!r}")
    g, t, report = print_thickness_mm(layout.pixels, layout.values, profile, method=gray, max_thickness_mm=black_max)
    designs = lens_designs(layout, profile, model=model, image_surface=image_surface)
    geom = build_geometry(
        layout,
        designs,
        t,
        profile,
        max_black_mm=report.max_thickness_mm,
        rotation=rotation,
        progress=progress,
        black_lift=check_black_lift(black_lift),
    )
    strips = plan_strips(geom, profile, tiling=tiling)
    return Fabrication(geom, strips, designs, t, report, g)


def check_black_lift(black_lift) -> float:
    """``black_lift`` as a float in [0, 1], or a one-line :class:`ParameterError` naming it."""
    try:
        f = float(black_lift)
    except (TypeError, ValueError):
        f = math.nan
    if not 0.0 <= f <= 1.0:  # also NaN
        raise ParameterError(
            f"`black_lift`: expected the part of each lens pixel's black raised into the lens body, 0 to 1, "
            f"got {black_lift!r}"
        )
    return f


# --------------------------------------------------------------------------- writers


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _set_mesh(wrapper, obj, vertices: np.ndarray, triangles: np.ndarray) -> None:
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
        obj = model.AddMeshObject()
        obj.SetName(names[mat])
        _set_mesh(w, obj, verts, tris)
        obj.SetObjectLevelProperty(group.GetResourceID(), idx)
        obj.SetUUID(ident(path.name, mat))
        item = model.AddBuildItem(obj, w.GetIdentityTransform())
        item.SetUUID(ident(path.name, mat, "item"))
    # 3MF holds decimal text, which lib3mf formats up to ~1 float32 step off at any precision: the meshes'
    # vertices are kept 4 steps apart (cad.sweep.mesh_grid_mm), so no two are read back as one
    with published(path, path.with_suffix(path.suffix + ".tmp")) as tmp:
        model.QueryWriter(fmt).WriteToFile(str(tmp))


def _bbox(verts: np.ndarray) -> list[list[float]]:
    return [verts.min(axis=0).tolist(), verts.max(axis=0).tolist()] if len(verts) else [[0, 0, 0], [0, 0, 0]]


def compress_step(path: Path) -> Path:
    """Gzip ``path`` (a written ``.step``) into ``.stpZ`` beside it (FreeCAD's compressed STEP) and
    remove the ``.step``. The gzip header carries no name or time: the same STEP gives the same bytes."""
    import gzip
    import shutil as _shutil

    target = path.with_suffix(".stpZ")
    with published(target, target.with_name(f".{target.name}.tmp")) as tmp:
        with open(path, "rb") as src, open(tmp, "wb") as raw:
            with gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=6, mtime=0) as gz:
                _shutil.copyfileobj(src, gz, 1 << 22)
    path.unlink()
    return target


def write_step_plain(path: Path, solids, *, pcurves: bool) -> None:
    """One material's solids as a STEP file with OCCT's plain writer (no XDE document: faster)."""
    from build123d import Compound
    from OCP.Interface import Interface_Static
    from OCP.Message import Message, Message_Gravity
    from OCP.STEPControl import STEPControl_StepModelType, STEPControl_Writer

    for printer in Message.DefaultMessenger_s().Printers():  # OCCT's translation statistics stay off stdout
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.TCollection import TCollection_HAsciiString

    writer = STEPControl_Writer()
    Interface_Static.SetIVal_s("write.surfacecurve.mode", int(pcurves))
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    # one product holding every solid (not a sub-assembly per solid, which OCCT would name after a
    # per-process counter), named after the file
    Interface_Static.SetIVal_s("write.step.assembly", 0)
    Interface_Static.SetCVal_s("write.step.product.name", path.stem)
    writer.Transfer(Compound(solids).wrapped, STEPControl_StepModelType.STEPControl_AsIs)
    header = APIHeaderSection_MakeHeader(writer.Model())
    header.SetName(TCollection_HAsciiString(path.stem))
    header.SetTimeStamp(TCollection_HAsciiString(STEP_TIMESTAMP))  # the same inputs give the same bytes
    with published(path, path.with_suffix(".tmp.step")) as tmp:
        if int(writer.Write(str(tmp))) != 1:  # IFSelect_RetDone
            raise OSError(f"cannot write {path}")
        _drop_session_counter(tmp, path.stem)


def _drop_session_counter(path: Path, stem: str) -> None:
    """OCCT appends a per-process translation counter to the product name ('stem 3'); remove it so
    the same solids give the same bytes in any process. Only the file's head is rewritten."""
    import re
    import shutil as _shutil

    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
        pattern = re.compile(
            rb"PRODUCT\('" + re.escape(stem.encode()) + rb" \d+','" + re.escape(stem.encode()) + rb" \d+'"
        )
        fixed = pattern.sub(b"PRODUCT('" + stem.encode() + b"','" + stem.encode() + b"'", head, count=1)
        if fixed == head:
            return
        out = path.with_suffix(".fix")
        try:
            with open(out, "wb") as dst:
                dst.write(fixed)
                _shutil.copyfileobj(fh, dst, 1 << 22)
        except BaseException:
            out.unlink(missing_ok=True)
            raise
    os.replace(out, path)


def _init_step_controllers() -> None:
    """Initialise OCCT's STEP controllers before any writer exists. build123d initialises them only
    after creating its writer, so the first assembly a process writes would carry its colours in a
    different structure from every later one (same model, other bytes)."""
    from OCP.IGESControl import IGESControl_Controller
    from OCP.STEPCAFControl import STEPCAFControl_Controller
    from OCP.STEPControl import STEPControl_Controller

    STEPCAFControl_Controller.Init_s()
    STEPControl_Controller.Init_s()
    IGESControl_Controller.Init_s()


def _renumber_occurrences(src: Path, dst: Path) -> None:
    """Copy a STEP file, numbering its NEXT_ASSEMBLY_USAGE_OCCURRENCE ids 1, 2, ... in file order.

    OCCT takes those ids from a counter that lives as long as the process, so the same assembly
    written by another process (or after other assemblies) would differ in them, and in where
    OCCT wrapped those records' lines (a longer id moves the break). Each such record is written
    back on one line. Streamed in chunks cut after whole records, so memory stays small.
    """
    import re

    pattern = re.compile(rb"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('\d+'([^;]*);", re.DOTALL)
    count = 0

    def number(match) -> bytes:
        nonlocal count
        count += 1
        rest = re.sub(rb"\r?\n[ \t]*", b"", match.group(1))
        return b"NEXT_ASSEMBLY_USAGE_OCCURRENCE('%d'" % count + rest + b";"

    with open(src, "rb") as fin, open(dst, "wb") as fout:
        rest = b""
        while True:
            chunk = fin.read(1 << 22)
            if not chunk:
                fout.write(pattern.sub(number, rest))
                break
            chunk = rest + chunk
            cut = chunk.rfind(b";\n") + 2
            if cut == 1:  # no record ends in this chunk yet
                rest = chunk
                continue
            fout.write(pattern.sub(number, chunk[:cut]))
            rest = chunk[cut:]


def write_step_assembly(
    path: Path, solids: dict, names: dict, stem: str, *, pcurves: bool, colours: bool = False
) -> None:
    """Both materials as named parts of one assembly STEP (build123d's XDE writer).

    Without ``colours`` the bytes depend only on the solids: not on the process, nor on what it
    wrote before. With them, OCCT writes the colour styles in the order of a hash map keyed by
    memory addresses, so the same model comes out in a different entity order from run to run
    (same content, other bytes); the per-material files and the 3MF carry the materials anyway.
    """
    from build123d import Color, Compound, export_step

    _init_step_controllers()
    parts = [Compound(solids[m], label=names[m], color=Color(*COLOURS[m]) if colours else None) for m in (CLEAR, BLACK)]
    raw = path.with_suffix(".raw.step")
    try:
        with published(path, path.with_suffix(".tmp.step")) as tmp:
            export_step(Compound(children=parts, label=stem), str(raw), write_pcurves=pcurves, timestamp=STEP_TIMESTAMP)
            _renumber_occurrences(raw, tmp)
    finally:
        raw.unlink(missing_ok=True)


def export_part(job: dict) -> dict:
    """One task of a strip (runs in a worker process): ``part`` is ``mesh`` (3MF and STLs) or
    ``step`` (both materials' STEP files and the assembly). Returns its piece of the manifest entry."""
    from .brep import strip_solids
    from .mesh import strip_meshes
    from .step import write_steps_direct
    from .sweep import mesh_volume

    geom: PrintGeometry = job["geometry"]
    strip: Strip = job["strip"]
    part = job["part"]
    out = Path(job["out_dir"])
    stem = f"{job['name']}_t{strip.index:02d}"
    names = job["names"]
    boxes = margin_boxes(geom, strip)
    files: dict[str, Path] = {}
    result: dict[str, Any] = {"timings_s": {}}
    t0 = time.perf_counter()
    if part == "mesh":
        mesh = strip_meshes(geom, strip, boxes, job["tolerance_mm"], whole=True)
        arrays = mesh.arrays
        assert arrays is not None  # strip_meshes fills them
        result["timings_s"]["mesh_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        files["3mf"] = out / f"{stem}.3mf"
        write_3mf(files["3mf"], {mat: arrays[mat] for mat in (CLEAR, BLACK)}, names)
        for mat in (CLEAR, BLACK):
            files[f"stl_{mat}"] = out / f"{stem}_{mat}.stl"
            write_3mf(files[f"stl_{mat}"], {mat: arrays[mat]}, names, fmt="stl")
        # both materials as one solid, for inspection only (OpenSCAD's F6 cannot union the two touching
        # meshes itself: CGAL fails on them); its volume is the sum of the two (up to its own pinch notches)
        files["stl_print"] = out / f"{stem}_print.stl"
        write_3mf(files["stl_print"], {"print": arrays["print"]}, {**names, "print": "print (inspection)"}, fmt="stl")
        result["timings_s"]["3mf_stl_s"] = time.perf_counter() - t0
        result["materials"] = {
            mat: {
                "name": names[mat],
                "mesh_volume_mm3": mesh_volume(*arrays[mat]),
                "triangles": int(len(arrays[mat][1])),
                "bounding_box_mm": _bbox(arrays[mat][0]),
            }
            for mat in (CLEAR, BLACK)
        }
        result["chordal_deviation_mm"] = mesh.deviation_mm
        result["pinch_notches"] = mesh.pinches  # where scanlines only touched along an edge (see cad.sweep)
        result["mesher"] = mesh.mesher  # per mesh: "sweep" (built from the profiles) or "boolean" (fallback)
        if mesh.fallback_reasons:
            result["mesher_fallback"] = mesh.fallback_reasons  # per boolean mesh, why the sweep did not close
    else:  # "step": both materials' STEP files, then the assembly
        occt = job.get("step_writer", "lenticad") == "occt"
        solids: dict = {}
        if occt or job["assembly"]:  # OCCT's translators need the solids built (once for all three files)
            solids = strip_solids(geom, strip, boxes)
            result["timings_s"]["brep_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
        volumes = {}
        for mat in (CLEAR, BLACK):
            files[f"step_{mat}"] = out / f"{stem}_{mat}.step"
        if occt:
            for mat in (CLEAR, BLACK):
                write_step_plain(files[f"step_{mat}"], solids[mat], pcurves=job["pcurves"])
                volumes[mat] = float(sum(x.volume for x in solids[mat]))
        else:  # both files in one pass over the cross-sections
            volumes = write_steps_direct({mat: files[f"step_{mat}"] for mat in (CLEAR, BLACK)}, geom, strip, boxes)
        for mat in (CLEAR, BLACK):
            if job.get("step_compress"):
                files[f"step_{mat}"] = compress_step(files[f"step_{mat}"])
        result["step_volume_mm3"] = volumes
        if job["assembly"]:
            files["step_assembly"] = out / f"{stem}_assembly.step"
            write_step_assembly(
                files["step_assembly"],
                solids,
                names,
                stem,
                pcurves=job["pcurves"],
                colours=job.get("assembly_colours", False),
            )
            if job.get("step_compress"):
                files["step_assembly"] = compress_step(files["step_assembly"])
        result["timings_s"]["step_s"] = time.perf_counter() - t0
    result["files"] = {k: {"path": p.name, "bytes": p.stat().st_size, "sha256": _sha256(p)} for k, p in files.items()}
    from ..executors import peak_rss_mb

    result["peak_rss_mb"] = peak_rss_mb()  # of the process that ran it
    # the record that this task is done (written last, atomically): a resumed export skips it
    result["fingerprint"] = job.get("fingerprint")
    done = out / ".parts" / f"{stem}_{part}.json"
    done.parent.mkdir(exist_ok=True)
    atomic_write_bytes(done, json.dumps(result).encode("utf-8"))
    return result


def _warm_meshing_meanwhile(map_tasks, todo: list[dict], profile, gray: str):
    """On a cold start, compile the meshing kernels here (a thread of this process) while the local workers
    write the STEP files, which need none: the workers then load them from numba's cache when they reach their
    mesh tasks, instead of each compiling them at once (on the train-scale print, two workers compiled for
    about 12 s each). Returns the thread, or None when there is nothing to gain (kernels cached, one worker or
    another executor, no STEP task first)."""
    from ..executors import ProcessPool

    if not (isinstance(map_tasks, ProcessPool) and map_tasks.workers > 1 and todo and todo[0]["part"] == "step"):
        return None
    if not any(t["part"] == "mesh" for t in todo):
        return None
    from .warmup import meshing_kernels_cached, warm_up_meshing

    if meshing_kernels_cached():
        return None
    import threading

    def warm() -> None:
        try:
            warm_up_meshing(profile, gray=gray)
        except Exception:  # noqa: BLE001 - a failed warm-up costs time, not results: the workers compile instead
            pass

    thread = threading.Thread(target=warm, name="lenticad-warm-meshing", daemon=True)
    thread.start()
    return thread


def export_fingerprint(layout: Layout, profile, options: dict) -> str:
    """sha256 of everything an export's files depend on: the layout's arrays, the profile and the options."""
    h = hashlib.sha256()
    for a in (layout.widths, layout.row_offsets, layout.pixels):
        arr = np.ascontiguousarray(a)
        h.update(str((arr.dtype.str, arr.shape)).encode())
        h.update(arr.tobytes())
    h.update(
        json.dumps(
            {"values": layout.values, "profile": profile.to_dict(), "options": options}, sort_keys=True, default=str
        ).encode()
    )
    return h.hexdigest()


def finished_part(out: Path, name: str, strip_index: int, part: str, fingerprint: str | None = None) -> dict | None:
    """The recorded result of a task a previous (interrupted) export finished, if it was made from the same
    layout, profile and options (``fingerprint``) and its files are intact (size and sha256); else None,
    with a warning saying why it is redone."""
    import warnings

    done = out / ".parts" / f"{name}_t{strip_index:02d}_{part}.json"
    if not done.is_file() or done.is_symlink():
        return None
    try:
        result = json.loads(done.read_text())
    except (OSError, ValueError):
        return None
    label = f"tile {strip_index} ({part})"
    if fingerprint is not None and result.get("fingerprint") != fingerprint:
        warnings.warn(
            f"`resume`: {label} in {out} was made from another layout, profile or options; redoing it", stacklevel=2
        )
        return None
    for f in result.get("files", {}).values():
        path = out / f["path"]
        if path.is_symlink() or not path.is_file() or path.stat().st_size != f["bytes"] or _sha256(path) != f["sha256"]:
            warnings.warn(f"`resume`: {label}: {f['path']} is missing or changed; redoing it", stacklevel=2)
            return None
    return result


def indexed_export_part(job: dict) -> tuple[int, dict]:
    """:func:`export_part` tagged with the task's index (executors may return results in any order)."""
    return job["_index"], export_part(job)


def _merge(strip: Strip, pieces: list[dict]) -> dict:
    entry: dict[str, Any] = {
        "index": strip.index,
        "rows": [strip.row_start, strip.row_end],
        "y_mm": [strip.y0, strip.y1],
        "column": strip.column,
        "row_strip": strip.row_strip,
        "files": {},
        "timings_s": {},
    }
    for piece in pieces:
        entry["files"].update(piece["files"])
        for k, v in piece["timings_s"].items():
            entry["timings_s"][k] = entry["timings_s"].get(k, 0.0) + v
        if "materials" in piece:
            entry["materials"] = piece["materials"]
            entry["chordal_deviation_mm"] = piece["chordal_deviation_mm"]
            entry["pinch_notches"] = piece["pinch_notches"]
            entry["mesher"] = piece.get("mesher")
            if piece.get("mesher_fallback"):
                entry["mesher_fallback"] = piece["mesher_fallback"]
                import warnings

                for mat, why in piece["mesher_fallback"].items():
                    warnings.warn(
                        f"strip {strip.index} ({mat}): meshed by manifold3d's 3-D boolean, slower, because the "
                        f"direct sweep did not close: {why}",
                        stacklevel=2,
                    )
    for piece in pieces:
        for mat, vol in piece.get("step_volume_mm3", {}).items():
            entry["materials"][mat]["step_volume_mm3"] = vol
    return entry


def write_inspect_scad(out_dir: Path, strips: list[dict], geometry: PrintGeometry, profile) -> Path:
    """``inspect.scad``: the print in OpenSCAD, black first (visible under the translucent clear in the
    preview), one solid per tile for rendering, and an optional section through one scanline."""
    W, D, H = geometry.width_mm, geometry.depth_mm, geometry.z_top
    rows = geometry.rows
    m, sh = profile.margin_mm, profile.scanline_height_mm
    rgba = {k: "[" + ", ".join(f"{c:g}" for c in v) + "]" for k, v in COLOURS.items()}
    lines = [
        f"// lenticad print: {W:g} x {D:g} x {H:.3f} mm (x across, y along the scanlines, z up), {len(strips)} "
        f"tile(s).",
        "// F5 (preview): the black resin (pixel columns of their gray's thickness, and the baffles between",
        "//   scanlines) is drawn first, dark and opaque, so it shows through the translucent clear resin",
        "//   (lenses on top, clear base underneath, clear frame around).",
        "// F6 (render), or `openscad -o print.stl inspect.scad`: each tile as one solid, both materials together",
        "//   (<name>_tNN_print.stl; its volume is clear + black). The printer takes the per-material files",
        "//   (<name>_tNN.3mf or the _clear/_black STL or STEP files), not this one.",
        "// cut = true shows a slice through scanline cut_row (1 mm thin across x): lens profiles over their",
        "//   pixel columns.",
        "cut = false;",
        f"cut_row = {rows // 2};  // 0 .. {rows - 1}",
        "",
        "module section() {",
        "    if (cut)",
        "        intersection() {",
        "            children();",
        f"            translate([-1, {m:g} + cut_row * {sh:g} + {sh / 2 - 0.5:g}, -1]) cube([{W + 2:g}, 1, "
        f"{H + 2:g}]);",
        "        }",
        "    else",
        "        children();",
        "}",
        "",
        "if ($preview) {",
    ]
    for s in strips:
        lines.append(f'    section() color({rgba[BLACK]}) import("{s["files"]["stl_black"]["path"]}");')
    for s in strips:
        lines.append(f'    section() color({rgba[CLEAR]}) import("{s["files"]["stl_clear"]["path"]}");')
    lines.append("} else {")
    for s in strips:
        lines.append(f'    section() import("{s["files"]["stl_print"]["path"]}");')
    lines.append("}")
    path = out_dir / "inspect.scad"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


#: The finest chordal tolerance accepted, as a part of the profile's layer (1/2000 of a 16 um layer: 8 nm).
MIN_TOLERANCE_PER_LAYER = 5e-4


def check_mesh_size(fab: Fabrication, tolerance_mm: float, jobs: int | None, memory_gb: float | None) -> int:
    """Estimate the meshes' size before building any (:func:`~lenticad.cad.mesh.estimate_triangles`, the largest
    strip) and refuse, in one line, an export whose meshing would not fit: ``jobs`` strips at once within
    ``memory_gb`` (default: the memory available now). Returns the estimated triangles of the largest strip."""
    from ..executors import available_memory_bytes
    from .mesh import MESH_BYTES_PER_TRIANGLE, estimate_triangles

    if not fab.strips:
        return 0
    largest = max(fab.strips, key=lambda st: st.row_end - st.row_start)
    triangles = estimate_triangles(fab.geometry, largest, tolerance_mm)
    workers = max(1, min(len(fab.strips), jobs or os.cpu_count() or 1))
    need = triangles * MESH_BYTES_PER_TRIANGLE * workers
    budget = memory_gb * 1e9 if memory_gb is not None else available_memory_bytes()
    if budget is not None and need > budget:
        where = f"`memory_gb` {memory_gb:g}" if memory_gb is not None else f"the {budget / 1e9:.1f} GB available"
        raise ParameterError(
            f"`tolerance_mm` {tolerance_mm:g}: the meshes would hold about {triangles / 1e6:.1f} million triangles per "
            f"strip ({need / 1e9:.1f} GB for {workers} strip(s) at once), more than {where}; give a coarser "
            "tolerance (default 0.001 mm), fewer `jobs` or more memory"
        )
    return triangles


def export_print(
    layout: Layout,
    profile,
    out_dir: str | Path,
    *,
    name: str = "print",
    tolerance_mm: float = 1e-3,
    pcurves: bool = False,
    step: bool = True,
    step_compress: bool = False,
    step_writer: str = "lenticad",
    assembly: bool = False,
    jobs: int | None = None,
    model: str = "aspheric",
    image_surface: str = "planar",
    gray: str = "color2gray",
    max_black_mm: float | None = None,
    tiling: bool = True,
    progress: Callable[[int, int], None] | None = None,
    map_tasks: Callable | None = None,
    resume: bool = False,
    rotation=None,
    design_progress: Callable[[int, int], None] | None = None,
    assembly_colours: bool = False,
    tiles: set[int] | None = None,
    memory_gb: float | None = None,
    black_lift: float = 0.0,
    layout_files: bool = False,
    backlight: np.ndarray | None = None,
    backlight_fit: str = "per-lens",
) -> dict:
    """Write every file of a print into ``out_dir``; returns the manifest.

    Parameters
    ----------
    layout : Layout
    profile : PrintProfile
    out_dir : str or Path
    name : str
        File name stem (``<name>_tNN_clear.step`` ...).
    tolerance_mm : float
        Chordal tolerance of the meshes (3MF, STL); STEP is exact.
    pcurves, step, assembly : bool
        STEP with parametric curves; write STEP at all; also the assembly STEP per tile.
    step_compress : bool
        Write each STEP gzip-compressed as ``.stpZ`` (FreeCAD reads it) instead of ``.step``.
    step_writer : "lenticad" or "occt"
        Who writes the per-material STEP files: lenticad's direct writer (:mod:`lenticad.cad.step`,
        the default) or OCCT's translator from the built solids (the same solids, about twice the
        size and several times the time; always used with ``pcurves``).
    jobs : int, optional
        Parallel processes (default: one per core).
    model, image_surface : str
        Lens model and image surface to build.
    gray : "color2gray", "luminance" or "value"
        Colour-to-gray conversion of colour layouts.
    max_black_mm : float, optional
        Thickest black (default and limit: the profile's).
    black_lift : float in [0, 1]
        The part of each lens pixel's black column raised above its image surface into the lens body, as far
        as the body has room (0: the column hangs below the image surface, the paper's print; see
        :func:`lenticad.cad.geometry.scanline_faces`). A lifted column is shorter below the image surface, so
        fewer rays on their way to the backlight cross it (``benchmarks/bench_trace_gain.py``).
    backlight : ndarray (rows, columns, 3), optional
        The colour backlight to write (linear RGB under each physical pixel column), made by ``backlight_fit``
        (:class:`~lenticad.kinds.BacklightFit`; ``"traced"``: :func:`lenticad.simulate.backlight_fit.traced_backlight`,
        which the CLI passes); the paper's per-lens colours if None.
    backlight_fit : str
        How ``backlight`` was made, for the manifest.
    layout_files : bool
        Also write ``layout`` itself (``layout.json``, ``layout.npz``) and name it in the manifest: for a layout
        solved again for the lenses built here (``export --resolve``), so the print's pixels are on record.
    tiling : bool
        Split a print longer than a strip (or wider than the tray) into tiles.
    progress, design_progress : callable(done, total), optional
        Told after each tile / each rotated design.
    rotation : LensRotation, optional
        Turn the lenses towards a viewer.
    assembly_colours : bool
        Colour the assembly's parts (not byte-reproducible; see :func:`write_step_assembly`).

    ``map_tasks(func, jobs)`` runs the strip tasks (default: a local process pool of ``jobs``
    processes; see :mod:`lenticad.executors` for dask.distributed). With ``resume``, tasks that an
    interrupted export into the same folder finished (recorded in ``.parts/``) are not run again.
    ``tiles`` exports only those tiles (strip indices; the manifest says the export is partial): a
    way to share one print's tiles between machines, or to check a few before the whole run.
    ``memory_gb`` bounds the meshing's estimated memory (default: what is available now); an export that would
    not fit, or a ``tolerance_mm`` finer than a printer resolves, is refused before any mesh is built.
    """
    if not (math.isfinite(tolerance_mm) and tolerance_mm > 0):
        raise ParameterError(f"`tolerance_mm`: expected a positive chordal tolerance, got {tolerance_mm}")
    floor = profile.layer_mm * MIN_TOLERANCE_PER_LAYER
    if tolerance_mm < floor:
        raise ParameterError(
            f"`tolerance_mm`: {tolerance_mm:g} mm is finer than any printer resolves (below {floor:g} mm, a "
            f"{1 / MIN_TOLERANCE_PER_LAYER:g}th of the {profile.layer_mm:g} mm layer); the default is 0.001 mm"
        )
    from ..output import check_name

    check_name(name)
    if jobs is not None and not (isinstance(jobs, int) and not isinstance(jobs, bool) and jobs >= 1):
        raise ParameterError(f"`jobs`: expected a whole number of worker processes >= 1, got {jobs!r}")
    if step_writer not in kind_names(StepWriter):
        raise ParameterError(f"`step_writer`: expected one of {', '.join(kind_names(StepWriter))}, got {step_writer!r}")
    if pcurves:
        step_writer = "occt"  # parametric curves come from OCCT's translator
    t_start = time.perf_counter()
    fab = prepare(
        layout,
        profile,
        model=model,
        image_surface=image_surface,
        gray=gray,
        max_black_mm=max_black_mm,
        tiling=tiling,
        rotation=rotation,
        progress=design_progress,
        black_lift=black_lift,
    )
    prepare_s = time.perf_counter() - t_start
    all_strips = fab.strips
    if tiles is not None:
        unknown = sorted(set(tiles) - {s.index for s in all_strips})
        if unknown:
            raise ParameterError(f"`tiles`: the print has tiles 0..{len(all_strips) - 1}, not {unknown}")
        fab.strips = [s for s in all_strips if s.index in tiles]
    check_mesh_size(fab, tolerance_mm, jobs, memory_gb)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = {CLEAR: profile.clear_name, BLACK: profile.black_name}
    options = dict(
        name=name,
        tolerance_mm=tolerance_mm,
        pcurves=pcurves,
        step=step,
        step_compress=step_compress,
        step_writer=step_writer,
        assembly=assembly,
        assembly_colours=assembly_colours,
        model=model,
        image_surface=image_surface,
        gray=gray,
        max_black_mm=max_black_mm,
        tiling=tiling,
        rotation=None if rotation is None else [rotation.viewer_distance_mm, rotation.step_deg],
        **({"black_lift": float(black_lift)} if black_lift else {}),
    )
    fingerprint = export_fingerprint(layout, profile, options)
    task_options = (
        "name",
        "tolerance_mm",
        "pcurves",
        "step",
        "step_compress",
        "step_writer",
        "assembly",
        "assembly_colours",
    )
    base = dict(out_dir=str(out), names=names, fingerprint=fingerprint, **{k: options[k] for k in task_options})
    # tasks: per strip the meshes and the STEP files (whose B-rep is built once for all three), so
    # two cores stay busy on one strip too; each task gets only its strip's scanlines
    parts = ["mesh"] + (["step"] if step else [])
    tasks: list[dict[str, Any]] = []
    from dataclasses import replace

    from .geometry import DIRECT_STEP_CHUNK

    for strip in fab.strips:
        sub = fab.geometry.for_strip(strip)
        for part in parts:
            geom = sub
            if part == "step" and step_writer == "lenticad":
                geom = replace(sub, source=replace(sub.source, lower_chunk_px=DIRECT_STEP_CHUNK))
            tasks.append({**base, "geometry": geom, "strip": strip, "part": part})
    order = sorted(range(len(tasks)), key=lambda i: tasks[i]["part"] != "step")  # longest first
    for i in order:
        tasks[i]["_index"] = i
    if map_tasks is None:
        from ..executors import ProcessPool, in_process

        jobs = max(1, min(len(tasks), jobs or os.cpu_count() or 1))
        map_tasks = in_process if jobs == 1 else ProcessPool(jobs, share_cores=True)
    results: dict[int, dict] = {}
    if resume:
        for i in order:
            prior = finished_part(out, name, tasks[i]["strip"].index, tasks[i]["part"], fingerprint)
            if prior is not None:
                results[i] = prior
    todo = [tasks[i] for i in order if i not in results]
    warming = _warm_meshing_meanwhile(map_tasks, todo, profile, gray)
    try:
        for done, (i, result) in enumerate(map_tasks(indexed_export_part, todo), start=len(results) + 1):
            results[i] = result
            if progress:
                progress(done, len(tasks))
    finally:
        if warming is not None:
            warming.join()
    entries = []
    for k, strip in enumerate(fab.strips):  # tasks were made strip by strip, parts in order
        entries.append(_merge(strip, [results[k * len(parts) + j] for j in range(len(parts))]))
    from ..fabricate.backlight import backlight_geometry, write_backlight

    backlight_files = write_backlight(layout, out, image=backlight)
    scad = write_inspect_scad(out, entries, fab.geometry, profile)
    printed_layout = []
    if layout_files:  # the layout printed here is not the one given on the command line (export --resolve)
        from ..layout import save_layout

        save_layout(layout, out)
        printed_layout = [out / "layout.json", out / "layout.npz"]
    rep = fab.thickness_report
    manifest = {
        "schema": "lenticad.manifest",
        "schema_version": MANIFEST_SCHEMA_VERSION,
        "name": name,
        "profile": profile.name,
        "frame": "x across the print, y along it (scanline r at y = margin + r * scanline height), z up; mm",
        "print_mm": {"width": fab.geometry.width_mm, "depth": fab.geometry.depth_mm, "height": fab.geometry.z_top},
        "materials": {CLEAR: profile.clear_name, BLACK: profile.black_name},
        "tolerances": {
            "chordal_mm": tolerance_mm,
            "step_pcurves": pcurves,
            "step_writer": step_writer,
            "lens_arcs": "exact rational Bezier in STEP",
        },
        "lenses": {
            str(w): {
                "width_mm": d.width_mm,
                "model": d.spec.model,
                "image_surface": d.image.kind,
                "rms_focus_error_px": d.rms_px,
            }
            for w, d in fab.designs.items()
        },
        # every design the geometry uses, complete (coefficients in mm, image surface, spec and cache key):
        # a reader can check the lens faces without lenticad
        "lens_designs": [{"design_key": d.spec.key(), **d.to_dict()} for d in fab.geometry.source.designs],
        "lens_rotation": None
        if rotation is None
        else {
            "viewer_distance_mm": rotation.viewer_distance_mm,
            "step_deg": rotation.step_deg,
            "note": "each lens is designed for its tilt towards the viewer, rounded to the step; "
            "'lenses' lists the upright designs",
        },
        "gray": {
            "method": gray if layout.sampling.channels == 3 else "as stored",
            "max_black_mm": rep.max_thickness_mm,
            "layers": rep.levels,
            "darkest_transmittance": rep.min_transmittance,
            "darkest_gray": rep.min_gray,
            "clipped_fraction": rep.clipped_fraction,
            # the part of each lens pixel's black raised above its image surface into the lens body
            "black_lift": float(black_lift),
        },
        "tiles": {
            "columns": fab.geometry.columns,
            "row_strips": 1 + max(s.row_strip for s in all_strips),
            "total": len(all_strips),
            "exported": [s.index for s in fab.strips],
            "partial": len(fab.strips) < len(all_strips),
        },
        "strips": entries,
        "backlight": {**backlight_geometry(layout), "fit": str(backlight_fit)},
        "other_files": {
            p.name: {"bytes": p.stat().st_size, "sha256": _sha256(p)} for p in [*backlight_files, scad, *printed_layout]
        },
    }
    if layout_files:
        manifest["layout"] = {
            "file": "layout.json",
            "lens_model": layout.lens_model,
            "image_surface": layout.image_surface,
            "note": "the layout these files print, solved again for their lenses by lenticad export --resolve",
        }
    measured = ("timings_s", "peak_rss_mb")  # per strip: what this run measured, not what it made
    on_disk = {**manifest, "strips": [{k: v for k, v in e.items() if k not in measured} for e in entries]}
    # no times in it: reruns are identical
    atomic_write_bytes(out / "manifest.json", (json.dumps(on_disk, indent=1) + "\n").encode("utf-8"))
    import shutil

    shutil.rmtree(out / ".parts", ignore_errors=True)  # the export is complete: nothing left to resume
    # what this run measured: returned (and printed by the CLI), not written, so every file is reproducible
    manifest["wall_time_s"] = time.perf_counter() - t_start
    manifest["prepare_s"] = prepare_s
    manifest["largest_task_process_peak_rss_mb"] = (
        max(r.get("peak_rss_mb", 0.0) for r in results.values()) if results else 0.0
    )
    return manifest
