"""The lens distribution's API: :func:`distribute` (every scanline of a grid), :func:`distribute_scanline`, their
checks, the threaded progress of the one-pass solve, and the regular baselines.

The dynamic program itself (paper Algorithm 1, the deterministic ties, the step costs) is compiled in
:mod:`lenticad.solver.kernels`. ``err`` is the exact box error of :mod:`lenticad.solver.errors`, with
``weight=a`` the spatial/angular weighted error, or the optics model's (:mod:`lenticad.solver.optics_model`);
with ``window=k`` the error of a lens on scanline ``r`` is the sum of its errors on scanlines ``r-k .. r+k``
(clipped at the print's edges). Pixel values and the reported ``row_error`` are always those of the scanline
itself.

Scanlines are solved in parallel; each is independent, so results do not depend on the thread count. Without a
window every scanline of the grid goes in one parallel call while the calling thread reports progress; with a
window the scanlines go in blocks, and a block's error tables (its targets and their window's halo) are held at
a time, never all of them.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple

import numba
import numpy as np

from ..exceptions import ParameterError
from ..kinds import ErrorModel, names
from ..layout import Layout, Sampling, ScanlineLayout
from ..optics.landing import LensTransfer
from .errors import angular_bins, centre_with_energy, exact_error_table, lens_pixels
from .kernels import (  # noqa: F401  (TIE_RELATIVE, NOISE_PER_SAMPLE and the kernels' types: re-exported)
    NOISE_PER_SAMPLE,
    TIE_RELATIVE,
    BlockOutputs,
    DpScratch,
    RowScratch,
    alloc_rows_scratch,
    solve_block,
    solve_rows,
)
from .optics_model import (
    TransferTables,
    build_tables,
    empty_tables,
    optics_error_table,
    optics_lens_pixels,
    scratch_size,
    viewing_record,
)

#: Error models the solver knows: the paper's pinhole box error, and what the built lenses show.
ERROR_MODELS = names(ErrorModel)

#: Regular lenticulars the paper compares against (Table 1): 2, 5, 10 and 20 views per lens.
PAPER_REGULAR_VIEWS = (2, 5, 10, 20)


class WidthSet(NamedTuple):
    """A solve's widths as the kernels take them (:func:`width_tables`): ``tables`` (all widths, width_ptr,
    bin_ptr, bin_u, bin_wt), the DP's mask of candidates ``dp_mask``, the regular baselines' indices
    ``regular_k`` and the bare pixel's index ``one_k``."""

    tables: tuple
    dp_mask: np.ndarray
    regular_k: np.ndarray
    one_k: int


class BlockBuffers(NamedTuple):
    """Memory a caller of :func:`run_block` keeps across blocks (each None: made for the call).

    ``work`` (:func:`block_work_size` floats) the windowed kernel's tables; ``pixels_out`` ((hi - lo, n, C), e.g.
    the layout's own rows) receives the pixels; ``elem_buf`` (>= (hi - lo, n) int32) the chosen widths before they
    are copied out; ``scratch`` (:func:`rows_scratch`) the one-pass kernel's per-thread scratch; ``taken`` (2,)
    int64 the counters of :func:`~lenticad.solver.kernels.solve_rows` (a progress bar reads ``taken[1]``)."""

    work: np.ndarray | None = None
    pixels_out: np.ndarray | None = None
    elem_buf: np.ndarray | None = None
    scratch: RowScratch | None = None
    taken: np.ndarray | None = None


def regular_widths(candidate_widths: Sequence[int], columns: int) -> tuple[int, ...]:
    """Widths of the regular lenticulars to compare against: every candidate lens width and the
    paper's 2/5/10/20 views, each no wider than the scanline.

    A regular lenticular of width ``w`` is ``columns // w`` lenses of width ``w`` from the left
    edge; the ``columns % w`` pixels left at the right edge are bare one-pixel elements. With width
    1 among the candidates every regular layout is one the solver could choose, so the adaptive
    error is never larger.
    """
    widths = {int(w) for w in candidate_widths if int(w) > 1} | set(PAPER_REGULAR_VIEWS)
    return tuple(sorted(w for w in widths if w <= columns))


def check_tileable(widths: Sequence[int], columns: int) -> None:
    """Raise :class:`ParameterError` unless ``columns`` is a sum of the candidate widths."""
    reach = np.zeros(columns + 1, dtype=bool)
    reach[0] = True
    for e in range(1, columns + 1):
        reach[e] = any(w <= e and reach[e - w] for w in widths)
    if not reach[columns]:
        raise ParameterError(
            f"widths {list(widths)}: a scanline of {columns} columns cannot be tiled by these widths "
            "(add width 1 for bare pixels, or a width that fits)"
        )


def check_widths(widths: Sequence[int]) -> tuple[int, ...]:
    """Candidate widths as sorted unique whole pixel counts >= 1, or a one-line :class:`ParameterError`."""
    try:
        values = [int(w) for w in widths]
    except (TypeError, ValueError):
        raise ParameterError(f"`widths`: expected whole numbers of pixels, got {widths!r}") from None
    if not values:
        raise ParameterError("`widths`: at least one candidate width is needed")
    if any(w < 1 for w in values) or any(int(w) != float(w) for w in widths):
        raise ParameterError(f"`widths`: each width must be a whole number of pixels >= 1, got {list(widths)}")
    return tuple(sorted(set(values)))


def _check_grid(grid: np.ndarray, name: str = "grid") -> np.ndarray:
    grid = np.asarray(grid)
    if grid.ndim != 4:
        raise ParameterError(f"{name}: expected an array shaped (U, rows, n, C), got shape {grid.shape}")
    if grid.dtype not in (np.float32, np.float64):
        grid = grid.astype(np.float64)
    if min(grid.shape) < 1:
        raise ParameterError(f"{name}: every axis must be non-empty, got shape {grid.shape}")
    return grid


def check_weight(weight: float | None) -> float | None:
    """The spatial/angular weighting factor as a float in [0, 1] (None: the plain error); a ParameterError else."""
    if weight is None:
        return None
    w = float(weight)
    if not 0.0 <= w <= 1.0:
        raise ParameterError(f"`weight`: the spatial/angular factor must be in [0, 1], got {weight}")
    return w


def check_window(window) -> int:
    """The multi-scanline window half-width as an int, or :class:`ParameterError` naming ``window``."""
    try:
        ok = int(window) == window and window >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ParameterError(f"`window`: expected a whole number >= 0, got {window}")
    return int(window)


def check_error_model(error_model: str, transfer) -> str:
    """Validate the ``error_model`` keyword (and that ``transfer`` goes with the optics model)."""
    if error_model not in ERROR_MODELS:
        raise ParameterError(f"`error_model`: expected one of {', '.join(ERROR_MODELS)}, got {error_model!r}")
    if error_model == "pinhole" and transfer is not None:
        raise ParameterError("transfer: transfer matrices apply to `error_model=optics` only")
    return error_model


def transfer_tables(all_widths: np.ndarray, U: int, error_model: str, transfer, viewing=None) -> TransferTables | None:
    """The optics model's tables for the DP's widths (None for the pinhole model)."""
    if error_model == "pinhole":
        return None
    try:
        return build_tables(all_widths, U, transfer, viewing=viewing)
    except ValueError as exc:
        raise ParameterError(f"transfer: {exc}") from None


@dataclass
class _BlockResult:
    widths: list[np.ndarray]
    objective: np.ndarray
    exact_error: np.ndarray
    regular_error: np.ndarray
    pixels: np.ndarray


def block_work_size(block_rows: int, window: int, K: int, grid_shape, weighted: bool, transfer) -> int:
    """Floats of the work buffer :func:`~lenticad.solver.kernels.solve_block` carves a block of ``block_rows``
    target scanlines from (none without a window: :func:`~lenticad.solver.kernels.solve_rows` keeps one
    scanline's tables per thread)."""
    U, rows, n, C = grid_shape
    if window == 0:
        return 0
    targets = min(block_rows, rows)
    halo = min(rows, targets + 2 * window)
    optics = transfer is not None
    steps = optics and int(transfer.steps[0]) != 0
    tables = halo * K * n * (1 + int(weighted) + 2 * int(steps))
    keep = targets * C * U * (n + 1) if optics else 0
    return tables + keep + halo * C


def rows_scratch(grid_shape, widths: np.ndarray, weighted: bool, tt: TransferTables | None):
    """:func:`~lenticad.solver.kernels.alloc_rows_scratch` for a solve of ``grid_shape`` (U, rows, n, C) over
    ``widths`` on numba's threads (``tt``: the optics model's tables, None for the pinhole model)."""
    U, _, n, C = grid_shape
    steps = tt is not None and int(tt.steps[0]) != 0
    threads = numba.get_num_threads()
    return alloc_rows_scratch(threads, C, U, n, len(widths), int(max(widths)), weighted, tt is not None, steps)


def run_block(
    grid,
    span: tuple[int, int],
    window: int,
    widths: WidthSet,
    weight,
    transfer: TransferTables | None = None,
    buffers: BlockBuffers | None = None,
    two_phase: bool = False,
) -> _BlockResult:
    """Solve target scanlines ``span`` = (lo, hi), ``lo .. hi-1``, of ``grid`` over ``widths`` (a
    :class:`WidthSet`); ``transfer`` given selects the optics model. ``buffers`` (:class:`BlockBuffers`) is the
    memory kept across blocks: fresh megabyte arrays per block cost page faults. ``two_phase`` runs the windowed
    kernel even without a window (the tests check that both kernels give the same bits)."""
    lo, hi = span
    tables, dp_mask, regular_k, one_k = widths
    work, pixels_out, elem_buf, scratch, taken = buffers or BlockBuffers()
    rows = grid.shape[1]
    halo_lo, halo_hi = max(0, lo - window), min(rows, hi + window)
    # a contiguous copy of the block: one compiled layout for every call, and faster access
    if grid.flags.c_contiguous:  # read in place: no copy of the block
        block, row0 = grid, halo_lo
    else:  # a contiguous copy of the block: one compiled layout for every call
        block, row0 = np.ascontiguousarray(grid[:, halo_lo:halo_hi]), 0
    widths, width_ptr, bin_ptr, bin_u, bin_wt = tables
    t = hi - lo
    n, C = grid.shape[2], grid.shape[3]
    elem_w = np.zeros((t, n), dtype=np.int32) if elem_buf is None else elem_buf[:t]
    elem_count = np.zeros(t, dtype=np.int64)
    objective = np.zeros(t)
    exact_error = np.zeros(t)
    regular_error = np.zeros((t, max(1, regular_k.size)))
    pixels = np.zeros((t, n, C)) if pixels_out is None else pixels_out
    finite = np.ones(halo_hi - halo_lo, dtype=np.bool_)
    tt = transfer if transfer is not None else empty_tables()
    bins = None if transfer is not None else bin_ptr  # None: the optics model (see kernels.solve_rows_on)
    common = (widths, width_ptr, bins, bin_u, bin_wt, dp_mask, weight is not None, 0.5 if weight is None else weight)
    outputs = BlockOutputs(elem_w, elem_count, objective, exact_error, regular_error, pixels, finite)
    if window == 0 and not two_phase:  # each scanline its own target: tables, program and pixels in one pass
        if scratch is None or scratch.xc.shape[0] < numba.get_num_threads():
            scratch = rows_scratch(grid.shape, widths, weight is not None, transfer)
        taken = np.zeros(2, dtype=np.int64) if taken is None else taken
        solve_rows(block, row0, t, *common, regular_k, one_k, outputs, tt, scratch, taken)
    else:
        solve_block(
            block,
            row0,
            halo_hi - halo_lo,
            *common,
            window,
            lo - halo_lo,
            hi - halo_lo,
            regular_k,
            one_k,
            *outputs,
            numba.get_num_threads(),
            tt,
            np.empty(0) if work is None else work,
        )
    if not finite.all():
        bad = halo_lo + int(np.argmin(finite))
        raise ParameterError(f"grid: scanline {bad} holds NaN or infinite values")
    if not np.all(np.isfinite(objective)):  # pragma: no cover - excluded by check_tileable and the finite check
        raise ParameterError("grid: a scanline has no finite-error layout")
    return _BlockResult(
        widths=[elem_w[i, : elem_count[i]].copy() for i in range(t)],
        objective=objective,
        exact_error=exact_error,
        regular_error=regular_error[:, : regular_k.size],
        pixels=pixels,
    )


#: Seconds between two looks at a one-pass solve's progress.
PROGRESS_POLL_S = 0.05


def solve_with_progress(
    solve: Callable[[np.ndarray], _BlockResult], rows: int, report: Callable[[int], None]
) -> _BlockResult:
    """Run ``solve(taken)`` (a one-pass solve of ``rows`` scanlines and its counters, see
    :func:`~lenticad.solver.kernels.solve_rows`) on a worker thread while this thread reports ``taken[1]``, the
    scanlines finished, every :data:`PROGRESS_POLL_S` seconds: one parallel call for the whole grid (no wait for
    the slowest thread at the end of every block) and a progress bar that still moves. An exception here (Ctrl-C,
    or one raised by ``report``) stops the solve after the scanlines in hand and is raised again once the worker has
    returned; one in the worker is raised here."""
    taken = np.zeros(2, dtype=np.int64)
    threads = numba.get_num_threads()
    out: dict[str, object] = {}

    def work() -> None:
        numba.set_num_threads(threads)  # numba's thread count belongs to the calling thread
        try:
            out["result"] = solve(taken)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            out["error"] = exc

    worker = threading.Thread(target=work, name="lenticad-solve", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(PROGRESS_POLL_S)
            report(int(min(taken[1], rows)))
    except BaseException:
        taken[0] = rows  # no thread takes another scanline
        worker.join()
        raise
    if "error" in out:
        raise out["error"]  # type: ignore[misc]
    return out["result"]  # type: ignore[return-value]


def width_tables(candidates: tuple[int, ...], regular: tuple[int, ...], U: int):
    """The kernels' width tables for ``candidates`` and the ``regular`` baselines (the bare pixel always in):
    ((all widths, width_ptr, bin_ptr, bin_u, bin_wt), the DP's mask of candidates, the regular widths' indices,
    the bare pixel's index)."""
    all_widths = np.asarray(sorted(set(candidates) | set(regular) | {1}), dtype=np.int64)
    width_ptr, bin_ptr, bin_u, bin_wt = angular_bins(U, all_widths)
    dp_mask = np.isin(all_widths, candidates)
    index = {int(w): i for i, w in enumerate(all_widths)}
    regular_k = np.asarray([index[w] for w in regular], dtype=np.int64)
    return WidthSet((all_widths, width_ptr, bin_ptr, bin_u, bin_wt), dp_mask, regular_k, index[1])


def distribute_scanline(
    epi: np.ndarray,
    widths: Sequence[int],
    *,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
) -> ScanlineLayout:
    """Optimal elements of one scanline under the exact box error (or the optics model).

    Parameters
    ----------
    epi : (U, n, C) array
        One scanline's EPI: U angular samples, n columns, C channels (a 2-D (U, n) array is one channel).
    widths : sequence of int
        Candidate element widths in pixels.
    error_model : "pinhole" or "optics"
        The paper's box error, or the error through each width's transfer matrix
        (:mod:`lenticad.solver.optics_model`).
    transfer : dict int -> (U, w) array, optional
        With ``optics``: the transfer matrix of each lens width (a perfect lens where absent).

    Returns
    -------
    ScanlineLayout
        ``.widths`` left to right summing to n, ``.error`` the minimum total error, ``.pixels``
        per element an array (w, C) indexed by angular bin.
    """
    epi = np.asarray(epi)
    if epi.ndim == 2:
        epi = epi[:, :, None]
    if epi.ndim != 3:
        raise ParameterError(f"epi: expected an array shaped (U, n, C), got shape {epi.shape}")
    grid = _check_grid(epi[:, None], "epi")
    candidates = check_widths(widths)
    check_error_model(error_model, transfer)
    n = grid.shape[2]
    check_tileable(candidates, n)
    widths_set = width_tables(candidates, (), grid.shape[0])
    tt = transfer_tables(widths_set.tables[0], grid.shape[0], error_model, transfer)
    res = run_block(grid, (0, 1), 0, widths_set, None, tt)
    w = res.widths[0].astype(np.int64)
    starts = np.concatenate(([0], np.cumsum(w)[:-1]))
    pixels = [res.pixels[0, s : s + wi].copy() for s, wi in zip(starts, w)]
    return ScanlineLayout(widths=w, error=float(res.objective[0]), pixels=pixels)


@dataclass(frozen=True, eq=False)
class DistributeOptions:
    """How :func:`distribute` solves (each field as its docstring says), validated when made: a bad weight,
    window, block size or error model raises a one-line :class:`ParameterError` naming the field."""

    weight: float | None = None
    window: int = 0
    block_rows: int = 32
    error_model: str = "pinhole"
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None
    viewing: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "weight", check_weight(self.weight))
        object.__setattr__(self, "window", check_window(self.window))
        check_error_model(self.error_model, self.transfer)
        if self.block_rows < 1:
            raise ParameterError(f"`block_rows`: expected >= 1, got {self.block_rows}")

    def values(self) -> tuple:
        """(weight, window, block_rows, error_model, transfer, viewing)."""
        return self.weight, self.window, self.block_rows, self.error_model, self.transfer, self.viewing


_OPTION_FIELDS = frozenset(f.name for f in fields(DistributeOptions))


def distribute(
    grid: np.ndarray,
    widths: Sequence[int],
    options: DistributeOptions | None = None,
    *,
    sampling: Sampling | None = None,
    progress: Callable[[int, int], None] | bool = True,
    **keywords,
) -> Layout:
    """Optimal layout of every scanline of a display grid.

    Parameters
    ----------
    grid : (U, rows, n, C) float32 or float64 array
        The light field resampled to the print's sampling (angular samples first).
    widths : sequence of int
        Candidate element widths in pixels (1 = bare "no lens" pixel).
    options : DistributeOptions, optional
        The fields below from ``weight`` to ``viewing`` as one object; each may also be given as a keyword
        (a keyword overrides the object's field).
    sampling : Sampling, optional
        Physical sampling to record in the layout; by default only the grid's shape.
    progress : bool or callable(done, total)
        True shows a Rich progress bar. A callable is told the scanlines done after each block (with a
        window) or every :data:`PROGRESS_POLL_S` seconds (without), and at the end.
    weight : float in [0, 1] or None
        Spatial/angular weighting factor ``a`` (see :mod:`lenticad.solver.errors`); None is the
        exact box error.
    window : int >= 0
        Multi-scanline window half-width ``k``: a lens's error is summed over scanlines r-k..r+k.
    block_rows : int
        With a window: scanlines solved per block, which bounds the memory of their error tables. Without
        one, every scanline is solved in one parallel call and each thread holds one scanline's tables.
    error_model : "pinhole" or "optics"
        ``pinhole``: the paper's box error (each bin shows the mean of its rays). ``optics``: the error
        of the bounded pixel solve through each width's transfer matrix (``transfer``; a perfect lens
        where absent), see :mod:`lenticad.solver.optics_model`. :func:`lenticad.optimize` defaults to
        ``optics`` with the designed lenses of the profile; this low-level function has no profile and
        defaults to ``pinhole``.
    transfer : dict int -> (U, w) array or LensTransfer, optional
        Transfer matrix of each lens width, for ``optics``; a :class:`~lenticad.solver.landing.LensTransfer`
        also says which light reaches the neighbours, so width steps are charged the backlight they show.
    viewing : Viewing, optional
        Where the viewer will be (:class:`~lenticad.solver.optics_model.Viewing`): every angular sample of
        a lens (its spread, residual and step backlight) counts by how much of the viewer's path sees it.
        None: every direction of the field alike.
    **keywords
        The fields of :class:`DistributeOptions` (those above), and what is passed to
        :class:`~lenticad.layout.Layout` (``profile``, ``values``, ``source``, ...).
    """
    layout_fields = {key: value for key, value in keywords.items() if key not in _OPTION_FIELDS}
    option_fields = {key: value for key, value in keywords.items() if key in _OPTION_FIELDS}
    opts = DistributeOptions(**option_fields) if options is None else replace(options, **option_fields)
    weight, window, block_rows, error_model, transfer, viewing = opts.values()
    grid = _check_grid(grid)
    candidates = check_widths(widths)
    U, rows, n, C = grid.shape
    check_tileable(candidates, n)
    regular = regular_widths(candidates, n)
    widths_set = width_tables(candidates, regular, U)
    tables = widths_set.tables
    tt = transfer_tables(tables[0], U, error_model, transfer, viewing)

    all_widths: list[np.ndarray] = []
    objective = np.empty(rows)
    exact_error = np.empty(rows)
    regular_rows = np.empty((rows, len(regular)))
    pixels = np.empty((rows, n, C))

    def run(report: Callable[[int], None]) -> None:
        if window == 0:  # one parallel call for every scanline (each thread holds one scanline's tables)

            def solve(taken: np.ndarray) -> _BlockResult:
                return run_block(grid, (0, rows), 0, widths_set, weight, tt, BlockBuffers(None, pixels, taken=taken))

            if progress is False:  # nobody to tell: solved in this thread (no worker to start, ~1 ms)
                res = solve(np.zeros(2, dtype=np.int64))
            else:
                res = solve_with_progress(solve, rows, report)
            all_widths.extend(res.widths)
            objective[:] = res.objective
            exact_error[:] = res.exact_error
            regular_rows[:] = res.regular_error
            report(rows)
            return
        work = np.empty(block_work_size(block_rows, window, len(tables[0]), grid.shape, weight is not None, tt))
        elem_buf = np.empty((min(block_rows, rows), n), dtype=np.int32)
        for lo in range(0, rows, block_rows):
            hi = min(rows, lo + block_rows)
            res = run_block(grid, (lo, hi), window, widths_set, weight, tt, BlockBuffers(work, pixels[lo:hi], elem_buf))
            all_widths.extend(res.widths)
            objective[lo:hi] = res.objective
            exact_error[lo:hi] = res.exact_error
            regular_rows[lo:hi] = res.regular_error
            report(hi)

    _reporting(run, progress, rows)
    counts = np.asarray([w.size for w in all_widths], dtype=np.int64)
    row_offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    flat = np.concatenate(all_widths).astype(np.int32) if all_widths else np.zeros(0, np.int32)
    if sampling is None:
        sampling = Sampling(columns=n, rows=rows, angular_samples=U, channels=C)
    regular_error = {w: math.fsum(regular_rows[:, i]) for i, w in enumerate(regular)}
    return Layout(
        sampling=sampling,
        widths=flat,
        row_offsets=row_offsets,
        pixels=pixels,
        row_error=exact_error,
        row_objective=objective,
        candidate_widths=candidates,
        regular_error=regular_error,
        weight=weight,
        window=window,
        error_model=error_model,
        viewing=viewing_record(viewing) if error_model == "optics" else None,
        **layout_fields,
    )


def _reporting(run: Callable[[Callable[[int], None]], None], progress, rows: int) -> None:
    """``run(report)`` with ``report(done)`` telling ``progress``: True a Rich bar on stderr (none where stderr is
    no terminal, never on a script's stdout), a callable ``progress(done, rows)``, else nobody."""
    if progress is True:
        from rich.console import Console
        from rich.progress import Progress

        err = Console(stderr=True)
        with Progress(transient=True, console=err, disable=not err.is_terminal) as bar:
            task = bar.add_task("solving scanlines", total=rows)
            run(lambda done: bar.update(task, completed=done))
    elif callable(progress):
        run(lambda done: progress(done, rows))
    else:
        run(lambda done: None)


def regular_layout(
    grid: np.ndarray,
    width: int,
    *,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
    viewing=None,
    **layout_fields,
) -> Layout:
    """The regular lenticular of ``width`` (see :func:`regular_widths`) of a grid, as a Layout with
    its pixels and errors under ``error_model`` (``grid`` (U, rows, n, C); box means for the pinhole
    model, the bounded optics solve for ``optics``)."""
    grid = _check_grid(grid)
    check_error_model(error_model, transfer)
    U, rows, n, C = grid.shape
    if not 1 <= width <= n:
        raise ParameterError(f"regular width: expected 1..{n}, got {width}")
    line = [width] * (n // width) + [1] * (n % width)
    tables, dp_mask, regular_k, one_k = width_tables((1, width), (), U)
    all_widths, width_ptr, bin_ptr, bin_u, bin_wt = tables
    tt = transfer_tables(all_widths, U, error_model, transfer, viewing)
    index = {int(w): i for i, w in enumerate(all_widths)}
    pixels = np.empty((rows, n, C))
    errors = np.empty(rows)
    xc = np.empty((C, U, n))
    ref = np.empty(C)
    pe = np.empty(n + 1)
    table = np.empty((all_widths.size, n))
    lt, rt = np.zeros((2 * table.shape[0], n)), np.zeros((2 * table.shape[0], n))  # beside deeper / shallower
    if tt is not None:
        max_w = int(all_widths.max())
        pu, xbar, pv, gv = (
            np.empty((C, U, n + 1)),
            np.empty((C, U)),
            np.empty((C, max_w)),
            np.empty(scratch_size(max_w, U)),
        )
    ks = [index[w] for w in line]
    starts = np.concatenate(([0], np.cumsum(line)[:-1])).astype(np.int64)
    for r in range(rows):
        block = np.ascontiguousarray(grid[:, r : r + 1])
        centre_with_energy(block, 0, xc, ref, pe)
        if tt is None:
            exact_error_table(xc, all_widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, table)
        else:
            optics_error_table(xc, ref, all_widths, tt, pe, pu, xbar, pv, gv, table, False, 0.5, table, lt, rt)
        for w, k, s in zip(line, ks, starts):
            if tt is None:
                lens_pixels(block, 0, ref, s, w, width_ptr[k], bin_ptr, bin_u, bin_wt, pixels[r])
            else:
                optics_lens_pixels(pu, ref, s, w, k, tt, xbar, pv, gv, pixels[r])
        errors[r] = sequence_error(table, lt, rt, ks, starts, tt is not None and bool(tt.steps[0]))
    widths = np.tile(np.asarray(line, dtype=np.int32), rows)
    offsets = np.arange(rows + 1, dtype=np.int64) * len(line)
    sampling = layout_fields.pop("sampling", None) or Sampling(columns=n, rows=rows, angular_samples=U, channels=C)
    return Layout(
        sampling=sampling,
        widths=widths,
        row_offsets=offsets,
        pixels=pixels,
        row_error=errors,
        row_objective=errors.copy(),
        candidate_widths=(1, width),
        error_model=error_model,
        viewing=viewing_record(viewing) if error_model == "optics" else None,
        regular_px=int(width),
        **layout_fields,
    )


def sequence_error(table: np.ndarray, lt: np.ndarray, rt: np.ndarray, ks, starts, steps: bool) -> float:
    """Error of one scanline's elements (width indices ``ks`` at ``starts``, widths ascending with the index) from
    its tables (K, n): each element's own error, plus with ``steps`` its step costs (2K, n) at every width step
    (row ``k`` beside a wider, deeper neighbour, row ``K + k`` beside a narrower one) and at the print's edges."""
    K = table.shape[0]
    terms = [table[k, s] for k, s in zip(ks, starts)]
    if steps:
        for i, (k, s) in enumerate(zip(ks, starts)):
            if i == 0:
                terms.append(lt[k, s])
            elif ks[i - 1] != k:
                terms.append(lt[k if ks[i - 1] > k else K + k, s])
            if i == len(ks) - 1:
                terms.append(rt[k, s])
            elif ks[i + 1] != k:
                terms.append(rt[k if ks[i + 1] > k else K + k, s])
    return math.fsum(terms)


def layout_model_error(
    grid: np.ndarray,
    layout: Layout,
    *,
    error_model: str = "pinhole",
    transfer: Mapping[int, np.ndarray | LensTransfer] | None = None,
    viewing=None,
) -> tuple[float, dict[int, float]]:
    """Total error of ``layout``'s elements and of each regular lenticular of ``layout.regular_error``
    under ``error_model`` (each element's pixels solved by that model), on ``grid`` (U, rows, n, C).

    How a layout solved with one model scores under the other (``psnr.json`` reports both).
    """
    grid = _check_grid(grid)
    check_error_model(error_model, transfer)
    U, rows, n, C = grid.shape
    regular = tuple(sorted(layout.regular_error))
    widths_used = {int(w) for w in np.unique(layout.widths)}
    tables, _, _, _ = width_tables(tuple(sorted(widths_used | {1})), regular, U)
    all_widths, width_ptr, bin_ptr, bin_u, bin_wt = tables
    tt = transfer_tables(all_widths, U, error_model, transfer, viewing)
    index = {int(w): i for i, w in enumerate(all_widths)}
    xc, ref, pe = np.empty((C, U, n)), np.empty(C), np.empty(n + 1)
    table = np.empty((all_widths.size, n))
    max_w = int(all_widths.max())
    pu, xbar, pv, gv = np.empty((C, U, n + 1)), np.empty((C, U)), np.empty((C, max_w)), np.empty(scratch_size(max_w, U))
    lt, rt = np.zeros((2 * table.shape[0], n)), np.zeros((2 * table.shape[0], n))  # beside deeper / shallower
    steps = tt is not None and bool(tt.steps[0])
    adaptive = np.zeros(rows)
    reg = np.zeros((rows, len(regular)))
    for r in range(rows):
        centre_with_energy(np.ascontiguousarray(grid[:, r : r + 1]), 0, xc, ref, pe)
        if tt is None:
            exact_error_table(xc, all_widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, table)
        else:
            optics_error_table(xc, ref, all_widths, tt, pe, pu, xbar, pv, gv, table, False, 0.5, table, lt, rt)
        w_row = layout.scanline_widths(r).astype(np.int64)
        starts = np.concatenate(([0], np.cumsum(w_row)[:-1]))
        adaptive[r] = sequence_error(table, lt, rt, [index[int(w)] for w in w_row], starts, steps)
        for i, w in enumerate(regular):
            line = [w] * (n // w) + [1] * (n % w)
            reg[r, i] = sequence_error(
                table, lt, rt, [index[v] for v in line], np.concatenate(([0], np.cumsum(line)[:-1])), steps
            )
    return math.fsum(adaptive), {w: math.fsum(reg[:, i]) for i, w in enumerate(regular)}
