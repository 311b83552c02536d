"""``lenticad export``: the print files of a layout."""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import typer
from rich.table import Table

from ..exceptions import ParameterError
from ..output import check_output_folder, staged_output
from .layouts import _layout_source, _profile_for, _read_as_solved
from .options import (
    AssemblyOpt,
    BacklightOpt,
    BlackLiftOpt,
    DaskOpt,
    ExportProfileOpt,
    GrayOpt,
    JobsOpt,
    JsonOpt,
    MaxBlackOpt,
    NameOpt,
    OutOpt,
    StepCompressOpt,
    StepOpt,
    StepWriterOpt,
    ToleranceOpt,
    _executor,
)
from .ui import (
    BacklightChoice,
    GrayChoice,
    ImageSurfaceChoice,
    ModelChoice,
    StepWriterChoice,
    _emit_json,
    _heartbeat,
    _json_mode,
    _piped,
    _stages,
    _v,
    console,
    for_user,
    stdout,
)

#: The flags of ``export``/``run`` that become :class:`~lenticad.cad.options.ExportOptions` fields as they are
_EXPORT_FLAGS = ("name", "tolerance_mm", "step", "step_compress", "assembly", "max_black_mm", "black_lift")


def export_options_of(flags: dict, **fields):
    """The :class:`~lenticad.cad.options.ExportOptions` of a command's flag values (``flags``, by parameter name;
    a command passes ``locals()``), choices as their plain values, ``fields`` (the command's own) on top."""
    from ..cad.options import ExportOptions

    return ExportOptions(
        step_writer=_v(flags["step_writer"]),
        model=_v(flags["model"]),
        image_surface=_v(flags["image_surface"]),
        gray=_v(flags["gray"]),
        backlight_fit=_v(flags["backlight"]),
        **{name: flags[name] for name in _EXPORT_FLAGS},
        **fields,
    )


def _fitted_backlight(layout, prof, options, bar, beat):
    """The colour backlight fitted through the print (``--backlight traced``, a colour layout), with its progress
    bar and heartbeat; None otherwise (the export then writes the paper's per-lens colours, or none for gray; a
    colour printer's print has an opaque colour image plane and no backlight)."""
    if not (layout.sampling.channels == 3 and options.backlight_fit == BacklightChoice.traced):
        return None
    if prof.colour is not None:
        return None
    from ..simulation.backlight_fit import traced_backlight
    from ..solver.lenses import lens_designs

    fit_task = bar.add_task("fitting the colour backlight through the print", total=layout.rows)
    fit_tick = beat.stage("fitting the colour backlight through the print") if beat else None
    backlight = traced_backlight(
        layout,
        prof,
        lens_designs(layout, prof, model=options.model, image_surface=options.image_surface),
        gray=options.gray,
        rotation=options.rotation,
        black_lift=options.black_lift,
        progress=lambda done, total: (
            bar.update(fit_task, completed=done, total=total),
            fit_tick and fit_tick(done, total),
        ),
    )
    bar.update(fit_task, visible=False)
    return backlight


def _export(
    layout, prof, out: Path, options, run=None, *, command: str | None = None, inputs=(), voxel_stacks=None
) -> dict:
    """Export ``layout`` into ``out`` (staged; ``run.resume``: in place) with ``options`` (an
    :class:`~lenticad.cad.options.ExportOptions`) and ``run`` (an :class:`~lenticad.cad.options.ExportRun`, whose
    progress this fills in), showing progress bars and the strips' table; returns the manifest. ``voxel_stacks``:
    a colour print's stacks as given (:func:`lenticad.cad.export.export_print`; the colour chart)."""
    import warnings
    from dataclasses import replace

    from rich.progress import Progress

    from ..cad.export import export_print
    from ..cad.options import ExportRun

    run = ExportRun() if run is None else run
    resume, rotation, name = run.resume, options.rotation, options.name
    previous = _manifest_files(out)  # what an earlier export into -o wrote (never a user's own file)
    staging = _resume_into(out, command) if resume else staged_output(out, command, inputs)
    with (
        staging as tmp,
        Progress(console=console, transient=True, disable=_piped()) as bar,
        _heartbeat() as beat,
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        lens_task = bar.add_task("designing rotated lenses", total=None, visible=rotation is not None)
        task = bar.add_task("exporting strips", total=None)
        backlight = _fitted_backlight(layout, prof, options, bar, beat)
        tick = (
            beat.stage("exporting strips (meshes, 3MF, STL, STEP; each worker compiles its kernels once)")
            if beat
            else None
        )
        if layout.sampling.channels != 3:
            options = replace(options, backlight_fit="none (a gray layout: white)")
        run = replace(
            run,
            progress=lambda done, total: (bar.update(task, completed=done, total=total), tick and tick(done, total)),
            design_progress=lambda done, total: bar.update(lens_task, completed=done, total=total),
        )
        manifest = export_print(layout, prof, tmp, options, run, backlight=backlight, voxel_stacks=voxel_stacks)
    for w in caught:
        console.print(f"lenticad: warning: {for_user(w.message)}", markup=False, highlight=False)
    stale = sorted(previous - _manifest_files(out))
    for rel in stale:  # an earlier export's files this one did not write again (fewer tiles, another name)
        (out / rel).unlink(missing_ok=True)
    if resume and command is not None:  # written in place: the folder's record follows here (staging does it else)
        from ..run_record import record_in_place

        written = sorted(_manifest_files(out) | {"manifest.json"})
        stale = sorted({*stale, *record_in_place(out, command, written, inputs)})
    if stale:
        console.print(
            f"removed {len(stale)} file(s) of the previous export in {out}: {', '.join(stale[:4])}"
            + (" ..." if len(stale) > 4 else ""),
            markup=False,
            highlight=False,
        )
    tl = manifest["tiles"]
    shown = f"{len(manifest['strips'])} of {tl['total']}" if tl["partial"] else str(tl["total"])
    t = Table(
        title=f"{name}: {shown} tile(s) ({tl['row_strips']} strip(s) x {tl['columns']} column(s)), "
        f"{manifest['wall_time_s']:.1f} s"
    )
    black = "image plane + baffles (cm3)" if "image_plane" in manifest else "black (cm3)"
    for col in ("tile", "column", "rows", "clear (cm3)", black, "triangles", "files (MB)"):
        t.add_column(col, justify="right")
    for st in manifest["strips"]:
        mats = st["materials"]
        t.add_row(
            str(st["index"]),
            str(st["column"]),
            f"{st['rows'][0]}-{st['rows'][1] - 1}",
            f"{mats['clear']['mesh_volume_mm3'] / 1e3:.2f}",
            f"{mats['black']['mesh_volume_mm3'] / 1e3:.2f}",
            str(mats["clear"]["triangles"] + mats["black"]["triangles"]),
            f"{sum(f['bytes'] for f in st['files'].values()) / 1e6:.1f}",
        )
    stdout.print(t)
    return manifest


@contextlib.contextmanager
def _resume_into(out: Path, command: str | None):
    """``export --resume`` writes straight into ``out`` (finished strips are kept for the next try), holding the
    folder's lock like a staged command."""
    from ..output import disk_full_reported
    from ..run_record import lock_output_folder, release_output_folder

    took = lock_output_folder(out, command or "lenticad")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with disk_full_reported(out):
            yield out
    finally:
        if took:
            release_output_folder(out)


def _resolved(layout, layout_path: Path, lightfield: Path | None, prof, model, image_surface):
    """``export --resolve``: the layout solved again for the lenses ``--model``/``--image-surface`` name (its
    input read as the solve read it), or the layout itself when they are its own lenses."""
    model = layout.lens_model if model is None else _v(model)
    image_surface = layout.image_surface if image_surface is None else _v(image_surface)
    if (model, image_surface) == (layout.lens_model, layout.image_surface):
        console.print(
            f"lenticad: --resolve: {layout_path} was solved for these lenses ({model}, {image_surface} image "
            "surface): nothing to solve again",
            markup=False,
            highlight=False,
        )
        return layout, False
    source = lightfield or _layout_source(layout, layout_path)
    if source is None:
        raise ParameterError(
            f"--resolve: the layout's input {layout.source or '(none recorded)'} is not found from here or beside "
            f"{layout_path}; give --lightfield"
        )
    from ..pipeline import resolve

    lf = _read_as_solved(layout, source)
    t0 = time.perf_counter()
    with _stages() as stage:
        new, _ = resolve(layout, lf, prof, model=model, image_surface=image_surface, on_stage=stage)
    console.print(
        f"solved {layout_path} again for {model} lenses on a {image_surface} image surface in "
        f"{time.perf_counter() - t0:.2f} s (total error {layout.error:.6g} for its own lenses, {new.error:.6g} "
        "for these); the print folder holds this layout (layout.json)",
        markup=False,
        highlight=False,
    )
    return new, True


def _manifest_files(out: Path) -> set[str]:
    """The files a lenticad manifest in ``out`` lists (plain names inside ``out``), or none."""
    try:
        m = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    if not isinstance(m, dict) or m.get("schema") != "lenticad.manifest":
        return set()
    from ..summary import manifest_files

    return set(manifest_files(m))


def _tile_set(spec: str | None) -> set[int] | None:
    """'0-3,7' -> {0, 1, 2, 3, 7}."""
    if spec is None:
        return None
    out: set[int] = set()
    try:
        for part in spec.split(","):
            a, _, b = part.strip().partition("-")
            lo, hi = int(a), int(b) if b else int(a)
            if lo < 0 or hi < lo:
                raise ValueError
            out.update(range(lo, hi + 1))
    except ValueError:
        raise ParameterError(f"--tiles: expected tile numbers and ranges like '0-3,7', got {spec!r}") from None
    return out


def _buildable(image_surface: str | None) -> bool:
    """False for an image surface the CAD export never builds (its own refusal then says so); True otherwise."""
    from ..optics.image_surfaces import image_surface_kind

    return image_surface is None or image_surface_kind(image_surface).printable


def _solved_lenses(layout, layout_path: Path, model, image_surface) -> tuple[str, str]:
    """The lens model and image surface to build: the layout's own (what its pixels were solved for); a
    ``--model`` / ``--image-surface`` naming other lenses is a mistake (the printed view would not be the
    solved one): re-solve with ``optimize --model ... --image-surface ...`` instead."""
    chosen = []
    # an image surface the export never builds is let through: the export's own refusal then says so
    for flag, asked, solved, buildable in (
        ("--model", model, layout.lens_model, True),
        ("--image-surface", image_surface, layout.image_surface, _buildable(_v(image_surface))),
    ):
        asked = solved if asked is None else _v(asked)
        if asked != solved and buildable:
            raise ParameterError(
                f"{flag} {asked}: {layout_path} was solved for {layout.lens_model} lenses on a "
                f"{layout.image_surface} image surface, and its pixels are right for those only; solve again with "
                f"lenticad optimize {flag} {asked}, or export with --resolve (or leave {flag} out)"
            )
        chosen.append(asked)
    return chosen[0], chosen[1]


def export_cmd(
    layout_path: Path = typer.Argument(..., metavar="LAYOUT", help="A layout.json written by optimize."),
    out: Path = OutOpt,
    profile: str | None = ExportProfileOpt,
    name: str = NameOpt,
    tolerance_mm: float = ToleranceOpt,
    pcurves: bool = typer.Option(
        False, "--pcurves/--no-pcurves", help="Write parametric curves into STEP (bigger, slower)."
    ),
    assembly: bool = AssemblyOpt,
    assembly_colours: bool = typer.Option(
        False,
        "--assembly-colours",
        help="Colour the assembly's parts (OCCT then writes its styles in a run-dependent order: same model, "
        "not the same bytes).",
    ),
    jobs: int | None = JobsOpt,
    model: ModelChoice | None = typer.Option(
        None,
        "--model",
        help="Lens model (default: the layout's; another one is refused, the pixels were solved for it, unless "
        "--resolve).",
    ),
    image_surface: ImageSurfaceChoice | None = typer.Option(
        None,
        "--image-surface",
        help="Image surface shape (default: the layout's; another one is refused unless --resolve).",
    ),
    gray: GrayChoice = GrayOpt,
    max_black_mm: float | None = MaxBlackOpt,
    black_lift: float = BlackLiftOpt,
    step: bool = StepOpt,
    step_compress: bool = StepCompressOpt,
    step_writer: StepWriterChoice = StepWriterOpt,
    backlight: BacklightChoice = BacklightOpt,
    memory_gb: float | None = typer.Option(
        None, "--memory-gb", help="Refuse meshes whose estimated size exceeds this (default: the memory available)."
    ),
    tiling: bool = typer.Option(True, "--tiling/--no-tiling", help="Split a print longer than a strip into strips."),
    dask: str | None = DaskOpt,
    resume: bool = typer.Option(
        False,
        "--resume",
        help="Write straight into OUT and skip the strip files an interrupted export already finished "
        "(manifest.json is written last).",
    ),
    rotate_to_mm: float | None = typer.Option(
        None,
        "--rotate-to-viewer-mm",
        help="Turn every lens towards a viewer this far in front of the print centre (paper 'Lens Rotation'); "
        "default: upright lenses.",
    ),
    rotation_step_deg: float = typer.Option(
        1.0,
        "--rotation-step-deg",
        help="Lens tilts are rounded to this step (one design per width and step; see benchmarks/RESULTS.md).",
    ),
    tiles: str | None = typer.Option(
        None,
        "--tiles",
        help="Export only these tiles, e.g. '0-3,7' (to share a print between machines; the manifest says it is "
        "partial).",
    ),
    resolve: bool = typer.Option(
        False,
        "--resolve",
        help="With --model/--image-surface naming other lenses than the layout's: solve the layout again for them "
        "(its input read as its solve read it; the print folder then holds the new layout.json).",
    ),
    lightfield: Path | None = typer.Option(
        None, "--lightfield", help="The layout's input, for --resolve (default: its recorded source, if it exists)."
    ),
    as_json: bool = JsonOpt,
) -> None:
    """Write STEP per material (--assembly: both as parts), 3MF, STL, inspect.scad, backlight, manifest.json."""
    from dataclasses import replace

    from ..cad.options import ExportRun
    from ..layout import load_layout
    from ..solver.lenses import LensRotation

    _json_mode(as_json)
    check_output_folder(out, command="export")
    t0 = time.perf_counter()
    rotation = None if rotate_to_mm is None else LensRotation(rotate_to_mm, rotation_step_deg)
    layout = load_layout(layout_path)
    prof = _profile_for(layout, profile)
    resolved = False
    if lightfield is not None and not resolve:
        raise ParameterError("--lightfield: the input is read only to solve the layout again; give --resolve too")
    if resolve and _buildable(_v(image_surface)):
        layout, resolved = _resolved(layout, layout_path, lightfield, prof, model, image_surface)
    model, image_surface = _solved_lenses(layout, layout_path, model, image_surface)
    options = export_options_of(
        locals(),
        pcurves=pcurves,
        assembly_colours=assembly_colours,
        tiling=tiling,
        rotation=rotation,
        layout_files=resolved,
    )
    run = ExportRun(jobs=jobs, resume=resume, tiles=_tile_set(tiles), memory_gb=memory_gb)
    with _executor(dask) as map_tasks:
        manifest = _export(
            layout, prof, out, options, replace(run, map_tasks=map_tasks), command="export", inputs=[layout_path]
        )
    console.print(f"wrote print files into {out}")
    if as_json:
        from ..summary import manifest_files, summary, written_files

        _emit_json(
            summary(
                "export",
                out,
                layout=layout,
                manifest=manifest,
                profile=prof,
                times_s={"export": time.perf_counter() - t0},
                files=written_files(out, [*manifest_files(manifest), "run.json"]),
            )
        )
