"""The export's options as objects: what a print is built as (:class:`ExportOptions`) and how the export runs
(:class:`ExportRun`), each validated once where it is made, naming the field at fault.

The CLI builds both once from its flags; :func:`lenticad.cad.export.export_print` takes them; the strip tasks
carry the options themselves (:class:`~lenticad.cad.tasks.PartTask`), and the resume fingerprint and the
manifest's ``export`` record come from :meth:`ExportOptions.record`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

from ..exceptions import ParameterError
from ..kinds import StepWriter
from ..kinds import names as kind_names

#: The finest chordal tolerance an export accepts, as a part of the profile's layer
MIN_TOLERANCE_PER_LAYER = 5e-4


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


@dataclass(frozen=True)
class ExportOptions:
    """What an export builds and writes (see :func:`lenticad.cad.export.export_print` for each field's meaning).

    Validated when made: a bad file stem, tolerance, STEP writer or ``black_lift`` raises a one-line
    :class:`~lenticad.exceptions.ParameterError` naming the field. ``pcurves`` implies OCCT's STEP writer
    (parametric curves come from its translator): :attr:`writer` is the one that writes.
    """

    name: str = "print"
    tolerance_mm: float = 1e-3
    pcurves: bool = False
    step: bool = True
    step_compress: bool = False
    step_writer: str = "lenticad"
    assembly: bool = False
    assembly_colours: bool = False
    model: str = "aspheric"
    image_surface: str = "planar"
    gray: str = "color2gray"
    max_black_mm: float | None = None
    tiling: bool = True
    rotation: Any = None  # a LensRotation (lenticad.solver.lenses), or None: upright lenses
    black_lift: float = 0.0
    layout_files: bool = False
    backlight_fit: str = "per-lens"

    def __post_init__(self) -> None:
        try:
            tolerance = float(self.tolerance_mm)
        except (TypeError, ValueError):
            tolerance = math.nan
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ParameterError(f"`tolerance_mm`: expected a positive chordal tolerance, got {self.tolerance_mm}")
        from ..output import check_name

        check_name(self.name)
        if self.step_writer not in kind_names(StepWriter):
            raise ParameterError(
                f"`step_writer`: expected one of {', '.join(kind_names(StepWriter))}, got {self.step_writer!r}"
            )
        object.__setattr__(self, "black_lift", check_black_lift(self.black_lift))

    @property
    def writer(self) -> str:
        """The STEP writer that writes: ``step_writer``, or ``"occt"`` with ``pcurves``."""
        return "occt" if self.pcurves else self.step_writer

    def check_for(self, profile) -> None:
        """Refuse, in one line, a tolerance finer than the ``profile``'s printer resolves."""
        floor = profile.layer_mm * MIN_TOLERANCE_PER_LAYER
        if self.tolerance_mm < floor:
            raise ParameterError(
                f"`tolerance_mm`: {self.tolerance_mm:g} mm is finer than any printer resolves (below {floor:g} mm, a "
                f"{1 / MIN_TOLERANCE_PER_LAYER:g}th of the {profile.layer_mm:g} mm layer); the default is 0.001 mm"
            )

    def record(self) -> dict[str, Any]:
        """The options every exported file depends on, JSON-ready: the resume fingerprint's and the manifest's."""
        rotation = self.rotation
        return dict(
            name=self.name,
            tolerance_mm=self.tolerance_mm,
            pcurves=self.pcurves,
            step=self.step,
            step_compress=self.step_compress,
            step_writer=self.writer,
            assembly=self.assembly,
            assembly_colours=self.assembly_colours,
            model=self.model,
            image_surface=self.image_surface,
            gray=self.gray,
            max_black_mm=self.max_black_mm,
            tiling=self.tiling,
            rotation=None if rotation is None else [rotation.viewer_distance_mm, rotation.step_deg],
            **({"black_lift": float(self.black_lift)} if self.black_lift else {}),
        )


@dataclass(frozen=True)
class ExportRun:
    """How an export runs, none of which changes its files.

    Attributes
    ----------
    jobs : int, optional
        Parallel processes (default: one per core).
    resume : bool
        Keep the tasks an interrupted export into the same folder finished (recorded in ``.parts/``).
    tiles : set of int, optional
        Export only those tiles (strip indices; the manifest says the export is partial).
    memory_gb : float, optional
        Bound on the meshing's estimated memory (default: what is available now).
    map_tasks : callable(func, tasks), optional
        Runs the strip tasks (default: a local process pool of ``jobs``; see :mod:`lenticad.executors`).
    progress, design_progress : callable(done, total), optional
        Told after each tile's task / each rotated lens design.
    """

    jobs: int | None = None
    resume: bool = False
    tiles: frozenset[int] | None = None
    memory_gb: float | None = None
    map_tasks: Callable | None = None
    progress: Callable[[int, int], None] | None = None
    design_progress: Callable[[int, int], None] | None = None

    def __post_init__(self) -> None:
        jobs = self.jobs
        if jobs is not None and not (isinstance(jobs, int) and not isinstance(jobs, bool) and jobs >= 1):
            raise ParameterError(f"`jobs`: expected a whole number of worker processes >= 1, got {jobs!r}")
        if self.tiles is not None:
            object.__setattr__(self, "tiles", frozenset(self.tiles))


_OPTION_FIELDS = frozenset(f.name for f in fields(ExportOptions))
_RUN_FIELDS = frozenset(f.name for f in fields(ExportRun))


def _unknown(keywords: dict[str, Any], known: frozenset[str], what: str) -> None:
    unknown = sorted(set(keywords) - known)
    if unknown:
        raise ParameterError(f"export: unknown option(s) {', '.join(unknown)}; expected fields of {what}")


def options_with(options: ExportOptions | None, keywords: dict[str, Any]) -> ExportOptions:
    """``options`` (defaults where None) with ``keywords`` naming its fields applied; any other keyword is a
    one-line :class:`ParameterError`."""
    _unknown(keywords, _OPTION_FIELDS, f"ExportOptions ({', '.join(sorted(_OPTION_FIELDS))})")
    if options is None:
        return ExportOptions(**keywords)
    return replace(options, **keywords) if keywords else options


def split_export_keywords(
    options: ExportOptions | None, run: ExportRun | None, keywords: dict[str, Any]
) -> tuple[ExportOptions, ExportRun]:
    """``options`` and ``run`` (defaults where None) with ``keywords`` naming their fields applied: the keyword
    form of :func:`~lenticad.cad.export.export_print` (``tolerance_mm=0.002, jobs=2``). An unknown keyword is a
    one-line :class:`ParameterError`."""
    _unknown(
        keywords,
        _OPTION_FIELDS | _RUN_FIELDS,
        f"ExportOptions ({', '.join(sorted(_OPTION_FIELDS))}) or ExportRun ({', '.join(sorted(_RUN_FIELDS))})",
    )
    theirs = {k: v for k, v in keywords.items() if k in _RUN_FIELDS}
    options = options_with(options, {k: v for k, v in keywords.items() if k in _OPTION_FIELDS})
    run = ExportRun(**theirs) if run is None else (replace(run, **theirs) if theirs else run)
    return options, run
