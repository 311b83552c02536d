"""What a depth step costs a lens in the print as built: its light that crosses a deeper neighbour's black.

All lens vertices share one plane (aligned lens surfaces), so a narrower lens's pixels hang higher than
its wider neighbour's. A ray that leaves the narrower lens's pixel on its way down to the backlight can
cross, lower down, the black column of the deeper neighbour and be absorbed there (the paper's
"multiple stacks of neighbouring pixels"). The per-lens model cannot see this; this module measures it
with the physical trace (:mod:`lenticad.simulation.trace_kernel`) so the optics-aware solve can charge it
at every width step, beside the backlight a step shows beyond the field (``LensTransfer.left``/``right``).

For each lens width ``w`` and angular sample ``u`` (the transfer matrices' sampling), a bundle of
parallel rays through the lens is traced twice through a three-element cross-section built by
:func:`lenticad.cad.geometry.build_geometry` — the lens between two copies of the next deeper lens —
once with an opaque image plane (which own pixel each ray lands on) and once with black of
``black_mm`` under the neighbour on one side only (how much of each ray that neighbour absorbs). The
loss ``[u, j]`` is the mean absorbed fraction of the bundle's rays that land on own bin ``j``: at a step
the lens shows ``(M p)[u] - loss[u] @ p`` instead of ``(M p)[u]``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..layout import Layout, Sampling
from .cross_section import cross_section
from .trace import trace_section


def _three_elements(designs: dict, w: int, nb: int, profile, black_left: float, black_right: float, t_max: float):
    """The cross-section nb | w | nb with black under the neighbours only; ``t_max`` fixes the print's height (the
    same for every variant, so one set of rays serves them all)."""
    from ..cad.geometry import build_geometry

    n = 2 * nb + w
    s = Sampling(n, 1, 1, 1, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.fov_deg)
    lay = Layout(
        sampling=s,
        widths=np.array([nb, w, nb], dtype=np.int32),
        row_offsets=np.array([0, 3], dtype=np.int64),
        pixels=np.zeros((1, n, 1)),
        row_error=np.zeros(1),
        row_objective=np.zeros(1),
        candidate_widths=(w, nb),
        values="linear",
        profile=profile.to_dict(),
    )
    t = np.zeros((1, n))
    t[0, :nb] = black_left
    t[0, nb + w :] = black_right
    used = {v: designs[v] for v in (w, nb) if designs.get(v) is not None}  # a bare pixel (width 1) has none
    return build_geometry(lay, used, t, profile, max_black_mm=t_max)


def crossing_losses(
    designs: dict, profile, angular_samples: int, black_mm: float, *, rays: int = 64, sub_angles: int = 8
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per lens width ``w`` of ``designs`` (pixels -> :class:`~lenticad.solver.lenses.LensDesign`; ``None`` for the
    bare pixel, width 1, whose top is flat and whose pixel sits under the profile's skin), the (U, w) losses at
    a step to a deeper left and right neighbour, in bin order (zero for the deepest lens)."""
    from .trace_kernel import BACKLIGHT, IMAGE

    U = int(angular_samples)
    F = profile.fov_deg
    n_resin = profile.clear_refractive_index
    pitch = profile.pixel_pitch_mm
    q = (np.arange(U)[:, None] + (np.arange(sub_angles)[None, :] + 0.5) / sub_angles) / U
    theta = np.radians(-F / 2 + q * F).ravel()  # (U * sub_angles,) world angles of the bundles
    out = {}
    depth = {w: (profile.no_lens_skin_mm if d is None else d.thickness_mm) for w, d in designs.items()}
    for w in sorted(designs):
        deeper = [v for v in designs if depth[v] > depth[w] + 1e-9 and designs[v] is not None]
        if not deeper:
            out[w] = (np.zeros((U, w)), np.zeros((U, w)))
            continue
        nb = min(deeper, key=lambda v: depth[v])  # the next deeper lens: the step a layout takes most
        sections = {}
        for key, (bl, br) in {"land": (0.0, 0.0), "left": (black_mm, 0.0), "right": (0.0, black_mm)}.items():
            geom = _three_elements(designs, w, nb, profile, bl, br, max(black_mm, profile.layer_mm))
            sections[key] = (geom, cross_section(geom, 0, tolerance_mm=1e-3, exact=True, image_plane=key == "land"))
        geom, _ = sections["land"]
        assert all(abs(g.z_top - geom.z_top) < 1e-12 for g, _ in sections.values())  # one height, one set of rays
        x0 = geom.x_pixels + nb * pitch
        xs = x0 + (np.arange(rays) + 0.5) / rays * w * pitch
        z_top = geom.z_top
        z0 = z_top + 1e-3
        X, TH = np.meshgrid(xs, theta)  # (U * sub, rays)
        d = np.stack([-np.sin(TH).ravel(), -np.cos(TH).ravel()], axis=1)
        origin = np.stack([X.ravel() + (z0 - z_top) * np.tan(TH).ravel(), np.full(X.size, z0)], axis=1)
        land = trace_section(sections["land"][1], origin, d, n_resin, 0.0)
        own = (land[:, 0] == IMAGE) & (land[:, 3] >= nb) & (land[:, 3] < nb + w)
        j = np.where(own, w - 1 - (land[:, 3].astype(np.int64) - nb), 0)  # physical offset -> bin (mirrored)
        u = np.repeat(np.arange(U), sub_angles * rays)
        losses = []
        for side in ("left", "right"):
            res = trace_section(sections[side][1], origin, d, n_resin, profile.black_attenuation_per_mm)
            absorbed = np.where(own & (res[:, 0] == BACKLIGHT), 1.0 - res[:, 1], 0.0)
            loss = np.zeros((U, w))
            np.add.at(loss, (u, j), absorbed)
            losses.append(loss / (sub_angles * rays))
        out[w] = (losses[0], losses[1])
    return out


def with_crossing(
    transfer: dict,
    profile,
    angular_samples: int,
    black_mm: float,
    model: str,
    image_surface: str,
    neighbour_widths=(),
):
    """``transfer`` (width -> :class:`~lenticad.solver.landing.LensTransfer`) with the crossing losses of each
    lens (:func:`crossing_losses`) for a neighbour holding ``black_mm`` of black; the next deeper neighbour is
    looked for among ``transfer``'s widths and ``neighbour_widths`` (a regular solve's candidates: the same
    charge as in the adaptive solve whose baseline it is)."""
    from ..layout import NO_LENS_WIDTH
    from ..optics.landing import LensTransfer
    from ..solver.lenses import DesignSpec, design_lens

    widths = (set(transfer) | {int(w) for w in neighbour_widths}) - {NO_LENS_WIDTH}
    designs: dict = {
        w: design_lens(
            DesignSpec(profile.fov_deg, profile.clear_refractive_index, w, model, image_surface),
            w * profile.pixel_pitch_mm,
        )
        for w in sorted(widths)
    }
    bare = NO_LENS_WIDTH in {int(w) for w in neighbour_widths}
    if bare:
        designs[NO_LENS_WIDTH] = None
    # the solve charges a step by the pair of widths it joins, taking the wider element for the deeper one
    depth = [profile.no_lens_skin_mm] if bare else []
    depth += [designs[w].thickness_mm for w in sorted(widths)]
    if any(b <= a for a, b in zip(depth, depth[1:])):
        from ..exceptions import ParameterError

        raise ParameterError(
            "`crossing`: the charge at width steps takes a wider lens to sit deeper, but this profile's lenses (and "
            f"its no_lens_skin_mm = {profile.no_lens_skin_mm:g}) are not deeper the wider they are; solve with "
            "`crossing=False`"
        )
    losses = cached_crossing_losses(designs, profile, angular_samples, black_mm)
    out = {w: t._replace(cross_left=losses[w][0], cross_right=losses[w][1]) for w, t in transfer.items()}
    if bare:  # the bare pixel shows its value at every angle (M = 1), and loses to a deeper neighbour too
        U = int(angular_samples)
        ones, zeros = np.ones((U, 1)), np.zeros((U, 1))
        out[NO_LENS_WIDTH] = LensTransfer(ones, zeros, zeros, *losses[NO_LENS_WIDTH])
    return out


#: The transmittance the solve assumes of a neighbour's pixel: its black is what a step charges. Chosen by
#: measurement (benchmarks/bench_trace_gain.py's light fields under the trace, printed): a quarter of the light
#: beat half of it on three of four light fields (by 0.1-0.8 dB; 0.05 dB behind on the fourth).
NEIGHBOUR_TRANSMITTANCE = 0.25


def typical_black_mm(profile) -> float:
    """The black (mm) of a pixel passing :data:`NEIGHBOUR_TRANSMITTANCE` of the light, within the profile's range:
    what the solve assumes a deeper neighbour holds (the same for every light field, in memory or streamed)."""
    t = -math.log(NEIGHBOUR_TRANSMITTANCE) / profile.black_attenuation_per_mm
    return float(min(t, profile.black_max_thickness_mm))


# --------------------------------------------------------------------------- cache
#
# The losses are a pure function of the lens designs, the profile's geometry, the sampling and the neighbour's
# black; measuring them traces every candidate width (about half a second for the default profile). They are kept
# in this process and in the lens-design cache folder, keyed on all of that and on the source of every module
# the measurement runs (an edit to the trace or the geometry measures them anew).

_MEMO: dict[str, dict] = {}


@functools.cache
def _code_hash() -> str:
    """A hash of the sources the measurement depends on: the trace, the cross-sections, the geometry, the designs."""
    root = Path(__file__).resolve().parent.parent
    files = sorted(
        [*root.joinpath("simulation").glob("*.py"), *root.joinpath("optics").glob("*.py")]
        + [root / "cad" / "geometry.py", root / "layout.py", root / "solver" / "lenses.py"]
    )
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _losses_key(designs: dict, profile, angular_samples: int, black_mm: float) -> str:
    spec = {
        "code": _code_hash(),
        "profile": profile.to_dict(),
        "U": int(angular_samples),
        "black_mm": float(black_mm).hex(),
        "designs": {str(w): None if d is None else [d.spec.key(), float(d.width_mm).hex()] for w, d in designs.items()},
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:24]


def cached_crossing_losses(
    designs: dict, profile, angular_samples: int, black_mm: float
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """:func:`crossing_losses`, measured once per machine: from this process's memo, else the lens-design cache
    folder (``crossing-<key>.npz``), else measured and stored there (an unwritable cache only costs time)."""
    from ..solver.lenses import cache_dir

    key = _losses_key(designs, profile, angular_samples, black_mm)
    if key in _MEMO:
        return {w: (a.copy(), b.copy()) for w, (a, b) in _MEMO[key].items()}
    path = cache_dir() / f"crossing-{key}.npz"
    out = None
    if path.is_file():
        try:
            with np.load(path) as z:
                out = {int(w): (z[f"l{w}"], z[f"r{w}"]) for w in designs}
        except (OSError, ValueError, KeyError):
            out = None  # a damaged entry is measured anew
    if out is None:
        out = crossing_losses(designs, profile, angular_samples, black_mm)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **{f"l{w}": a for w, (a, _) in out.items()}, **{f"r{w}": b for w, (_, b) in out.items()})
            os.replace(tmp, path)
        except OSError:
            pass
    if len(_MEMO) > 256:
        _MEMO.clear()
    _MEMO[key] = out
    return {w: (a.copy(), b.copy()) for w, (a, b) in out.items()}
