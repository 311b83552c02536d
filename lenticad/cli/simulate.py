"""``lenticad simulate``: views, EPIs, PSNR and the scene report of a layout."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from ..output import check_output_folder, staged_output
from .layouts import _layout_source, _profile_for, _read_as_solved
from .options import (
    ExportProfileOpt,
    OutOpt,
)
from .ui import (
    _print_psnr,
    _stages,
    console,
    stdout,
)


def simulate_cmd(
    layout_path: Path = typer.Argument(..., metavar="LAYOUT", help="A layout.json written by optimize."),
    out: Path = OutOpt,
    scene: Path | None = typer.Option(
        None,
        "--scene",
        help="Scene TOML: viewer path and effects (or 'auto'); adds the realistic simulation and report.",
    ),
    lightfield: Path | None = typer.Option(
        None,
        "--lightfield",
        help="The input light field, for PSNR/SSIM (default: the layout's source, if it still exists); read as the "
        "layout records its solve read it (--reverse, --grid).",
    ),
    profile: str | None = ExportProfileOpt,
) -> None:
    """Simulate the print: pinhole views, EPIs, psnr.json/png; with --scene the chosen physical effects and a report."""
    from ..layout import load_layout
    from ..simulation import simulate_pinhole

    check_output_folder(out, command="simulate")
    layout = load_layout(layout_path)
    grid = None
    sc = None
    if scene is not None:
        from ..simulation.scene import load_scene

        sc = load_scene(scene)
    source = lightfield or _layout_source(layout, layout_path)
    if source is None and layout.source:
        console.print(
            f"lenticad: warning: the layout's input {layout.source} is not found from here or beside "
            f"{layout_path}: no input EPI and no PSNR against it; give --lightfield",
            markup=False,
            highlight=False,
        )
    if source is not None:  # the input, whenever it can be found: input-vs-output EPI and the scene's metrics
        from ..lightfield import to_display_grid

        lf = _read_as_solved(layout, source)
        s = layout.sampling
        grid = to_display_grid(lf, s.angular_samples, s.rows, s.columns, layout.source_reading.get("filter", "cubic"))
    with staged_output(out, "simulate", [layout_path] + ([source] if source else [])) as tmp:
        with _stages() as stage:
            stage("simulating the pinhole views")
            table = simulate_pinhole(layout, tmp, grid=grid)
            if sc is not None:
                from ..simulation.report import run_scene

                stage("simulating the scene (designs, landing tables, effects, report)")
                result = run_scene(layout, _profile_for(layout, profile), sc, tmp, grid)
    _print_psnr(table)
    if sc is not None:
        t = Table(title="Scene simulation: effects")
        for col in ("effect", "simulated", "why"):
            t.add_column(col)
        for d in result["effects"]:
            t.add_row(d["effect"], "yes" if d["on"] else "no", d["reason"])
        stdout.print(t)
    console.print(f"wrote simulation into {out}")
