"""Simulate what a print shows a viewer, with only the effects a Scene calls for, and report it."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..color import linear_to_srgb, srgb_to_linear
from ..layout import NO_LENS_WIDTH, Layout
from ..metrics import psnr_db
from ..optics.printed import PrintedSurfaceModel
from ..solver.lenses import LensRotation, rotated_designs
from .effects import Elements, Stages, element_angles, elements_of, gather, landing_table, physical_pixels
from .scene import EFFECTS, PER_LENS_EFFECTS, Scene

PROBE_ROWS = 8


def _lin(v, enc):
    return srgb_to_linear(np.clip(v, 0, 1)) if enc == "srgb" else np.clip(v, 0, None)


def _enc(v, enc):
    return linear_to_srgb(v) if enc == "srgb" else v


def layout_rows(layout: Layout, rows) -> Layout:
    """The given scanlines of a layout as a layout of their own (for cheap probes)."""
    from dataclasses import replace

    rows = np.asarray(rows, dtype=np.int64)
    o = layout.row_offsets
    widths = np.concatenate([layout.widths[o[r] : o[r + 1]] for r in rows])
    offsets = np.concatenate(([0], np.cumsum(o[rows + 1] - o[rows])))
    return replace(
        layout,
        sampling=replace(layout.sampling, rows=int(rows.size)),
        widths=widths,
        row_offsets=offsets,
        pixels=layout.pixels[rows],
        row_error=layout.row_error[rows],
        row_objective=layout.row_objective[rows],
    )


def _probe_rows(layout: Layout) -> Layout:
    """The ``PROBE_ROWS`` scanlines spread over the print that ``auto``'s probes simulate."""
    return layout_rows(layout, np.unique(np.rint(np.linspace(0, layout.rows - 1, min(layout.rows, PROBE_ROWS)))))


def _probe_psnr(layout, profile, scene, designs, on: set[str], extra: str) -> float:
    """PSNR between the views of a few middle scanlines simulated with and without ``extra``."""

    def decisions(effects):
        return [{"effect": e, "on": e in effects, "reason": "probe"} for e in EFFECTS]

    a = simulate_views(layout, profile, scene, designs, decisions(on)).views
    b = simulate_views(layout, profile, scene, designs, decisions(on | {extra})).views
    return psnr_db(float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2)))


def choose_effects(scene: Scene, layout: Layout, designs: dict, profile, el: Elements) -> list[dict[str, Any]]:
    """Every effect with whether it runs and why.

    With ``simulate = "auto"``: ``fov_overflow`` when some viewer angle leaves a lens's field;
    ``gray`` for the printed appearance; ``baffles`` when the steepest vertical angle shifts the image
    by more than 1 % of a scanline; ``rotation`` when the print has rotated lenses; ``lenses``,
    and ``voxels`` when a probe (``PROBE_ROWS`` scanlines spread over the print, simulated with and
    without the effect) differs
    by more than ``auto_psnr_db`` (PSNR between the two results below it); ``dispersion`` when the
    closed-form lateral colour shift at the field's edge exceeds ``auto_shift_px``.
    """
    if scene.simulate != "auto":
        return _requested_effects(scene)
    rules = _geometric_rules(scene, layout, profile, el)
    base = {e for e, (on, _) in rules.items() if on}
    rules["trace"] = _trace_rule(scene, layout, profile, el)
    lens_widths = sorted({int(w) for w in np.unique(layout.widths)} - {NO_LENS_WIDTH})
    if rules["trace"][0]:
        why = "the physical trace replaces it (it follows the printed geometry)"
        for e in PER_LENS_EFFECTS:
            rules[e] = (False, why)
        rules["dispersion"] = (
            _dispersion_rule(scene, layout, designs, lens_widths, profile.fov_deg)
            if lens_widths
            else (False, "no lenses")
        )
        rules["voxels"] = _traced_voxels_rule(scene, layout, profile, designs, base, lens_widths)
    elif lens_widths:
        rules.update(_probed_lens_rules(scene, layout, profile, designs, base, lens_widths))
    else:
        for e in ("lenses", "dispersion", "voxels"):
            rules[e] = (False, "no lenses in the layout")
    return [{"effect": e, "on": bool(rules[e][0]), "reason": rules[e][1]} for e in EFFECTS]


def _requested_effects(scene: Scene) -> list[dict[str, Any]]:
    """The effects a scene names (``simulate = [...]``), with the ray-traced lenses the per-lens dispersion and
    printed surface need."""
    asked = set(scene.simulate)
    # both only exist in a ray trace (the physical trace handles both itself)
    needs = [e for e in ("dispersion", "voxels") if e in asked and "trace" not in asked]
    out = []
    for e in EFFECTS:
        if e in asked:
            out.append({"effect": e, "on": True, "reason": "requested"})
        elif e == "lenses" and needs:
            out.append({"effect": e, "on": True, "reason": "needed by " + " and ".join(needs)})
        else:
            out.append({"effect": e, "on": False, "reason": "not requested"})
    return out


def _geometric_rules(scene: Scene, layout: Layout, profile, el: Elements) -> dict[str, tuple[bool, str]]:
    """(on, why) of the effects the viewer's geometry decides: ``fov_overflow``, ``gray``, ``baffles``, ``rotation``."""
    F = profile.fov_deg
    pos = scene.positions_mm()
    rot = _rotation(scene, scene.rotated)
    tilt = None if rot is None else rot.tilt_deg(el.x_centre_mm)
    worst_angle = max(float(np.max(np.abs(element_angles(el, x, scene.viewer_distance_mm, tilt)))) for x in pos)
    n = profile.clear_refractive_index
    vert = abs(scene.vertical_offset_mm) + layout.rows * profile.scanline_height_mm / 2
    phi = math.atan2(vert, scene.viewer_distance_mm)
    shift = float(np.max(el.depth_mm)) * math.tan(math.asin(math.sin(phi) / n))
    slab = profile.scanline_height_mm - profile.baffle_mm
    rules = {
        "fov_overflow": (
            worst_angle > F / 2,
            f"widest viewing angle {worst_angle:.1f} deg vs field of view +-{F / 2:g} deg",
        ),
        "gray": (scene.appearance == "printed", f"appearance is {scene.appearance!r}"),
        "baffles": (
            shift > 0.01 * slab,
            f"image shift at the steepest vertical angle {shift:.3f} mm vs 1 % of the {slab:g} mm slab",
        ),
        "rotation": (
            scene.rotated,
            "the scene's print has rotated lenses" if scene.rotated else "lenses are not rotated",
        ),
    }
    return rules


def _probed_lens_rules(
    scene: Scene, layout: Layout, profile, designs: dict, base: set[str], lens_widths: list[int]
) -> dict[str, tuple[bool, str]]:
    """(on, why) of ``lenses``, ``dispersion`` and ``voxels`` for the per-lens model: a probe (``PROBE_ROWS``
    scanlines) simulated with and without each, the effects in ``base`` on; the closed form for dispersion."""
    F = profile.fov_deg
    probe = _probe_rows(layout)
    thr = scene.auto_psnr_db
    rules: dict[str, tuple[bool, str]] = {}
    p = _probe_psnr(probe, profile, scene, designs, base, "lenses")
    rules["lenses"] = (
        p < thr,
        f"probe: pinhole vs ray-traced lenses differ at {p:.1f} dB PSNR (threshold {thr:g} dB)",
    )
    for extra in ("dispersion", "voxels"):
        if extra == "dispersion":
            rules[extra] = _dispersion_rule(scene, layout, designs, lens_widths, F)
            continue
        # the printed surface only exists in a ray trace: judged against the ray-traced lenses when
        # those run anyway, else against what would run (pinhole), so two small effects cannot hide
        if rules["lenses"][0]:
            p = _probe_psnr(probe, profile, scene, designs, base | {"lenses"}, extra)
            what = f"with and without {extra}"
        else:
            a = simulate_views(
                probe, profile, scene, designs, [{"effect": e, "on": e in base, "reason": "probe"} for e in EFFECTS]
            ).views
            b = simulate_views(
                probe,
                profile,
                scene,
                designs,
                [{"effect": e, "on": e in base | {"lenses", extra}, "reason": "probe"} for e in EFFECTS],
            ).views
            p = psnr_db(float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2)))
            what = f"pinhole vs printed lenses ({extra})"
        rules[extra] = (p < thr, f"probe: {what} differ at {p:.1f} dB PSNR (threshold {thr:g} dB)")
    if (rules["dispersion"][0] or rules["voxels"][0]) and not rules["lenses"][0]:
        rules["lenses"] = (
            True,
            rules["lenses"][1] + "; needed by " + " and ".join(e for e in ("dispersion", "voxels") if rules[e][0]),
        )
    return rules


def _traced_voxels_rule(scene: Scene, layout: Layout, profile, designs: dict, base: set[str], lens_widths: list[int]):
    """(on, why) for the printed lens surface under the trace: a probe (``PROBE_ROWS`` scanlines) traced through
    the designed and through the printed surfaces."""
    if not lens_widths:
        return (False, "no lenses in the layout")
    probe = _probe_rows(layout)
    on = (base & {"gray", "baffles", "rotation"}) | {"trace"}
    p = _probe_psnr(probe, profile, scene, designs, on, "voxels")
    thr = scene.auto_psnr_db
    return (
        p < thr,
        f"probe: traced through the designed vs the printed lens surface differ at {p:.1f} dB PSNR "
        f"(threshold {thr:g} dB)",
    )


def _dispersion_rule(scene: Scene, layout: Layout, designs: dict, lens_widths: list[int], F: float):
    """(on, why) for dispersion: closed form, no probe: the lateral colour shift of the outermost view of the
    deepest lens, d (tan θr(n_min) - tan θr(n_max)) in pixels."""
    if not (len(scene.indices_rgb) == 3 and layout.sampling.channels == 3):
        return (False, "one refractive index, or a gray print")
    th = math.radians(F / 2)
    deep = max(designs[w].thickness_mm / designs[w].pixel_mm for w in lens_widths)
    lo_n, hi_n = min(scene.indices_rgb), max(scene.indices_rgb)
    shift_px = deep * abs(math.tan(math.asin(math.sin(th) / lo_n)) - math.tan(math.asin(math.sin(th) / hi_n)))
    return (
        shift_px > scene.auto_shift_px,
        f"lateral colour shift {shift_px:.3f} px at the field's edge (threshold {scene.auto_shift_px:g} px)",
    )


#: Black columns up to this many printer layers tall are thin enough for the per-lens model.
TRACE_BLACK_LAYERS = 3


def _trace_rule(scene: Scene, layout: Layout, profile, el: Elements) -> tuple[bool, str]:
    """(on, why) for the physical trace: whenever the print has depth steps (elements whose image surfaces
    lie at different depths), printed black raised into the lens bodies (``black_lift``) or, printed, black
    columns thicker than ``TRACE_BLACK_LAYERS`` layers."""
    if scene.black_lift > 0 and scene.appearance == "printed":
        return (
            True,
            f"the black is raised into the lens bodies (black_lift {scene.black_lift:g}): only the trace sees it",
        )
    depths = np.unique(np.round(el.depth_mm[np.isfinite(el.depth_mm)], 6))
    if depths.size > 1:
        return True, f"the print has depth steps (image surfaces {depths[0]:.3f} .. {depths[-1]:.3f} mm deep)"
    if scene.appearance == "printed":
        from ..fabricate.gray import print_thickness_mm

        _, t, _ = print_thickness_mm(layout.pixels, layout.values, profile, method=scene.gray)
        t_max = float(np.max(t)) if t.size else 0.0
        limit = TRACE_BLACK_LAYERS * profile.layer_mm
        if t_max > limit + 1e-12:
            return True, f"black columns up to {t_max:.3f} mm tall (more than {TRACE_BLACK_LAYERS} layers)"
        return False, f"one image depth and black at most {t_max:.3f} mm ({TRACE_BLACK_LAYERS} layers or fewer)"
    return False, "one image depth and an ideal (opaque) image plane"


#: Effects that look at the lenses' shapes or depths: only they need lens designs.
DESIGN_EFFECTS = ("lenses", "baffles", "dispersion", "voxels", "trace")


def needs_designs(decisions: list[dict[str, Any]]) -> bool:
    """Whether the chosen effects need lens designs (a pinhole, gray or overflow-only scene does not)."""
    return any(d["on"] and d["effect"] in DESIGN_EFFECTS for d in decisions)


def _rotation(scene: Scene, on: bool) -> LensRotation | None:
    return LensRotation(scene.viewer_distance_mm, scene.rotation_step_deg) if on else None


@dataclass
class Simulation:
    """Simulated views (V, rows, n, C), the effect decisions and the stage timings of one scene simulation."""

    views: np.ndarray  # (V, rows, n, C) in the layout's encoding
    positions_mm: np.ndarray
    decisions: list[dict[str, Any]]
    timings_s: dict[str, float]
    trace: dict[str, Any] | None = None  # the physical trace's rays and lost fraction, when it ran


def simulate_views(layout: Layout, profile, scene: Scene, designs: dict | None = None, decisions=None) -> Simulation:
    """Views of the print from every scene position, running only the chosen effects."""
    from .scene import for_layout

    scene = for_layout(scene, layout, profile)
    from ..solver.lenses import lens_designs

    t_start = time.perf_counter()
    if decisions is None and scene.simulate != "auto":
        decisions = choose_effects(scene, layout, {}, profile, None)
    if designs is None and (decisions is None or needs_designs(decisions)):
        designs = lens_designs(layout, profile, model=scene.model, image_surface=scene.image_surface)
    designs = designs or {}
    el = elements_of(layout, designs, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.no_lens_skin_mm)
    t_choose = time.perf_counter()
    chose = not decisions
    decisions = decisions or choose_effects(scene, layout, designs, profile, el)
    choose_s = time.perf_counter() - t_choose
    st = Stages({d["effect"] for d in decisions if d["on"]})
    if chose:  # auto's probes are work of their own, not setup
        st.timings_s["effect choice (auto's probes)"] = choose_s
    rotation = _rotation(scene, "rotation" in st.on)
    # the design of every element: per width, or per (width, tilt) when the lenses are rotated
    tilt = np.zeros(el.width.size) if rotation is None else rotation.tilt_deg(el.x_centre_mm)
    tilt[el.width == NO_LENS_WIDTH] = 0.0
    if rotation is None:
        design_of = {(w, 0.0): d for w, d in designs.items()}
    elif not {"lenses", "baffles"} & st.on:
        design_of = {}  # only those stages look at the lenses' shapes: the pinhole needs no designs
    else:
        design_of = rotated_designs(designs, el.width, el.x_centre_mm, rotation)
        lens = el.width != NO_LENS_WIDTH
        el.depth_mm[lens] = [design_of[(int(w), float(t))].thickness_mm for w, t in zip(el.width[lens], tilt[lens])]
    st.timings_s["setup"] = time.perf_counter() - t_start - (choose_s if chose else 0.0)
    if "trace" in st.on:
        return _traced(layout, profile, scene, designs, el, st, rotation, decisions)
    enc = layout.values
    leak = 1.0
    phys = physical_pixels(layout, _shown_values(layout, profile, scene, designs, rotation, st))
    C = phys.shape[2]
    F = profile.fov_deg
    widths_used = sorted({int(w) for w in np.unique(el.width)} - {NO_LENS_WIDTH})
    kinds = sorted({(int(w), float(t)) for w, t in zip(el.width.tolist(), tilt.tolist()) if w != NO_LENS_WIDTH})
    tables = _landing_tables(kinds, design_of, profile, scene, st, C) if "lenses" in st.on else {}
    col_owner = np.repeat(np.arange(el.width.size), el.width).reshape(layout.rows, layout.sampling.columns)
    owner_width = el.width[col_owner]
    positions = scene.positions_mm()
    # views are display values: float32 is plenty and halves the largest array of the simulation
    out = np.empty((positions.size, layout.rows, layout.sampling.columns, C), dtype=np.float32)
    groups = _element_groups(el, tilt, kinds if "lenses" in st.on else [(w, None) for w in widths_used])
    bare = el.width == NO_LENS_WIDTH
    bare_values = phys[el.row[bare], el.start[bare]]
    overflow = "fov_overflow" in st.on
    for vi, xv in enumerate(positions):
        theta = element_angles(el, xv, scene.viewer_distance_mm, None if rotation is None else tilt)
        seen = np.empty((el.row.size, C))
        seen[bare] = bare_values
        for w, tl, sel, sub in groups:
            if "lenses" in st.on:
                t0 = time.perf_counter()
                offs = np.broadcast_to(np.arange(3 * w) - w, (sel.size, 3 * w))
                vals = gather(phys, sub, offs if overflow else np.clip(offs, 0, w - 1), overflow, leak, owner_width)
                for c in range(C):
                    table = tables.get((w, tl, c), tables[(w, tl, 0)])
                    frac = table.lookup(theta[sel])
                    seen[sel, c] = np.einsum("ek,ek->e", frac, vals[:, :, c])
                st.tick("lenses", t0)
            else:
                t0 = time.perf_counter()
                j = np.floor((theta[sel] + F / 2) / F * w).astype(np.int64)
                offs = (w - 1 - j)[:, None]
                seen[sel] = gather(phys, sub, offs, overflow, leak, owner_width)[:, 0]
                st.tick("pinhole", t0)
        if "baffles" in st.on:
            t0 = time.perf_counter()
            seen = _enc(_lin(seen, enc) * _baffle_factor(scene, profile, el)[:, None], enc)
            st.tick("baffles", t0)
        np.take(seen.astype(np.float32), col_owner, axis=0, out=out[vi])
    return Simulation(out, positions, decisions, st.timings_s)


def _shown_values(layout: Layout, profile, scene: Scene, designs: dict, rotation, st: Stages) -> np.ndarray:
    """The layout's pixel values as the print shows them: with the ``gray`` stage, the light through each pixel's
    black (the export's own conversion) over the scene's backlight; else the pixels themselves."""
    values = layout.pixels
    if scene.appearance == "colour_resin":  # each pixel as its halftoned voxels average (bin order, as values)
        plane = colour_plane(layout, profile)
        return _enc(physical_pixels(layout, plane.pixel_linear_rgb()), layout.values)
    if "gray" not in st.on:
        return values
    from ..fabricate.gray import print_thickness_mm

    t0 = time.perf_counter()
    _, t, _ = print_thickness_mm(values, layout.values, profile, method=scene.gray)
    T = np.exp(-profile.black_attenuation_per_mm * t)[..., None]
    if scene.backlight == "white":
        light = np.ones(values.shape[:2] + (3,))
    else:  # under each pixel (bin order: the physical columns mirrored back)
        light = physical_pixels(layout, _scene_backlight(layout, profile, scene, designs, rotation))
    values = _enc(T * light, layout.values)
    st.tick("gray", t0)
    return values


def _landing_tables(kinds, design_of: dict, profile, scene: Scene, st: Stages, C: int) -> dict:
    """The landing table of every (width, tilt) lens kind per colour channel ``(w, tilt, channel)`` (one channel
    for all unless the scene's dispersion is on), through the printed surface with the ``voxels`` stage."""
    t0 = time.perf_counter()
    indices = (
        list(scene.indices_rgb)
        if ("dispersion" in st.on and len(scene.indices_rgb) == 3 and C == 3)
        else [profile.clear_refractive_index]
    )
    vox = PrintedSurfaceModel.from_profile(profile) if "voxels" in st.on else None
    tables: dict[tuple[int, float, int], Any] = {}
    for w, tl in kinds:
        for ci, n_c in enumerate(indices):
            tables[(w, tl, ci)] = landing_table(
                design_of[(w, tl)], n_c, scene.rays_per_pixel, vox, angle_steps=scene.angle_steps
            )
    st.tick("lenses", t0)
    return tables


def _element_groups(el: Elements, tilt: np.ndarray, kinds) -> list[tuple[int, Any, np.ndarray, Elements]]:
    """The elements of each (width, tilt) kind (tilt None: every tilt): (width, tilt, indices, their Elements)."""
    groups = []
    for w, tl in kinds:
        sel = np.flatnonzero((el.width == w) & ((tilt == tl) if tl is not None else True))
        if sel.size:
            sub = Elements(
                el.row[sel], el.start[sel], el.width[sel], el.x_centre_mm[sel], el.y_centre_mm[sel], el.depth_mm[sel]
            )
            groups.append((w, tl, sel, sub))
    return groups


def _baffle_factor(scene: Scene, profile, el: Elements) -> np.ndarray:
    """(E,) the part of each element's image surface a viewer above or below sees inside its scanline's slab."""
    phi = np.arctan2(scene.vertical_offset_mm - el.y_centre_mm, scene.viewer_distance_mm)
    shift = el.depth_mm * np.tan(np.arcsin(np.sin(phi) / profile.clear_refractive_index))
    slab = profile.scanline_height_mm - profile.baffle_mm
    return np.clip(1.0 - np.abs(shift) / slab, 0.0, 1.0)


def _traced(layout: Layout, profile, scene: Scene, designs: dict, el: Elements, st: Stages, rotation, decisions):
    """The views by the physical trace (:mod:`lenticad.simulation.trace`) of the print as exported."""
    from .trace import TraceSettings, trace_views

    t0 = time.perf_counter()
    C = layout.sampling.channels
    dispersion = "dispersion" in st.on and len(scene.indices_rgb) == 3 and C == 3
    printed = "gray" in st.on
    backlight = None
    if printed and scene.backlight != "white":
        backlight = _scene_backlight(layout, profile, scene, designs, rotation)
    settings = TraceSettings(
        rotation=rotation,
        indices=tuple(scene.indices_rgb) if dispersion else None,
        printed=printed,
        exact=scene.trace_arcs == "exact",
        tolerance_mm=scene.trace_tolerance_mm,
        printed_surface=PrintedSurfaceModel.from_profile(profile) if "voxels" in st.on else None,
        black_lift=scene.black_lift if printed else 0.0,
    )
    gamut: dict = {}
    if scene.appearance == "colour_resin":  # the opaque plane as the colour printer halftones it, voxel by voxel
        plane = colour_plane(layout, profile)
        settings = replace(settings, image_colour=plane.column_linear_rgb, image_pitch_mm=plane.voxel_mm)
        gamut = {"out_of_gamut_pixels": plane.out_of_gamut, "pixels": int(layout.rows * layout.sampling.columns)}
    res = trace_views(layout, profile, scene, designs, settings, backlight=backlight)
    views = res.views_linear
    t0 = st.tick("trace", t0)
    if "baffles" in st.on:
        col_owner = np.repeat(np.arange(el.width.size), el.width).reshape(layout.rows, layout.sampling.columns)
        views = views * _baffle_factor(scene, profile, el)[col_owner][None, :, :, None]
        t0 = st.tick("baffles", t0)
    out = _enc(views, layout.values).astype(np.float32)
    info = {"rays": res.rays, "lost_fraction": res.lost_fraction, "arc_deviation_mm": res.arc_deviation_mm, **gamut}
    return Simulation(out, scene.positions_mm(), decisions, st.timings_s, info)


def colour_plane(layout: Layout, profile):
    """The layout's image plane as ``profile``'s colour printer halftones it
    (:func:`lenticad.fabricate.colour_plane.printed_colour_plane`, physical column order); a profile without a
    ``[colour]`` section is refused by name."""
    from ..exceptions import ParameterError
    from ..fabricate.colour_plane import layout_linear_rgb, printed_colour_plane

    if profile.colour is None or layout.sampling.channels != 3:
        raise ParameterError(
            f"scene appearance 'colour_resin': needs a colour layout and a colour printer profile (a [colour] "
            f"section, e.g. polyjet_colour); profile {profile.name!r} "
            + ("has none" if profile.colour is None else f"with a {layout.sampling.channels}-channel layout")
        )
    return printed_colour_plane(layout_linear_rgb(layout), profile)


def _scene_backlight(layout: Layout, profile, scene: Scene, designs: dict, rotation) -> np.ndarray:
    """(rows, n, 3) the colour backlight the export writes for the scene's print (``export --backlight`` of
    :data:`~lenticad.simulation.scene.BACKLIGHT_FIT`, its gray, rotation and black lift), physical column order."""
    from ..solver.lenses import lens_designs
    from .backlight_fit import backlight_for
    from .scene import BACKLIGHT_FIT

    fit = BACKLIGHT_FIT[scene.backlight]
    if fit == "traced" and not designs:
        designs = lens_designs(layout, profile, model=scene.model, image_surface=scene.image_surface)
    return backlight_for(layout, profile, designs, fit, gray=scene.gray, rotation=rotation, black_lift=scene.black_lift)


def reference_views(grid: np.ndarray, layout: Layout, profile, scene: Scene, gray: bool) -> np.ndarray:
    """(V, rows, n, C) what the input light field shows from each scene position (linear in angle); with
    ``gray`` each view converted to gray the way the print was (the scene's ``gray`` method)."""
    U, rows, n, C = grid.shape
    F = profile.fov_deg
    x_col = (np.arange(n) + 0.5) * profile.pixel_pitch_mm - n * profile.pixel_pitch_mm / 2
    out = np.empty((scene.views, rows, n, C))
    for vi, xv in enumerate(scene.positions_mm()):
        theta = np.degrees(np.arctan2(xv - x_col, scene.viewer_distance_mm))
        u = np.clip((theta + F / 2) / F * U - 0.5, 0, U - 1)
        lo = np.floor(u).astype(int)
        hi = np.minimum(lo + 1, U - 1)
        f = (u - lo)[None, :, None]
        cols = np.arange(n)
        out[vi] = grid[lo, :, cols].transpose(1, 0, 2) * (1 - f) + grid[hi, :, cols].transpose(1, 0, 2) * f
    if gray and C == 3:  # converted to gray as the print was (the scene's `gray`, the export's --gray)
        from ..fabricate.gray import print_gray

        out = np.repeat(np.stack([print_gray(v, layout.values, scene.gray) for v in out])[..., None], 3, axis=-1)
    return out


def ssim(a: np.ndarray, b: np.ndarray, peak: float = 1.0) -> float:
    """Mean SSIM (Wang et al. 2004) of two (H, W, C) images, averaged over the channels.

    Gaussian window σ = 1.5 truncated at 3.5 σ, population (co)variances, K1 = 0.01, K2 = 0.03 and the
    mean taken away from the window's half-width at the border: the conventions of
    ``skimage.metrics.structural_similarity(gaussian_weights=True, use_sample_covariance=False)``,
    which the tests check it against. Computed in float64.
    """
    from scipy.ndimage import gaussian_filter

    sigma, truncate = 1.5, 3.5
    pad = int(truncate * sigma + 0.5)
    c1, c2 = (0.01 * peak) ** 2, (0.03 * peak) ** 2
    vals = []
    for c in range(a.shape[2]):
        x, y = np.asarray(a[..., c], dtype=np.float64), np.asarray(b[..., c], dtype=np.float64)

        def blur(img: np.ndarray) -> np.ndarray:
            return gaussian_filter(img, sigma, truncate=truncate, mode="reflect")

        mx, my = blur(x), blur(y)
        sxx = blur(x * x) - mx * mx
        syy = blur(y * y) - my * my
        sxy = blur(x * y) - mx * my
        m = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
        inner = m[pad:-pad, pad:-pad] if min(m.shape) > 2 * pad else m
        vals.append(float(np.mean(inner)))
    return float(np.mean(vals))


def metrics(views: np.ndarray, ref: np.ndarray, colour_encoding: str | None = None) -> dict[str, list[float]]:
    """Per view PSNR (dB, None where identical) and SSIM of ``views`` against ``ref`` (both (V, H, W, C),
    clipped to [0, 1]); with ``colour_encoding`` (the views' encoding) and colour views also each view's mean
    CIEDE2000 colour difference (``delta_e2000``; scikit-image's ``deltaE_ciede2000`` of CIELAB D65)."""
    a, b = np.clip(views, 0, 1), np.clip(ref, 0, 1)
    if a.shape[-1] != b.shape[-1]:
        a = np.repeat(a, b.shape[-1], axis=-1) if a.shape[-1] == 1 else a
    psnr = [psnr_db(float(np.mean((a[i] - b[i]) ** 2))) for i in range(a.shape[0])]
    out = {
        "psnr_db": [p if math.isfinite(p) else None for p in psnr],
        "ssim": [ssim(a[i], b[i]) for i in range(a.shape[0])],
    }
    if colour_encoding is not None and a.shape[-1] == 3:
        from skimage.color import deltaE_ciede2000

        from ..color import rgb_to_lab

        de = deltaE_ciede2000(rgb_to_lab(a, colour_encoding), rgb_to_lab(b, colour_encoding))
        out["delta_e2000"] = [float(np.mean(de[i], dtype=np.float64)) for i in range(a.shape[0])]
    return out


def colour_metric_encoding(scene: Scene, layout: Layout) -> str | None:
    """The encoding :func:`metrics` scores colour differences in: the layout's, for a colour printer's print
    (``appearance = "colour_resin"``); None (PSNR and SSIM only) otherwise."""
    return layout.values if scene.appearance == "colour_resin" else None
