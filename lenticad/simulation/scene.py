"""Scene: where the viewer is and which physical effects to simulate (a TOML file).

```toml
[viewer]
distance_mm = 600.0          # in front of the print centre
path_mm = [-120.0, 120.0]    # horizontal positions the viewer moves between
vertical_offset_mm = 0.0     # above (+) or below (-) the print centre
views = 9                    # simulated positions along the path

[print]
appearance = "printed"       # "printed": as the profile's printer prints it (black-resin gray over the backlight;
                             # a colour printer's colour_resin for a colour layout); "ideal": colour pixels;
                             # "colour_resin": a colour printer's halftoned resins on an opaque white (needs a
                             # profile with a [colour] section, e.g. polyjet_colour)
backlight = "white"          # "white"; "colour": the colour backlight `lenticad export` writes (fitted through
                             # the print as built); "colour_per_lens": the paper's (Section 5), one colour per lens
                             # (`lenticad export --backlight per-lens`)
gray = "color2gray"          # colour to gray as `lenticad export --gray` makes it: "color2gray", "luminance" or
                             # "value" (largest channel: over the colour backlight, which supplies the hue)
model = "aspheric"           # lens designs to ray trace (default: the layout's, the lenses it was solved for)
image_surface = "planar"     # (default: the layout's)
rotated = false              # lenses tilted towards a viewer at distance_mm (paper "Lens Rotation")
rotation_step_deg = 1.0      # rotated lenses are designed for their tilt rounded to this step (as exported)
black_lift = 0.0             # black raised into each lens body, as `lenticad export --black-lift` (the trace)

[effects]
simulate = "auto"   # or a list: ["lenses", "fov_overflow", "gray", "baffles", "rotation", "dispersion", "voxels",
                    #                "trace"]
rays_per_pixel = 16
trace_arcs = "exact"         # the trace's lens surfaces: "exact" (designed) or "meshed" (chords of trace_tolerance_mm)
trace_tolerance_mm = 0.001   # chordal tolerance of "meshed" arcs (the export's --tolerance-mm)
angle_steps = 481            # directions of each lens's landing table over -F .. F (interpolated between)
indices_rgb = [1.465, 1.470, 1.478]   # dispersion: one index per colour channel
auto_psnr_db = 40.0          # auto keeps an effect when a probe with and without it differs more (lower PSNR)
auto_shift_px = 0.05         # auto simulates dispersion when the lateral colour shift exceeds this
```
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..exceptions import SceneError
from ..solver.optics_model import DEFAULT_VIEWER_DISTANCE_MM, DEFAULT_VIEWER_PATH_MM

EFFECTS = ("lenses", "fov_overflow", "gray", "baffles", "rotation", "dispersion", "voxels", "trace")
#: Effects of the per-lens model that the physical trace replaces (it follows the printed geometry instead).
PER_LENS_EFFECTS = ("lenses", "fov_overflow", "voxels")


#: ``[print] backlight``: white, the colour backlight the export writes by default (``--backlight traced``) and
#: the paper's per-lens colours (``--backlight per-lens``).
BACKLIGHTS = ("white", "colour", "colour_per_lens")
#: The export's ``--backlight`` of each colour backlight.
BACKLIGHT_FIT = {"colour": "traced", "colour_per_lens": "per-lens"}


#: What the print shows: black-resin gray over a backlight, ideal colour pixels, or a colour printer's halftoned
#: resins on an opaque white (:mod:`lenticad.fabricate.colour_plane`); the last two are opaque image planes.
APPEARANCES = ("printed", "ideal", "colour_resin")


@dataclass(frozen=True)
class Scene:
    """What the scene simulation shows: the viewer's path, the print's appearance and the effects (see the
    module docstring for the TOML form)."""

    viewer_distance_mm: float = DEFAULT_VIEWER_DISTANCE_MM  # the optics solve assumes the same viewer
    path_mm: tuple[float, float] = DEFAULT_VIEWER_PATH_MM
    vertical_offset_mm: float = 0.0
    views: int = 9
    appearance: str = "printed"
    backlight: str = "white"
    gray: str = "color2gray"
    model: str | None = None  # None: the layout's lens model (what it was solved for and is printed with)
    image_surface: str | None = None  # None: the layout's
    rotated: bool = False
    rotation_step_deg: float = 1.0
    black_lift: float = 0.0  # the print's `export --black-lift`: black raised into each lens body (the trace)
    simulate: Any = "auto"  # "auto" or tuple of effect names
    rays_per_pixel: int = 16
    trace_arcs: str = "exact"
    trace_tolerance_mm: float = 1e-3
    angle_steps: int = 481
    indices_rgb: tuple[float, ...] = (1.465, 1.470, 1.478)
    auto_psnr_db: float = 40.0
    auto_shift_px: float = 0.05
    source: str = field(default="(defaults)", compare=False)

    def positions_mm(self):
        """(views,) the viewer's positions along the path (mm, across the print)."""
        import numpy as np

        return np.linspace(self.path_mm[0], self.path_mm[1], self.views)


_FIELDS = {
    "viewer": {
        "distance_mm": "viewer_distance_mm",
        "path_mm": "path_mm",
        "vertical_offset_mm": "vertical_offset_mm",
        "views": "views",
    },
    "print": {
        "appearance": "appearance",
        "backlight": "backlight",
        "gray": "gray",
        "model": "model",
        "image_surface": "image_surface",
        "rotated": "rotated",
        "rotation_step_deg": "rotation_step_deg",
        "black_lift": "black_lift",
    },
    "effects": {
        "simulate": "simulate",
        "rays_per_pixel": "rays_per_pixel",
        "trace_arcs": "trace_arcs",
        "trace_tolerance_mm": "trace_tolerance_mm",
        "angle_steps": "angle_steps",
        "indices_rgb": "indices_rgb",
        "auto_psnr_db": "auto_psnr_db",
        "auto_shift_px": "auto_shift_px",
    },
}


def scene_from_dict(data: dict[str, Any], source: str) -> Scene:
    """A validated :class:`Scene` from a parsed TOML document; ``source`` names it in errors (:class:`SceneError`)."""
    values: dict[str, Any] = {}
    unknown = set(data) - set(_FIELDS)
    if unknown:
        raise SceneError(f"{source}: unknown section(s) {', '.join(sorted(unknown))}")
    for section, keys in _FIELDS.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise SceneError(f"{source}: [{section}] must be a table")
        extra = set(table) - set(keys)
        if extra:
            raise SceneError(f"{source} [{section}]: unknown field(s) {', '.join(sorted(extra))}")
        for key, attr in keys.items():
            if key in table:
                values[attr] = table[key]
    scene = Scene(source=source, **values)
    return validate_scene(scene)


def _num(source, name, v, lo=None, hi=None, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SceneError(f"{source}: {name} must be a {'whole ' if integer else ''}number, got {v!r}")
    if not math.isfinite(v):
        raise SceneError(f"{source}: {name} must be a finite number, got {v!r}")
    if integer and int(v) != v:
        raise SceneError(f"{source}: {name} must be a whole number, got {v!r}")
    if (lo is not None and not v > lo) or (hi is not None and not v <= hi):
        raise SceneError(f"{source}: {name} must be in ({lo}, {hi}], got {v!r}")
    return int(v) if integer else float(v)


def validate_scene(s: Scene) -> Scene:
    """``s`` with every field checked (finite, in range, known names); raises :class:`SceneError` naming the field."""
    src = s.source
    d = _num(src, "[viewer] distance_mm", s.viewer_distance_mm, 0)
    if not (isinstance(s.path_mm, (list, tuple)) and len(s.path_mm) == 2):
        raise SceneError(f"{src}: [viewer] path_mm must be [start, end] in mm, got {s.path_mm!r}")
    path = tuple(_num(src, "[viewer] path_mm", v) for v in s.path_mm)
    views = _num(src, "[viewer] views", s.views, 0, 10000, integer=True)
    vert = _num(src, "[viewer] vertical_offset_mm", s.vertical_offset_mm)
    if s.appearance not in APPEARANCES:
        raise SceneError(f"{src}: [print] appearance must be one of {', '.join(APPEARANCES)}, got {s.appearance!r}")
    if s.backlight not in BACKLIGHTS:
        raise SceneError(f"{src}: [print] backlight must be one of {', '.join(BACKLIGHTS)}, got {s.backlight!r}")
    from ..fabricate.gray import GRAY_METHODS

    if s.gray not in GRAY_METHODS:
        raise SceneError(f"{src}: [print] gray must be one of {', '.join(GRAY_METHODS)}, got {s.gray!r}")
    if not isinstance(s.rotated, bool):
        raise SceneError(f"{src}: [print] rotated must be true or false")
    step = _num(src, "[print] rotation_step_deg", s.rotation_step_deg, 0, 10)
    lift = _num(src, "[print] black_lift", s.black_lift)
    if not 0.0 <= lift <= 1.0:
        raise SceneError(f"{src}: [print] black_lift must be in [0, 1] (as the export's `black_lift`), got {lift!r}")
    sim = s.simulate
    if sim != "auto":
        if not isinstance(sim, (list, tuple)) or any(e not in EFFECTS for e in sim):
            raise SceneError(f"{src}: [effects] simulate must be 'auto' or a list of {', '.join(EFFECTS)}, got {sim!r}")
        sim = tuple(sim)
    rays = _num(src, "[effects] rays_per_pixel", s.rays_per_pixel, 1, 100000, integer=True)
    if s.trace_arcs not in ("exact", "meshed"):
        raise SceneError(f"{src}: [effects] trace_arcs must be 'exact' or 'meshed', got {s.trace_arcs!r}")
    trace_tol = _num(src, "[effects] trace_tolerance_mm", s.trace_tolerance_mm, 1e-7, 1.0)
    angle_steps = _num(src, "[effects] angle_steps", s.angle_steps, 3, 100001, integer=True)
    if not isinstance(s.indices_rgb, (list, tuple)) or len(s.indices_rgb) not in (1, 3):
        raise SceneError(f"{src}: [effects] indices_rgb must hold 1 or 3 refractive indices")
    idx = tuple(_num(src, "[effects] indices_rgb", v, 1.0) for v in s.indices_rgb)
    thr = _num(src, "[effects] auto_psnr_db", s.auto_psnr_db, 0)
    shift = _num(src, "[effects] auto_shift_px", s.auto_shift_px, 0)
    from dataclasses import replace

    return replace(
        s,
        viewer_distance_mm=d,
        rotation_step_deg=step,
        black_lift=float(lift),
        path_mm=path,
        views=views,
        vertical_offset_mm=vert,
        simulate=sim,
        rays_per_pixel=rays,
        trace_tolerance_mm=trace_tol,
        angle_steps=angle_steps,
        indices_rgb=idx,
        auto_psnr_db=thr,
        auto_shift_px=shift,
    )


def load_scene(path: str | Path | None) -> Scene:
    """Read and validate a scene file; ``None`` or ``"auto"`` give the defaults (``simulate = "auto"``)."""
    if path is None or str(path) == "auto":
        return validate_scene(Scene(source="auto (defaults)"))
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SceneError(f"scene {p}: no such file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SceneError(f"scene {p}: not a readable TOML file ({exc})") from None
    return scene_from_dict(data, str(p))


def for_layout(scene: Scene, layout, profile=None) -> Scene:
    """``scene`` with the lens model and image surface it leaves unset taken from ``layout`` (the lenses the
    layout was solved for and is printed with); and for a colour layout on a colour printer ``profile`` (a
    ``[colour]`` section) the appearance ``printed`` is what that printer prints, ``colour_resin`` (its halftoned
    colour image plane; a gray layout keeps the gray print's model)."""
    from dataclasses import replace

    printed_colour = (
        scene.appearance == "printed"
        and getattr(profile, "colour", None) is not None
        and getattr(getattr(layout, "sampling", None), "channels", 1) == 3
    )
    return replace(
        scene,
        model=scene.model or getattr(layout, "lens_model", "aspheric"),
        image_surface=scene.image_surface or getattr(layout, "image_surface", "planar"),
        appearance="colour_resin" if printed_colour else scene.appearance,
    )
