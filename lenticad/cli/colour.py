"""``lenticad fit-colour``: a colour printer's resin model fitted to a measured colour chart."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.table import Table

from ..exceptions import ParameterError
from .options import ProfileOpt
from .ui import stdout

# numpy is imported where it is used: the CLI starts without it (a Ctrl-C during its import would print a
# traceback from C; tests/test_cli.py presses it then)
if TYPE_CHECKING:
    import numpy as np

SPACES = ("srgb", "linear", "lab")


def read_measurements(path: Path, patches: int, space: str) -> tuple[np.ndarray, np.ndarray]:
    """(patch numbers (K,), linear RGB (K, 3)) of a measured chart CSV: a header line, then ``patch,v1,v2,v3``
    per patch (sRGB or linear RGB in [0, 1], or CIELAB D65 L, a, b); a malformed file is refused by name."""
    import numpy as np

    try:
        data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#", skiprows=1)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"{path}: expected a CSV with a header and rows patch,v1,v2,v3 ({exc})") from None
    if data.shape[1] != 4 or data.shape[0] == 0:
        raise ParameterError(f"{path}: expected rows of 4 columns patch,v1,v2,v3, got {data.shape[1]} columns")
    ids = data[:, 0]
    if np.any(ids != np.round(ids)) or np.any(ids < 0) or np.any(ids >= patches):
        raise ParameterError(f"{path}: patch numbers must be whole numbers 0..{patches - 1} (colour_chart.csv's)")
    if len(set(ids.astype(int))) != len(ids):
        raise ParameterError(f"{path}: a patch is measured twice")
    values = data[:, 1:]
    if space == "lab":
        from skimage.color import lab2rgb

        if np.any(values[:, 0] < 0) or np.any(values[:, 0] > 100):
            raise ParameterError(f"{path}: CIELAB L must be in [0, 100]")
        values = lab2rgb(values[None], illuminant="D65")[0]
        space = "srgb"
    if np.any(~np.isfinite(values)) or np.any(values < 0) or np.any(values > 1):
        raise ParameterError(f"{path}: {space} values must be in [0, 1]")
    from ..color import to_linear

    return ids.astype(np.int64), to_linear(values, "srgb") if space == "srgb" else values


def fit_colour_cmd(
    measured: Path = typer.Argument(
        ..., help="CSV of the printed colour chart: a header, then patch,v1,v2,v3 per measured patch."
    ),
    profile: str = ProfileOpt,
    space: str = typer.Option("srgb", "--space", help="What v1..v3 are: srgb (0-1), linear (0-1) or lab (D65)."),
) -> None:
    """Fit a colour printer's resin absorptions and white to the measured patches of `lenticad calibrate`'s
    colour chart (colour_chart.csv names each patch's layers of each resin)."""
    from ..fabricate.colour_fit import chart_stacks, fit_colour_model, fit_toml
    from ..profiles import load_profile

    prof = load_profile(profile)
    if prof.colour is None:
        raise ParameterError(f"--profile: {prof.name} has no [colour] section: it prints no colour chart")
    if space not in SPACES:
        raise ParameterError(f"--space: expected one of {', '.join(SPACES)}, got {space!r}")
    counts = chart_stacks(prof.colour, prof.layer_mm)
    ids, linear = read_measurements(measured, counts.shape[0], space)
    try:
        fit = fit_colour_model(counts[ids], linear, prof.colour, prof.layer_mm)
    except ValueError as exc:
        raise ParameterError(f"{measured}: {exc}") from None
    t = Table(title=f"{measured.name}: {fit.patches} patches fitted, rms residual {fit.rms_linear:.4f} (linear RGB)")
    for col in ("resin", "absorption R (1/mm)", "G", "B"):
        t.add_column(col, justify="right")
    for m, a in zip(prof.colour.halftone_materials, fit.absorption_per_mm):
        t.add_row(m.name, *(f"{v:.3f}" for v in a))
    stdout.print(t)
    stdout.print("put in your profile's [colour] section and its materials:", markup=False)
    stdout.print(fit_toml(fit, prof.colour), markup=False)
