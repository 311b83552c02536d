"""The options the commands share (typer declarations), their parsers and the checks across them."""

from __future__ import annotations

import contextlib
from pathlib import Path

import typer

from ..exceptions import ParameterError
from .ui import (
    BacklightChoice,
    ErrorModelChoice,
    FilterChoice,
    GrayChoice,
    ImageSurfaceChoice,
    ModelChoice,
    StepWriterChoice,
    _v,
    console,
)

LIGHTFIELD_HELP = "A folder of views, a grid image (with --grid), or a .npy/.npz array."


def parse_widths(text: str | None) -> list[int] | None:
    """``"1,2,5,10"`` -> [1, 2, 5, 10]."""
    if text is None:
        return None
    try:
        values = [int(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise ParameterError(
            f"--widths-px: expected comma-separated whole pixel widths such as 1,2,5,10, got {text!r}"
        ) from None
    if not values or min(values) < 1:
        raise ParameterError(f"--widths-px: expected whole pixel widths >= 1, got {text!r}")
    return values


def parse_path(text: str | None) -> tuple[float, float] | None:
    """``"-120,120"`` -> (-120.0, 120.0)."""
    if text is None:
        return None
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(f"--viewer-path-mm: expected FROM,TO in mm such as -120,120, got {text!r}") from None
    return a, b


ProfileOpt = typer.Option("objet500_connex", "--profile", help="Shipped profile name or path to a .toml profile.")
WidthsOpt = typer.Option(
    None, "--widths-px", help="Candidate widths in pixels, e.g. 1,2,5,10 (default: the profile's; 1 = no lens)."
)
OldWidthsOpt = typer.Option(None, "--widths", hidden=True, help="Deprecated spelling of --widths-px.")
JsonOpt = typer.Option(
    False,
    "--json",
    help="Print a machine-readable summary (JSON: files, sizes, PSNRs, times) on stdout instead of tables.",
)


def _renamed(new_value, old_value, new: str, old: str):
    """The value of an option given under its new name or its deprecated old one (with a warning line)."""
    if old_value is None:
        return new_value
    if new_value is not None:
        raise ParameterError(f"{new} and {old}: give one ({old} is the old spelling of {new})")
    console.print(
        f"lenticad: warning: {old} is deprecated and goes in the next release; use {new}", markup=False, highlight=False
    )
    return old_value


WeightOpt = typer.Option(
    None, "--weight", help="Spatial/angular weighting factor a in [0,1] (0.5 = paper); default: exact error."
)
WindowOpt = typer.Option(0, "--window", help="Multi-scanline window half-width k (sum lens errors over +-k scanlines).")
WidthMmOpt = typer.Option(None, "--width-mm", help="Print width in mm (default: one column per input column).")
HeightMmOpt = typer.Option(None, "--height-mm", help="Print height in mm (default: keep the views' aspect ratio).")
GridOpt = typer.Option(None, "--grid", help="LIGHTFIELD is one image holding ROWSxCOLS views.")
GridRowOpt = typer.Option(None, "--grid-row", help="Row of the grid to use, from the top, from 0 (default: middle).")
ReverseOpt = typer.Option(False, "--reverse", help="Reverse the view order (rigs that move right to left).")
LinearOpt = typer.Option(
    False, "--linear", help="Solve on linear light (decode sRGB images) instead of values as stored."
)
FilterOpt = typer.Option(FilterChoice.cubic, "--filter", help="Resampling filter.")
ScaleOpt = typer.Option(
    None,
    "--scale",
    help="Divide floating-point views by this (255 for floats holding 0..255, the peak of HDR views); without it "
    "floats must lie in 0..1. Integer images are scaled by their range.",
)
BackgroundOpt = typer.Option(
    None,
    "--background",
    help="Composite views with alpha over this colour, 'G' or 'R,G,B' (sRGB-encoded, 0..1), in linear light; "
    "without it alpha is dropped.",
)
OutOpt = typer.Option(..., "-o", "--out", help="Output folder.")
ViewerDistanceOpt = typer.Option(
    None,
    "--viewer-distance-mm",
    help="With --error-model optics: where the viewer will be, in front of the print centre (with --viewer-path-mm); "
    "every angular sample of a lens counts by how much of the path sees it. "
    "Default: a wall print's passers-by, anywhere 400..2000 mm away walking -300..300 mm (see --viewing-zone-mm). "
    "'inf': every direction alike.",
)
RegularPxOpt = typer.Option(
    None,
    "--regular-px",
    help="Solve a regular lenticular of this lens width (pixels solved like the adaptive ones) instead.",
)
ViewerPathOpt = typer.Option(
    None, "--viewer-path-mm", help="With --viewer-distance-mm: the viewer's path across the print, 'FROM,TO' in mm."
)
ViewingZoneOpt = typer.Option(
    None,
    "--viewing-zone-mm",
    help="With --error-model optics, instead of --viewer-distance-mm: a viewer anywhere from NEAR to FAR mm "
    "away ('NEAR-FAR', e.g. 400-2000), on --viewer-path-mm (default -300,300), every distance alike. "
    "Default (no viewer option): 400-2000 on -300,300.",
)


def parse_zone(text: str | None) -> tuple[float, float] | None:
    """``"400-2000"`` -> (400.0, 2000.0)."""
    if text is None:
        return None
    try:
        near, far = (float(v) for v in text.replace(",", "-").split("-"))
    except ValueError:
        raise ParameterError(f"--viewing-zone-mm: expected NEAR-FAR in mm such as 400-2000, got {text!r}") from None
    return near, far


CrossingOpt = typer.Option(
    None,
    "--crossing/--no-crossing",
    help="With --error-model optics: charge at every width step the light a deeper neighbour's black absorbs "
    "(the print as built, measured by the physical trace). Default: on for a gray print (black columns over a "
    'backlight); off when --scene prints an opaque image plane (appearance = "ideal": nothing below a pixel '
    "to cross).",
)
ColourGamutOpt = typer.Option(
    False,
    "--colour-gamut/--no-colour-gamut",
    help="With a colour printer profile (a [colour] section, e.g. polyjet_colour): map the targets into its gamut "
    "before the solve (the input stays the reference). Off by default: measured, solving for the light field's "
    "own colours and mapping each pixel at print time scored better (benchmarks/bench_colour_gain.py).",
)
SolveSceneOpt = typer.Option(
    None,
    "--scene",
    help="Solve for this scene's viewer (its [viewer] distance_mm and path_mm), instead of --viewer-distance-mm "
    "and --viewer-path-mm.",
)


CheckScanlinesOpt = typer.Option(
    None,
    "--check-scanlines/--no-check-scanlines",
    help="With --scene: simulate the solved print under the scene (the physical trace for a print with depth steps) "
    "beside every regular lenticular, pixels solved alike, and take each scanline from whichever the scene shows "
    "best. Default: on with --scene (in memory; not with --block-rows or --regular-px).",
)


def check_scene_of(scene: Path | None, check: bool | None, regular_px: int | None, streaming: bool = False):
    """The scene every scanline is checked under (``--check-scanlines``), or None."""
    if check is False or (check is None and (scene is None or regular_px is not None or streaming)):
        return None
    if scene is None:
        raise ParameterError("--check-scanlines: give --scene SCENE.toml, the scene each scanline is judged under")
    if regular_px is not None:
        raise ParameterError("--check-scanlines: a --regular-px print has no adaptive scanlines to check")
    if streaming:
        raise ParameterError("--check-scanlines: checked in memory; leave out --block-rows/--memory-gb")
    from ..simulation.scene import load_scene

    return load_scene(scene)


def viewer_of_scene(
    scene: Path | None, distance_mm: float | None, path_mm: str | None, error_model, zone: str | None = None
) -> tuple[float | None, str | None]:
    """The viewer the solve is told: the scene's (``--scene``) or the one given by the viewer options."""
    if scene is None:
        return distance_mm, path_mm
    if distance_mm is not None or path_mm is not None or zone is not None:
        raise ParameterError(
            "--scene: it gives the viewer; leave out --viewer-distance-mm, --viewer-path-mm and --viewing-zone-mm"
        )
    if _v(error_model) == "pinhole":
        raise ParameterError("--scene: its viewer weights the optics model; not used with --error-model pinhole")
    from ..simulation.scene import load_scene

    sc = load_scene(scene)
    return sc.viewer_distance_mm, f"{sc.path_mm[0]!r},{sc.path_mm[1]!r}"


def crossing_of_scene(scene: Path | None, crossing: bool | None, profile: str | Path | None = None) -> bool:
    """Whether the solve charges the crossing of deeper neighbours' black: as told, else on unless the print has
    an opaque image plane, under which no ray reaches a neighbour's column: a colour printer ``profile`` (a
    ``[colour]`` section) or a ``scene`` whose appearance is ``ideal`` or ``colour_resin``."""
    if crossing is not None:
        return bool(crossing)
    from ..profiles import load_profile

    if profile is not None and load_profile(profile).colour is not None:
        return False
    if scene is None:
        return True
    from ..simulation.scene import load_scene

    return load_scene(scene).appearance == "printed"


ErrorModelOpt = typer.Option(
    ErrorModelChoice.optics,
    "--error-model",
    help="What the solver minimises: 'optics' (what a viewer sees through the printed lenses, default) or "
    "'pinhole' (the paper's model: each lens bin shows the mean of its rays).",
)
DaskOpt = typer.Option(
    None,
    "--dask",
    help="Run the tasks on dask.distributed: a scheduler address, or 'local' for a 2-worker LocalCluster.",
)


NameOpt = typer.Option("print", "--name", help="File name stem of the print files.")
ToleranceOpt = typer.Option(1e-3, "--tolerance-mm", help="Chordal tolerance of the meshes (3MF, STL).")
AssemblyOpt = typer.Option(
    False,
    "--assembly/--no-assembly",
    help="Also write the assembly STEP (both materials as named parts, for FreeCAD) per strip, written by OCCT: "
    "about 2.3 x the export time and 2.8 x the STEP size (see README).",
)
JobsOpt = typer.Option(None, "--jobs", help="Parallel export processes (default: one per core).")
ModelOpt = typer.Option(ModelChoice.aspheric, "--model", help="Lens model.")
ImageSurfaceOpt = typer.Option(
    ImageSurfaceChoice.planar, "--image-surface", help="Image surface shape (curve is not exported)."
)
GrayOpt = typer.Option(
    GrayChoice.color2gray,
    "--gray",
    help="Colour to gray: Color2Gray, luminance, or value (each pixel's largest channel: for a print over the "
    "colour backlight, which supplies the hue and saturation).",
)
StepOpt = typer.Option(
    True,
    "--step/--no-step",
    help="Write the exact STEP files (about half the export's time; the 3MF/STL do not need them).",
)
StepCompressOpt = typer.Option(
    False,
    "--step-compress",
    help="Write the STEP files gzip-compressed as .stpZ (FreeCAD opens them; several times smaller, a little slower).",
)
StepWriterOpt = typer.Option(
    StepWriterChoice.lenticad,
    "--step-writer",
    help="Who writes the STEP files: lenticad's direct writer (default) or OCCT's translator (the same solids, "
    "about twice the size and several times the time; --pcurves always uses it).",
)
MaxBlackOpt = typer.Option(None, "--max-black-mm", help="Thickest black (default and limit: the profile's).")
BlackLiftOpt = typer.Option(
    0.0,
    "--black-lift",
    help="Raise this part (0 to 1) of each lens pixel's black above its image surface into the lens body, as far "
    "as it has room: shorter columns below the image surface, crossed by fewer rays on their way to the "
    "backlight. Simulate the print with the scene's [print] black_lift set the same.",
)

BacklightOpt = typer.Option(
    BacklightChoice.traced,
    "--backlight",
    help="The colour backlight's colours (backlight.png/.exr, for a print lit through a colour image): traced: "
    "fitted through the print as built for the viewers the layout was solved for (each column the colour that "
    "best reproduces the pixels the rays through it are focused on); per-lens: each lens's mean colour (the "
    "paper's). Simulate with the scene's [print] backlight = 'colour' or 'colour_per_lens' to match.",
)


def _check_error_model(error_model: str) -> None:
    if error_model not in ("optics", "pinhole"):
        raise ParameterError(f"--error-model: expected 'optics' or 'pinhole', got {error_model!r}")


@contextlib.contextmanager
def _executor(dask: str | None):
    """None: the default local executor; else a dask.distributed cluster for the duration."""
    if dask is None:
        yield None
        return
    from ..executors import DaskCluster

    with DaskCluster(dask) as cluster:
        yield cluster


ExportProfileOpt = typer.Option(
    None, "--profile", help="Shipped profile name or .toml path (default: the one the layout was solved with)."
)
