"""Solving prints larger than memory: light fields read lazily in blocks of scanlines, resampled,
solved and written block by block, resumable.

Peak memory is bounded by ``block_rows``: a block holds the input rows its output scanlines need
(every view), their resampled grid, and one block of error tables. Or give a memory budget
(``memory_gb``): the block size is then chosen from :func:`block_bytes_per_row`, so memory stays
flat however large the print (wider prints get shorter blocks). Each block's result is written
atomically to ``<work>/blocks/block_NNNNN.npz`` and recorded in ``<work>/progress.json``; a run that
was interrupted resumes with the blocks that are missing. The assembled layout is the same, byte
for byte, as solving the whole light field in memory: every scanline's arithmetic is independent of
the blocking (the vertical resampling of a block uses the same matrix rows, a window's neighbours
come along as a halo).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .exceptions import LenticadError, ParameterError
from .executors import TreePeak, peak_rss_mb
from .kinds import ImageSurfaceKind, LensModel
from .layout import Layout, Sampling
from .lightfield import (  # noqa: F401  (LazyViews, open_lazy: also lenticad.streaming.*, as before)
    LazyViews,
    open_lazy,
    print_size,
    resample_axis,
    resampling_matrix,
)
from .profiles import PrintProfile
from .solver.distribution import (
    check_tileable,
    check_widths,
    regular_widths,
    run_block,
    transfer_tables,
    width_tables,
)
from .solver.optics_model import viewing_for, viewing_record
from .solver.options import SolveOptions

#: The lenses a streaming solve charges (its transfer tables are built for these alone): lens model, image surface
STREAMING_LENSES = (LensModel.aspheric.value, ImageSurfaceKind.planar.value)


PROCESS_BASE_BYTES = 300e6  # a block process before its first block: Python, numpy, numba, OpenImageIO


def block_bytes_per_row(views: LazyViews, rows: int, columns: int, U: int, n_widths: int) -> float:
    """Upper estimate of the memory one output scanline adds to a block (bytes).

    Every view's input rows in float64, their resampling to ``U`` views (two arrays alive at once),
    the grid at print resolution (twice: resampled and contiguous), and the error tables.
    Measured against the real peak in ``benchmarks/bench_scale.py``.
    """
    in_rows = max(1.0, views.height / rows)
    per_input = 8.0 * views.channels * views.width * in_rows * (views.num_views + 2 * U)
    per_grid = 8.0 * views.channels * columns * 2 * U
    return per_input + per_grid + 8.0 * columns * n_widths * 4


def block_rows_for(memory_gb: float, views: LazyViews, rows: int, columns: int, U: int, n_widths: int) -> int:
    """The most scanlines per block that keep a block process within ``memory_gb``."""
    if not (np.isfinite(memory_gb) and memory_gb > 0):
        raise ParameterError(f"`memory_gb`: expected a positive budget in GB, got {memory_gb}")
    per_row = block_bytes_per_row(views, rows, columns, U, n_widths)
    fit = int((memory_gb * 1e9 - PROCESS_BASE_BYTES) // per_row)
    if fit < 1:
        need = (PROCESS_BASE_BYTES + per_row) / 1e9
        raise ParameterError(
            f"`memory_gb` {memory_gb:g}: one scanline of this light field needs about {need:.2f} GB; give more"
        )
    return min(rows, fit)


def _atomic_save(path: Path, **arrays) -> None:
    """Save a block atomically and durably (fsync before the rename: a resumed solve never reads a torn file)."""
    from .output import published

    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
    os.close(fd)
    with published(path, Path(tmp)) as t:
        np.savez(t, **arrays)


@dataclass(frozen=True)
class BlockTask:
    """One block of a streaming solve, the payload a block process gets.

    Attributes
    ----------
    views : LazyViews
        The input, read lazily.
    r0, r1 : int
        The block's output scanlines ``[r0, r1)``.
    window, rows, columns, U : int
        The multi-scanline window, and the print's rows, columns and angular samples.
    filter : str
        The resampling filter.
    widths, regular : tuple of int
        Candidate widths and the regular baselines' widths.
    weight : float or None
        The spatial/angular weight.
    path : str
        The block's npz.
    error_model : str
        The error model.
    tt : TransferTables or None
        The optics model's tables, built once by the caller (LAPACK in a worker, with another thread count, may
        round otherwise).
    """

    views: LazyViews
    r0: int
    r1: int
    window: int
    rows: int
    columns: int
    U: int
    filter: str
    widths: tuple[int, ...]
    regular: tuple[int, ...]
    weight: float | None
    path: str
    error_model: str
    tt: Any


def _block_task(job: BlockTask) -> str:
    """Read, resample and solve one block of output scanlines; write its npz. Returns the path."""
    views = job.views
    r0, r1, k = job.r0, job.r1, job.window
    rows, cols, U = job.rows, job.columns, job.U
    h0, h1 = max(0, r0 - k), min(rows, r1 + k)  # the window's halo comes along
    if views.height != rows:
        m = resampling_matrix(views.height, rows, job.filter)[h0:h1]
        used = np.unique(m.indices)
        y0, y1 = int(used.min()), int(used.max()) + 1
        # the same order as the in-memory path (views, rows, columns), so the sums round alike
        block = resample_axis(views.read_rows(y0, y1), 0, U, job.filter)
        sub = m[:, y0:y1]
        moved = np.moveaxis(block, 1, 0)
        block = np.moveaxis(
            np.asarray(sub @ moved.reshape(moved.shape[0], -1)).reshape((h1 - h0,) + moved.shape[1:]), 0, 1
        )
        block = resample_axis(block, 2, cols, job.filter)
    else:
        block = views.read_rows(h0, h1)
        block = resample_axis(block, 0, U, job.filter)
        block = resample_axis(block, 2, cols, job.filter)
    grid = np.ascontiguousarray(block, dtype=np.float64)
    res = run_block(grid, (r0 - h0, r1 - h0), k, width_tables(job.widths, job.regular, U), job.weight, job.tt)
    counts = np.array([w.size for w in res.widths], dtype=np.int64)
    out = Path(job.path)
    _atomic_save(
        out,
        widths=np.concatenate(res.widths).astype(np.int32),
        counts=counts,
        objective=res.objective,
        exact_error=res.exact_error,
        regular_error=res.regular_error,
        pixels=res.pixels,
        peak_rss_mb=np.float64(peak_rss_mb()),
    )
    return str(out)


def source_fingerprint(source: str | Path) -> str:
    """sha256 over the input's files (names, sizes, modification times): changed views change it."""
    import hashlib

    path = Path(source)
    files = [path] if path.is_file() else sorted(p for p in path.iterdir() if p.is_file())
    h = hashlib.sha256()
    for f in files:
        st = f.stat()
        h.update(f"{f.name}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


@dataclass(frozen=True)
class StreamRun:
    """How a streaming solve runs (none of it changes the layout).

    Attributes
    ----------
    block_rows : int, optional
        Output scanlines per block (default 64); None with ``memory_gb``.
    memory_gb : float, optional
        Instead of ``block_rows``: the memory each block process keeps within; the block size is chosen to fit
        (the choice is in ``<work>/peak_memory.json`` beside the measured peak).
    map_blocks : callable(func, tasks), optional
        Runs the block tasks (default: one after the other here, each using every core through numba); it may
        run them anywhere that sees the work folder (:mod:`lenticad.executors`).
    progress : callable(done, total), optional
        Told after each block.
    """

    block_rows: int | None = 64
    memory_gb: float | None = None
    map_blocks: Callable | None = None
    progress: Callable[[int, int], None] | None = None

    def __post_init__(self) -> None:
        if self.memory_gb is not None and self.block_rows is not None:
            raise ParameterError("`memory_gb` and `block_rows`: give one of them (the budget chooses the block size)")
        if self.memory_gb is None and (self.block_rows is None or self.block_rows < 1):
            raise ParameterError(f"`block_rows`: expected >= 1, got {self.block_rows}")


@dataclass(frozen=True)
class ViewReading:
    """How the views are read, as :func:`lenticad.lightfield.load_lightfield` reads them: ``linear`` (already
    linear light), ``reverse`` (views right to left), ``scale`` and ``background``."""

    linear: bool = False
    reverse: bool = False
    scale: float | None = None
    background: str | tuple[float, ...] | None = None


@dataclass(frozen=True)
class _Plan:
    """What a streaming solve computed before reading a block: sampling, widths, tables and block size."""

    views: LazyViews
    cands: tuple[int, ...]
    regular: tuple[int, ...]
    rows: int
    columns: int
    U: int
    viewing: Any
    black: float | None
    tt: Any
    block_rows: int
    estimate_gb: float
    assembly_gb: float


def _streaming_options(
    options: SolveOptions | None, run: StreamRun | None, reading: ViewReading | None, keywords: dict[str, Any]
) -> tuple[SolveOptions, StreamRun, ViewReading]:
    """The three option objects with ``keywords`` naming their fields applied; what streaming does not solve is
    refused in one line."""
    from dataclasses import fields as fields_of
    from dataclasses import replace

    from .solver.options import solve_options

    run_keys = {f.name for f in fields_of(StreamRun)} & set(keywords)
    reading_keys = {f.name for f in fields_of(ViewReading)} & set(keywords)
    mine = {k: v for k, v in keywords.items() if k not in run_keys | reading_keys}
    opts = solve_options(options, mine)
    run = replace(run or StreamRun(), **{k: keywords[k] for k in run_keys})
    reading = replace(reading or ViewReading(), **{k: keywords[k] for k in reading_keys})
    check_streamable(opts)
    return opts, run, reading


def check_streamable(opts: SolveOptions) -> None:
    """Refuse, in one line, what a solve in blocks does not do: a regular lenticular, the scanline check under a
    scene, lenses other than :data:`STREAMING_LENSES`."""
    if opts.regular_px is not None:
        raise ParameterError(
            "`regular_px`: a regular lenticular is solved in memory; leave out `block_rows`/`memory_gb`"
        )
    if opts.check_scene is not None:
        raise ParameterError("the scanline check under a scene (check_scene) runs on an in-memory solve (optimize)")
    if opts.colour_gamut:
        raise ParameterError("`colour_gamut`: the targets are mapped into a colour gamut in an in-memory solve only")
    if (opts.model, opts.image_surface) != STREAMING_LENSES:
        raise ParameterError(
            "`model`/`image_surface`: a solve in blocks is for aspheric lenses on a planar image surface; leave out "
            "`block_rows`/`memory_gb` for other lenses"
        )


def optimize_streaming(
    source: str | Path,
    profile: PrintProfile,
    work_dir: str | Path,
    options: SolveOptions | None = None,
    run: StreamRun | None = None,
    reading: ViewReading | None = None,
    **fields: Any,
) -> Layout:
    """Solve ``source`` block by block into ``work_dir`` (resumable) and return the assembled Layout.

    Parameters
    ----------
    source : str or Path
        A folder of views or a .npy file.
    profile : PrintProfile
    work_dir : str or Path
        The folder of solved blocks (``blocks/``, ``progress.json``, ``peak_memory.json``); rerun to resume.
    options : SolveOptions, optional
        What is solved for, as :func:`lenticad.pipeline.optimize` (the viewer or ``viewing_zone_mm`` and
        ``crossing`` for ``optics`` only); aspheric lenses on a planar image surface, adaptive layouts only.
    run : StreamRun, optional
        Block size or memory budget, who runs the blocks, progress.
    reading : ViewReading, optional
        How the views are read (``linear``, ``reverse``, ``scale``, ``background``).
    **fields
        Fields of any of the three, applied on top (``block_rows=32, weight=0.5``).
    """
    opts, run, reading = _streaming_options(options, run, reading, fields)
    views = open_lazy(
        source, linear=reading.linear, reverse=reading.reverse, scale=reading.scale, background=reading.background
    )
    plan = _stream_plan(views, profile, opts, run)
    work = Path(work_dir)
    created = not work.exists()  # a work folder this run made is removed again if the input is bad
    (work / "blocks").mkdir(parents=True, exist_ok=True)
    settings = _stream_settings(source, plan, opts, reading, profile)
    _forget_other_blocks(work, settings)
    tasks = []
    for b, r0 in enumerate(range(0, plan.rows, plan.block_rows)):
        path = work / "blocks" / f"block_{b:05d}.npz"
        if not path.is_file():
            r1 = min(plan.rows, r0 + plan.block_rows)
            tasks.append(
                BlockTask(
                    views,
                    r0,
                    r1,
                    int(opts.window),
                    plan.rows,
                    plan.columns,
                    plan.U,
                    opts.filter,
                    plan.cands,
                    plan.regular,
                    opts.weight,
                    str(path),
                    opts.error_model,
                    plan.tt,
                )
            )
    return _solve_blocks(work, tasks, settings, profile, plan, run, created)


def _stream_plan(views: LazyViews, profile: PrintProfile, opts: SolveOptions, run: StreamRun) -> _Plan:
    """The print's sampling, the widths, the optics tables and the block size: everything before a block is read."""
    cands = check_widths(opts.widths if opts.widths is not None else profile.candidate_widths_px)

    class _Shape:  # print_size only needs width and height
        width, height = views.width, views.height

    pitch, line = profile.pixel_pitch_mm, profile.scanline_height_mm
    columns, rows = print_size(_Shape, pitch, line, opts.width_mm, opts.height_mm)  # type: ignore[arg-type]
    U = min(max(cands), views.num_views)
    check_tileable(cands, columns)
    regular = tuple(regular_widths(cands, columns))
    transfer = black = viewing = None
    if opts.optics:
        from types import SimpleNamespace

        from .solver.landing import profile_transfer

        transfer = profile_transfer(profile, set(cands) | set(regular), U, printed=opts.printed_surface)
        if opts.crossing and profile.colour is None:  # as the in-memory solve (a colour print has nothing to cross)
            from .simulation.crossing import typical_black_mm, with_crossing

            black = typical_black_mm(profile)
            every = set(cands) | set(regular)
            transfer = with_crossing(transfer, profile, U, black, *STREAMING_LENSES, neighbour_widths=every)
        viewing = viewing_for(
            SimpleNamespace(columns=columns),
            profile,
            opts.viewer_distance_mm,
            opts.viewer_path_mm,
            opts.viewing_zone_mm,
        )
    tt = transfer_tables(width_tables(cands, regular, U)[0][0], U, opts.error_model, transfer, viewing)
    block_rows = run.block_rows
    if run.memory_gb is not None:
        block_rows = block_rows_for(run.memory_gb, views, rows, columns, U, len(cands))
    assert block_rows is not None
    estimate_gb = (PROCESS_BASE_BYTES + block_rows * block_bytes_per_row(views, rows, columns, U, len(cands))) / 1e9
    assembly_gb = (PROCESS_BASE_BYTES + assembled_bytes(rows, columns, views.channels, len(regular))) / 1e9
    if run.memory_gb is not None and assembly_gb > run.memory_gb:
        raise ParameterError(
            f"`memory_gb` {run.memory_gb:g}: the assembled layout of {columns} x {rows} pixels needs about "
            f"{assembly_gb:.2f} GB in the main process (the blocks fit); give `memory_gb` "
            f"{math.ceil(assembly_gb * 100) / 100:g} or more, or print it smaller"
        )
    return _Plan(views, cands, regular, rows, columns, U, viewing, black, tt, int(block_rows), estimate_gb, assembly_gb)


def _stream_settings(source, plan: _Plan, opts: SolveOptions, reading: ViewReading, profile: PrintProfile) -> dict:
    """Everything the blocks depend on, as ``progress.json`` records it (blocks of other settings are not reused)."""
    views = plan.views
    return {
        "source": str(Path(source).resolve()),
        "rows": plan.rows,
        "columns": plan.columns,
        "U": plan.U,
        "widths": list(plan.cands),
        "weight": opts.weight,
        "window": int(opts.window),
        "filter": opts.filter,
        "block_rows": plan.block_rows,
        "linear": reading.linear,
        "reverse": reading.reverse,
        "scale": views.scale,
        "background": None if views.background is None else list(views.background),
        "error_model": opts.error_model,
        "viewing": viewing_record(plan.viewing) if opts.optics else None,
        "crossing_black_mm": plan.black,
        "source_fingerprint": source_fingerprint(source),
        "profile": profile.to_dict(),
    }


def _forget_other_blocks(work: Path, settings: dict) -> None:
    """Remove the blocks ``work`` holds from other views, profile or options (warning that they are solved again)."""
    progress_path = work / "progress.json"
    if not progress_path.is_file():
        return
    try:
        old = json.loads(progress_path.read_text())
    except (OSError, ValueError):
        old = {}
    if old.get("settings") != settings:
        # blocks of another input, profile or option: never mixed in; this folder is ours (progress.json)
        import shutil
        import warnings

        warnings.warn(
            f"{work}: its blocks were solved from other views, profile or options; solving again", stacklevel=3
        )
        shutil.rmtree(work / "blocks", ignore_errors=True)
        progress_path.unlink(missing_ok=True)
        (work / "blocks").mkdir(parents=True, exist_ok=True)


def _solve_blocks(
    work: Path, tasks: list[BlockTask], settings: dict, profile: PrintProfile, plan: _Plan, run: StreamRun, created
) -> Layout:
    """Run the block tasks (recording each in ``progress.json``) and assemble the layout; a user's mistake found in
    a block removes a work folder this run ``created``."""
    progress_path = work / "progress.json"

    def finished() -> list[str]:
        return sorted(p.name for p in (work / "blocks").glob("block_*.npz"))

    def record(path: str) -> None:
        state = {"settings": settings, "blocks_done": finished()}
        tmp = progress_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(state, indent=1))
        os.replace(tmp, progress_path)
        if run.progress:
            run.progress(len(finished()), -(-plan.rows // plan.block_rows))

    progress_path.write_text(json.dumps({"settings": settings, "blocks_done": finished()}, indent=1))
    views = plan.views
    tree = TreePeak()
    try:
        with tree:
            if run.map_blocks is None:
                for task in tasks:
                    record(_block_task(task))
            else:
                for path in run.map_blocks(_block_task, tasks):
                    record(path)
            layout = assemble(
                work, settings, profile, views.encoding, views.channels, plan.estimate_gb, plan.assembly_gb
            )
    except LenticadError:
        # a user's mistake found in a block (NaN views, ...): nothing of this run is kept. (An interrupt
        # keeps the finished blocks: rerunning resumes.)
        if created:
            import shutil

            shutil.rmtree(work, ignore_errors=True)
        raise
    _update_peak_memory(work, process_tree_peak_rss_mb=tree.mb)
    return layout


def assembled_bytes(rows: int, columns: int, channels: int, n_regular: int) -> float:
    """Memory of the assembled layout: pixels (float64), widths (int32, at most one per pixel), the
    per-row errors and the regular baselines."""
    return rows * columns * (channels * 8 + 4) + rows * (3 * 8 + n_regular * 8)


def _update_peak_memory(work: Path, **values) -> None:
    """Add measurements to ``<work>/peak_memory.json``."""
    path = Path(work) / "peak_memory.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        doc = {}
    doc.update(values)
    path.write_text(json.dumps(doc))


def assemble(
    work: Path,
    settings: dict,
    profile: PrintProfile,
    encoding: str,
    channels: int,
    estimate_gb: float | None = None,
    assembly_gb: float | None = None,
) -> Layout:
    """The Layout from every block file of a streaming solve."""
    rows = settings["rows"]
    nblocks = -(-rows // settings["block_rows"])
    paths = [work / "blocks" / f"block_{b:05d}.npz" for b in range(nblocks)]
    for b, path in enumerate(paths):
        if not path.is_file():
            raise ParameterError(f"{work}: block {b} is missing; run again to finish the solve")
    blocks = _read_blocks(paths, rows)
    layout = _assembled_layout(settings, profile, encoding, channels, blocks)
    (work / "peak_memory.json").write_text(
        json.dumps(
            {
                "largest_block_process_peak_rss_mb": blocks.peak_rss_mb,
                "block_rows": settings["block_rows"],
                "estimated_block_process_gb": estimate_gb,
                "estimated_main_process_gb": assembly_gb,
            }
        )
    )
    return layout


class _Blocks(NamedTuple):
    """Every block's results in whole-print arrays, and the largest block process's peak memory."""

    widths: np.ndarray
    counts: np.ndarray
    objective: np.ndarray
    exact: np.ndarray
    regular: np.ndarray
    pixels: np.ndarray
    peak_rss_mb: float


def _read_blocks(paths: list[Path], rows: int) -> _Blocks:
    """The block files' arrays in whole-print arrays, allocated once and filled block by block (no per-block
    copies held beside a concatenated one: the assembly needs the layout's size, not twice it)."""
    n_elements = 0
    for path in paths:
        with np.load(path) as z:
            n_elements += int(z["counts"].sum())
    widths = np.empty(n_elements, dtype=np.int32)
    counts = np.empty(rows, dtype=np.int64)
    objective = np.empty(rows)
    exact = np.empty(rows)
    regular = pixels = None
    peak = 0.0
    r = e = 0
    for path in paths:
        with np.load(path) as z:
            c = z["counts"]
            k = int(c.sum())
            widths[e : e + k] = z["widths"]
            counts[r : r + c.size] = c
            objective[r : r + c.size] = z["objective"]
            exact[r : r + c.size] = z["exact_error"]
            reg_block, px_block = z["regular_error"], z["pixels"]
            if pixels is None:
                regular = np.empty((rows,) + reg_block.shape[1:], dtype=reg_block.dtype)
                pixels = np.empty((rows,) + px_block.shape[1:], dtype=px_block.dtype)
            regular[r : r + c.size] = reg_block
            pixels[r : r + c.size] = px_block
            del reg_block, px_block
            peak = max(peak, float(z["peak_rss_mb"]))
            r, e = r + c.size, e + k
    assert regular is not None and pixels is not None  # rows >= 1: at least one block
    return _Blocks(widths, counts, objective, exact, regular, pixels, peak)


def _assembled_layout(settings: dict, profile: PrintProfile, encoding: str, channels: int, blocks: _Blocks) -> Layout:
    """The Layout of a streaming solve's ``settings`` and its ``blocks``."""
    rows, columns = settings["rows"], settings["columns"]
    widths, counts, objective, exact, regular, pixels, _ = blocks
    cands = tuple(settings["widths"])
    reg_widths = regular_widths(cands, columns)
    sampling = Sampling(
        columns=columns,
        rows=rows,
        angular_samples=settings["U"],
        channels=channels,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    layout = Layout(
        sampling=sampling,
        widths=widths,
        row_offsets=np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
        pixels=pixels,
        row_error=exact,
        row_objective=objective,
        candidate_widths=cands,
        regular_error={w: math.fsum(regular[:, i]) for i, w in enumerate(reg_widths)},
        weight=settings["weight"],
        window=settings["window"],
        error_model=settings.get("error_model", "pinhole"),
        viewing=settings.get("viewing"),
        crossing_black_mm=settings.get("crossing_black_mm"),
        values=encoding,
        profile=profile.to_dict(),
        source=settings["source"],
        source_reading={
            k: v
            for k, v in (
                ("reverse", bool(settings.get("reverse")) or None),
                ("scale", settings.get("scale")),
                ("background", settings.get("background")),
                ("filter", None if settings.get("filter", "cubic") == "cubic" else settings["filter"]),
            )
            if v is not None
        },
    )
    return layout
