"""The export's tasks: one per strip and part (meshes with 3MF/STL, or STEP), run in worker processes; their
resume records and fingerprints, and the merge of a strip's parts into its manifest entry."""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..layout import Layout
from ..output import atomic_write_bytes
from .geometry import BLACK, CLEAR, PrintGeometry, margin_boxes
from .step_occt import compress_step, write_step_assembly, write_step_plain
from .threemf import write_3mf
from .tiles import Strip

if TYPE_CHECKING:
    from .options import ExportOptions, ExportRun


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes (hex), read a MiB at a time."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _bbox(verts: np.ndarray) -> list[list[float]]:
    return [verts.min(axis=0).tolist(), verts.max(axis=0).tolist()] if len(verts) else [[0, 0, 0], [0, 0, 0]]


@dataclass(frozen=True)
class PartTask:
    """One task of an export, the payload a worker process gets.

    Attributes
    ----------
    geometry : PrintGeometry
        The print's geometry cut to the strip's scanlines.
    strip : Strip
        The strip (tile) the task writes files of.
    part : "mesh" or "step"
        The meshes with the 3MF and STL files, or both materials' STEP files and the assembly.
    out_dir : str
        The folder the files go to.
    names : dict of str to str
        The resins' names by material (``clear``, ``black``).
    options : ExportOptions
        What the export builds (tolerance, STEP writer, assembly ...).
    fingerprint : str or None
        The export's fingerprint, recorded with the task's result (a resumed export checks it).
    index : int
        The task's place in the export's plan (executors may return results in any order).
    profile : PrintProfile, optional
        The print's profile, for a colour print's tasks (a ``[colour]`` section): with ``pixels_linear``.
    pixels_linear : ndarray (rows, n, 3), optional
        A colour print's pixels (every scanline, physical column order, linear RGB): the colour 3MF's pixel
        colours and the slice stack's halftone (``part = "slices-K0-K1"``, its ``layers``).
    layers : (int, int), optional
        A slice task's layers ``k0 .. k1 - 1`` of the strip's slice stack (one part of it; the export joins them).
    voxel_stacks : ndarray (rows·h, m) uint8, optional
        The stack of every voxel column of the whole print, when given rather than halftoned from the pixels (the
        colour chart: each patch one stack).
    """

    geometry: PrintGeometry
    strip: Strip
    part: str
    out_dir: str
    names: dict[str, str]
    options: ExportOptions
    fingerprint: str | None
    index: int
    profile: Any = None
    pixels_linear: np.ndarray | None = None
    layers: tuple[int, int] | None = None  # a slice task's layers (k0, k1)
    voxel_stacks: np.ndarray | None = None  # a colour print's stacks given, not halftoned (the colour chart)

    @property
    def stem(self) -> str:
        """The file-name stem of the task's strip: ``<name>_tNN``."""
        return f"{self.options.name}_t{self.strip.index:02d}"


def export_part(task: PartTask) -> dict:
    """One task of a strip (runs in a worker process): ``task.part`` is ``mesh`` (3MF and STLs) or
    ``step`` (both materials' STEP files and the assembly). Returns its piece of the manifest entry."""
    out = Path(task.out_dir)
    boxes = margin_boxes(task.geometry, task.strip)
    files: dict[str, Path] = {}
    result: dict[str, Any] = {"timings_s": {}}
    if task.part == "mesh":
        _mesh_part(task, boxes, out, files, result)
    elif task.part.startswith("slices"):
        _slices_part(task, out, files, result)
    else:  # "step": both materials' STEP files, then the assembly
        _step_part(task, boxes, out, files, result)
    stem, part = task.stem, task.part
    result["files"] = {
        k: {"path": p.name, "bytes": p.stat().st_size, "sha256": file_sha256(p)} for k, p in files.items()
    }
    from ..executors import peak_rss_mb

    result["peak_rss_mb"] = peak_rss_mb()  # of the process that ran it
    # the record that this task is done (written last, atomically): a resumed export skips it
    result["fingerprint"] = task.fingerprint
    done = out / ".parts" / f"{stem}_{part}.json"
    done.parent.mkdir(exist_ok=True)
    atomic_write_bytes(done, json.dumps(result).encode("utf-8"))
    return result


def _mesh_part(task: PartTask, boxes, out: Path, files: dict[str, Path], result: dict[str, Any]) -> None:
    """The strip's meshes: the 3MF, each material's STL and the inspection STL into ``files``; volumes, triangles,
    deviation, pinches and the mesher into ``result``."""
    from .mesh import strip_meshes
    from .sweep import mesh_volume

    geom, strip, names, options, stem = task.geometry, task.strip, task.names, task.options, task.stem
    t0 = time.perf_counter()
    mesh = strip_meshes(geom, strip, boxes, options.tolerance_mm, whole=True)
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
    if task.pixels_linear is not None:  # a colour print: its pixels in colour, for the printer software
        from .colour_3mf import write_colour_3mf

        t0 = time.perf_counter()
        files["colour_3mf"] = out / f"{stem}_colour.3mf"
        result["colour_3mf"] = write_colour_3mf(
            files["colour_3mf"], arrays[CLEAR], geom, strip, task.profile, task.pixels_linear
        )
        result["timings_s"]["colour_3mf_s"] = time.perf_counter() - t0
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


def _slices_part(task: PartTask, out: Path, files: dict[str, Path], result: dict[str, Any]) -> None:
    """One part (``task.layers``) of a colour print strip's voxel slice stack (:mod:`lenticad.cad.slices`) into
    ``files``; its record into ``result``."""
    from ..fabricate.colour_plane import halftone_stacks, voxel_rows_per_scanline
    from .slices import write_slice_part

    assert task.pixels_linear is not None and task.profile is not None  # planned so for a colour print
    strip, profile = task.strip, task.profile
    t0 = time.perf_counter()
    h = voxel_rows_per_scanline(profile)
    if task.voxel_stacks is not None:
        stack = task.voxel_stacks[strip.row_start * h : strip.row_end * h]
    else:
        stack, _ = halftone_stacks(task.pixels_linear, profile, rows=(strip.row_start, strip.row_end))
    files[task.part] = out / f"{task.stem}_{task.part}.zip"
    result["slice_part"] = write_slice_part(files[task.part], task.geometry, strip, profile, stack, h, task.layers)
    result["timings_s"]["slices_s"] = time.perf_counter() - t0


def _step_part(task: PartTask, boxes, out: Path, files: dict[str, Path], result: dict[str, Any]) -> None:
    """The strip's STEP files (both materials, and the assembly when asked) into ``files``; volumes into
    ``result``."""
    from .brep import strip_solids
    from .step import write_steps_direct

    geom, strip, names, options, stem = task.geometry, task.strip, task.names, task.options, task.stem
    t0 = time.perf_counter()
    occt = options.writer == "occt"
    solids: dict = {}
    if occt or options.assembly:  # OCCT's translators need the solids built (once for all three files)
        solids = strip_solids(geom, strip, boxes)
        result["timings_s"]["brep_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
    volumes = {}
    for mat in (CLEAR, BLACK):
        files[f"step_{mat}"] = out / f"{stem}_{mat}.step"
    if occt:
        for mat in (CLEAR, BLACK):
            write_step_plain(files[f"step_{mat}"], solids[mat], pcurves=options.pcurves)
            volumes[mat] = float(sum(x.volume for x in solids[mat]))
    else:  # both files in one pass over the cross-sections
        volumes = write_steps_direct({mat: files[f"step_{mat}"] for mat in (CLEAR, BLACK)}, geom, strip, boxes)
    for mat in (CLEAR, BLACK):
        if options.step_compress:
            files[f"step_{mat}"] = compress_step(files[f"step_{mat}"])
    result["step_volume_mm3"] = volumes
    if options.assembly:
        files["step_assembly"] = out / f"{stem}_assembly.step"
        write_step_assembly(
            files["step_assembly"],
            solids,
            names,
            stem,
            pcurves=options.pcurves,
            colours=options.assembly_colours,
        )
        if options.step_compress:
            files["step_assembly"] = compress_step(files["step_assembly"])
    result["timings_s"]["step_s"] = time.perf_counter() - t0


def warm_meshing_meanwhile(map_tasks, todo: list[PartTask], profile, gray: str):
    """On a cold start, compile the meshing kernels here (a thread of this process) while the local workers
    write the STEP files, which need none: the workers then load them from numba's cache when they reach their
    mesh tasks, instead of each compiling them at once (on the train-scale print, two workers compiled for
    about 12 s each). Returns the thread, or None when there is nothing to gain (kernels cached, one worker or
    another executor, no STEP task first)."""
    from ..executors import ProcessPool

    if not (isinstance(map_tasks, ProcessPool) and map_tasks.workers > 1 and todo and todo[0].part == "step"):
        return None
    if not any(t.part == "mesh" for t in todo):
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
        if (
            path.is_symlink()
            or not path.is_file()
            or path.stat().st_size != f["bytes"]
            or file_sha256(path) != f["sha256"]
        ):
            warnings.warn(f"`resume`: {label}: {f['path']} is missing or changed; redoing it", stacklevel=2)
            return None
    return result


def indexed_export_part(task: PartTask) -> tuple[int, dict]:
    """:func:`export_part` tagged with the task's index (executors may return results in any order)."""
    return task.index, export_part(task)


def merge_strip_parts(strip: Strip, pieces: list[dict]) -> dict:
    """A strip's manifest entry from its tasks' results (``pieces``, in part order); warns of a boolean mesh."""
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
        if "colour_3mf" in piece:
            entry["colour_3mf"] = piece["colour_3mf"]
        if "slice_part" in piece:  # joined into the strip's slice stack by the export (cad.slices.join_slice_parts)
            entry.setdefault("slice_parts", []).append(piece["slice_part"])
    return entry


def slice_part_name(k0: int, k1: int) -> str:
    """The part (task and file-name key) of a colour print's slice layers ``k0 .. k1 - 1``."""
    return f"slices-{int(k0):05d}-{int(k1):05d}"


def plan_tasks(
    fab, out: Path, names: dict[str, str], options: ExportOptions, fingerprint: str, slice_parts: int = 1
) -> list[PartTask]:
    """The tasks of an export: per strip of ``fab`` (a :class:`~lenticad.cad.export.Fabrication`) the meshes
    and, with ``options.step``, the STEP files (whose B-rep is built once for all three), so two cores stay
    busy on one strip too; a colour print's slice stack in ``slice_parts`` parts of consecutive layers. Each task
    gets only its strip's scanlines."""
    from dataclasses import replace

    from .geometry import DIRECT_STEP_CHUNK
    from .slices import strip_grid

    colour = fab.pixels_linear is not None  # a colour print: its slice stacks too
    tasks: list[PartTask] = []
    for strip in fab.strips:
        sub = fab.geometry.for_strip(strip)
        parts: list[tuple[str, tuple[int, int] | None]] = [("mesh", None)] + ([("step", None)] if options.step else [])
        if colour:
            layers = strip_grid(fab.geometry, strip, fab.profile).layers
            cuts = np.linspace(0, layers, max(1, min(slice_parts, layers)) + 1).round().astype(int)
            parts += [(slice_part_name(a, b), (int(a), int(b))) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        for part, layer_range in parts:
            geom = sub
            if part == "step" and options.writer == "lenticad":
                geom = replace(sub, source=replace(sub.source, lower_chunk_px=DIRECT_STEP_CHUNK))
            extra: dict[str, Any] = {}
            if colour:
                extra = {"profile": fab.profile, "pixels_linear": fab.pixels_linear, "layers": layer_range}
                if part.startswith("slices"):
                    extra["voxel_stacks"] = fab.voxel_stacks
            tasks.append(PartTask(geom, strip, part, str(out), names, options, fingerprint, len(tasks), **extra))
    return tasks


def run_tasks(tasks: list[PartTask], run: ExportRun, fingerprint: str, profile, gray: str) -> list[dict]:
    """Every task's result, in the tasks' order, the STEP tasks (the longest) run first by ``run.map_tasks``
    (default: a local pool of ``run.jobs`` processes). With ``run.resume`` the tasks an earlier export with this
    ``fingerprint`` finished are taken from their records instead of running again (:func:`finished_part`);
    ``profile`` and ``gray`` warm the meshing kernels up meanwhile (:func:`warm_meshing_meanwhile`).
    ``run.progress(done, total)`` after each task."""
    import os

    # longest first: a colour print's slice parts, the STEP files, the meshes
    order = sorted(range(len(tasks)), key=lambda i: (not tasks[i].part.startswith("slices"), tasks[i].part != "step"))
    map_tasks = run.map_tasks
    if map_tasks is None:
        from ..executors import ProcessPool, in_process

        jobs = max(1, min(len(tasks), run.jobs or os.cpu_count() or 1))
        map_tasks = in_process if jobs == 1 else ProcessPool(jobs, share_cores=True)
    results: dict[int, dict] = {}
    if run.resume:
        for i in order:
            t = tasks[i]
            prior = finished_part(Path(t.out_dir), t.options.name, t.strip.index, t.part, fingerprint)
            if prior is not None:
                results[i] = prior
    todo = [tasks[i] for i in order if i not in results]
    warming = warm_meshing_meanwhile(map_tasks, todo, profile, gray)
    try:
        for done, (i, result) in enumerate(map_tasks(indexed_export_part, todo), start=len(results) + 1):
            results[i] = result
            if run.progress:
                run.progress(done, len(tasks))
    finally:
        if warming is not None:
            warming.join()
    return [results[i] for i in range(len(tasks))]
