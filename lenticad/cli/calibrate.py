"""``lenticad calibrate``: the calibration print."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..cad.options import ExportOptions
from ..exceptions import ParameterError
from ..output import check_output_folder, staged_output
from .export import _export
from .options import (
    OutOpt,
    ProfileOpt,
)
from .ui import (
    console,
)


def calibrate_cmd(
    out: Path = OutOpt,
    profile: str = ProfileOpt,
    steps: int = typer.Option(11, "--steps", help="Steps of the black-thickness wedge."),
) -> None:
    """Write a test print: a black step wedge and the lens strip (one scanline of every lens width), with its guide."""
    from ..cad.calibrate import calibration_layout
    from ..layout import save_layout
    from ..profiles import load_profile

    if steps < 2:
        raise ParameterError(f"--steps: expected >= 2, got {steps}")
    from ..cad.calibrate import calibration_guide

    prof = load_profile(profile)
    layout = calibration_layout(prof, steps=steps)
    guide, csv_lines = calibration_guide(prof, layout)
    check_output_folder(out, command="calibrate")
    _export(layout, prof, out, ExportOptions(name="calibration", gray="luminance"), command="export")
    chart_guide = None
    if prof.colour is not None:  # the colour chart's print (one patch per stack, under flat clear) beside it
        from ..cad.calibrate import colour_chart

        chart_prof, chart_layout, stacks, chart_guide = colour_chart(prof)
        options = ExportOptions(name="colour_chart")
        _export(chart_layout, chart_prof, out / "colour_chart", options, command="export", voxel_stacks=stacks)
    with staged_output(out, "calibrate") as tmp:
        save_layout(layout, tmp)
        (tmp / "calibration.json").write_text(json.dumps(guide, indent=1) + "\n", encoding="utf-8")
        (tmp / "lens_profiles.csv").write_text("\n".join(csv_lines) + "\n", encoding="utf-8")
        if chart_guide is not None:  # the colour chart's patches: every stack of the colour layer, and where
            from ..fabricate.colour_fit import chart_csv

            (tmp / "colour_chart.csv").write_text(chart_csv(prof.colour, prof.layer_mm), encoding="utf-8")
            (tmp / "colour_chart.json").write_text(json.dumps(chart_guide, indent=1) + "\n", encoding="utf-8")
    console.print(
        f"wrote the calibration print into {out}: the step wedge and the lens strip (calibration.json says where "
        "each row is; lens_profiles.csv the predicted lens profiles; measure one lens, then lenticad fit-surface)"
    )
    if chart_guide is not None:
        console.print(
            f"wrote the colour chart's print into {out / 'colour_chart'}: {len(chart_guide['patches'])} patches of "
            f"{chart_guide['patch_mm']:g} mm, one stack each (colour_chart.csv lists them, colour_chart.json says "
            "where each lies); print it, measure every patch, then lenticad fit-colour MEASURED.csv --profile "
            + prof.name
        )
