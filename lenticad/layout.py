"""Layout: the solver's output and the one object every later stage reads.

A Layout holds, per scanline, the element widths left to right (a width of 1 pixel is a bare
"no lens" pixel: a one-pixel lens has a single bin covering the whole field of view and emits
exactly what a bare pixel emits, so lenticad never prints one), and the image-surface pixel values.

Pixel convention: ``pixels[r, s + j]`` is the value of angular bin ``j`` of the element that starts
at column ``s``. Bin ``j = 0`` is the first angular sample (the first view after ordering, i.e. the
leftmost camera). This is *bin order*, not physical order: under a real lens the pixels are
mirrored (light from the left lands on the right), which the optics and CAD stages apply.

On disk a layout is two files side by side: ``layout.json`` (schema version, profile, sampling,
per scanline the widths and errors: readable by a person) and ``layout.npz`` (the pixel values).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import LayoutError
from .kinds import ImageSurfaceKind, LensModel, names
from .metrics import psnr_db  # noqa: F401  (also lenticad.layout.psnr_db, as before)

SCHEMA = "lenticad.layout"
SCHEMA_VERSION = 1
NO_LENS_WIDTH = 1


@dataclass(frozen=True)
class Lens:
    """One element of a scanline: ``width`` pixels starting at column ``start``.

    Attributes
    ----------
    start, width : int
        First column and width in pixels (width 1: a bare pixel, no lens).
    """

    start: int
    width: int

    @property
    def is_lens(self) -> bool:
        """False for a bare one-pixel element ("no lens")."""
        return self.width != NO_LENS_WIDTH


@dataclass(frozen=True)
class ScanlineLayout:
    """The optimal elements of one scanline.

    Attributes
    ----------
    widths : (L,) int64
        Element widths in pixels, left to right, summing to ``n``.
    error : float
        Total error of this scanline under the solver's objective.
    pixels : list of (w, C) float64 arrays
        Per element its pixel values, indexed by angular bin ``j``.
    """

    widths: np.ndarray
    error: float
    pixels: list[np.ndarray]

    @property
    def starts(self) -> np.ndarray:
        """(L,) first column of each element."""
        return np.concatenate(([0], np.cumsum(self.widths)[:-1])).astype(np.int64)


@dataclass(frozen=True)
class Sampling:
    """How the print samples the light field.

    ``columns`` × ``rows`` image-surface pixels of ``pixel_pitch_mm`` × ``scanline_height_mm``,
    ``angular_samples`` (U) rays per pixel over ``fov_deg``, ``channels`` colour channels.

    Attributes
    ----------
    columns, rows, angular_samples, channels : int
        n, rows, U and C of the solver's grid (U, rows, n, C).
    pixel_pitch_mm, scanline_height_mm, fov_deg : float or None
        The physical pixel (mm) and field of view (degrees); None for a layout solved on a bare array.
    """

    columns: int
    rows: int
    angular_samples: int
    channels: int
    pixel_pitch_mm: float | None = None
    scanline_height_mm: float | None = None
    fov_deg: float | None = None

    @property
    def print_width_mm(self) -> float | None:
        """Width of the pixel area (mm), or None without a pixel pitch."""
        return None if self.pixel_pitch_mm is None else self.columns * self.pixel_pitch_mm

    @property
    def print_height_mm(self) -> float | None:
        """Height of the pixel area (mm), or None without a scanline height."""
        return None if self.scanline_height_mm is None else self.rows * self.scanline_height_mm


@dataclass(frozen=True)
class Layout:
    """All scanlines of a print.

    Attributes
    ----------
    sampling : Sampling
    widths : (E,) int32
        Element widths of every scanline, concatenated row after row.
    row_offsets : (rows+1,) int64
        Scanline ``r`` owns ``widths[row_offsets[r]:row_offsets[r+1]]``.
    pixels : (rows, columns, C) float64
        Image-surface values in bin order (see the module docstring).
    row_error : (rows,) float64
        Exact box L2 error of each scanline's layout (the issue's error, whatever the objective).
    row_objective : (rows,) float64
        The objective the dynamic program minimised (equal to ``row_error`` for the exact error
        with no scanline window).
    candidate_widths : tuple of int
        Widths the solver could choose from.
    regular_error : dict int -> float
        Total exact error of a regular lenticular of each width (see
        :func:`lenticad.solver.regular_widths`), on the same grid.
    weight : float or None
        Spatial/angular weighting factor, None for the exact error.
    window : int
        Multi-scanline window half-width k.
    error_model : str
        ``pinhole`` (the paper's box error) or ``optics`` (the error through the built lenses); the
        errors above and the pixels are those of this model.
    viewing : dict or None
        ``{"distance_mm", "path_mm"}`` the optics model weighted the backlight at width steps by
        (:class:`lenticad.solver.optics_model.Viewing`), or None.
    crossing_black_mm : float or None
        The neighbour black (mm) for which the optics solve charged the light a deeper neighbour absorbs at
        width steps (``optimize(crossing=True)``); None when it did not.
    scanline_check : dict or None
        When each scanline was checked under a scene against the regular lenticulars
        (:mod:`lenticad.simulation.scanline_check`): the judge, every candidate's PSNR, how many scanlines
        come from each; None when not checked.
    colour_gamut : dict or None
        When the solve's targets were mapped into a colour printer's gamut first (``optimize(colour_gamut=True)``):
        ``{"profile": name, "samples_out_of_gamut": k, "samples": N}``; None when they were not.
    regular_px : int or None
        The lens width of a regular lenticular (``optimize --regular-px``: every scanline ``columns // w``
        lenses of that width from the left edge, bare pixels in the rest, pixels solved as the adaptive
        print's are); None for an adaptive layout.
    lens_model, image_surface : str
        The lenses the layout was solved for and is to be printed with (``aspheric``/``spherical``;
        ``planar``/``patches``/``facets``): the optics model traced these, and ``export`` builds them.
    """

    sampling: Sampling
    widths: np.ndarray
    row_offsets: np.ndarray
    pixels: np.ndarray
    row_error: np.ndarray
    row_objective: np.ndarray
    candidate_widths: tuple[int, ...]
    regular_error: dict[int, float] = field(default_factory=dict)
    weight: float | None = None
    window: int = 0
    error_model: str = "pinhole"
    viewing: dict[str, Any] | None = None
    regular_px: int | None = None
    crossing_black_mm: float | None = None
    scanline_check: dict[str, Any] | None = None
    colour_gamut: dict[str, Any] | None = None
    lens_model: str = "aspheric"
    image_surface: str = "planar"
    values: str = "encoded"
    profile: dict[str, Any] | None = None
    source: str = ""
    source_reading: dict[str, Any] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        """Number of scanlines."""
        return self.sampling.rows

    @property
    def error(self) -> float:
        """Total exact error of the print, summed in scanline order (float64)."""
        return float(math.fsum(self.row_error))

    def scanline_widths(self, row: int) -> np.ndarray:
        """(L,) element widths of scanline ``row``, left to right."""
        return self.widths[self.row_offsets[row] : self.row_offsets[row + 1]]

    def scanline(self, row: int) -> ScanlineLayout:
        """Scanline ``row`` as a :class:`ScanlineLayout`."""
        widths = self.scanline_widths(row).astype(np.int64)
        starts = np.concatenate(([0], np.cumsum(widths)[:-1]))
        pixels = [self.pixels[row, s : s + w].copy() for s, w in zip(starts, widths)]
        return ScanlineLayout(widths=widths, error=float(self.row_error[row]), pixels=pixels)

    def lenses(self, row: int) -> Iterator[Lens]:
        """The elements of scanline ``row``, left to right."""
        start = 0
        for w in self.scanline_widths(row):
            yield Lens(start=start, width=int(w))
            start += int(w)

    def width_histogram(self) -> dict[int, int]:
        """How many elements of each width the whole print uses."""
        values, counts = np.unique(self.widths, return_counts=True)
        return {int(v): int(c) for v, c in zip(values, counts)}

    def mse(self, error: float | None = None) -> float:
        """Mean squared error per ray and channel: error / (U · n · rows · C)."""
        s = self.sampling
        total = self.error if error is None else error
        return total / (s.angular_samples * s.columns * s.rows * s.channels)


def owners(layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, n) index of the element holding each column, and its start and width."""
    width = layout.widths.astype(np.int64)
    index = np.repeat(np.arange(width.size), width).reshape(layout.rows, layout.sampling.columns)
    ends = np.cumsum(width)
    counts = np.diff(layout.row_offsets)
    start = ends - width - np.repeat(ends[layout.row_offsets[:-1]] - width[layout.row_offsets[:-1]], counts)
    return index, start[index], width[index]


def physical_pixels(layout: Layout, values: np.ndarray) -> np.ndarray:
    """(rows, n, C) values in physical order: each element's bins mirrored under it
    (physical column ``c`` of an element at ``s`` of width ``w`` shows bin column ``2s + w - 1 - c``)."""
    _, start, width = owners(layout)
    cols = np.arange(layout.sampling.columns)[None, :]
    src = 2 * start + width - 1 - cols
    return np.take_along_axis(values, src[..., None], axis=1)


# --------------------------------------------------------------------------- disk


def _json_float(x: float | None) -> float | str | None:
    if x is None:
        return None
    return x if math.isfinite(x) else str(x)


def layout_to_json(layout: Layout) -> dict[str, Any]:
    """The human-readable part of a layout (the ``layout.json`` document)."""
    return {**_json_head(layout), "scanlines": [_json_scanline(layout, r) for r in range(layout.sampling.rows)]}


def _json_scanline(layout: Layout, r: int) -> dict[str, Any]:
    return {
        "widths_px": layout.scanline_widths(r).tolist(),
        "error": float(layout.row_error[r]),
        "objective": _json_float(float(layout.row_objective[r])),
    }


def _write_layout_json(layout: Layout, fh) -> None:
    """``layout_to_json`` written to the text file ``fh`` one scanline at a time (a whole print's
    element widths never become one Python list): the head indented, one line per scanline."""
    head = json.dumps(_json_head(layout), indent=1, allow_nan=False)
    fh.write(head[:-2] + ',\n "scanlines": [')
    for r in range(layout.sampling.rows):
        fh.write(("\n  " if r == 0 else ",\n  ") + json.dumps(_json_scanline(layout, r), allow_nan=False))
    fh.write("\n ]\n}")


def _json_head(layout: Layout) -> dict[str, Any]:
    s = layout.sampling
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "source": layout.source,
        **({"source_reading": layout.source_reading} if layout.source_reading else {}),
        "values": layout.values,
        "profile": layout.profile,
        "sampling": {
            "columns": s.columns,
            "rows": s.rows,
            "angular_samples": s.angular_samples,
            "channels": s.channels,
            "pixel_pitch_mm": s.pixel_pitch_mm,
            "scanline_height_mm": s.scanline_height_mm,
            "fov_deg": s.fov_deg,
            "print_width_mm": s.print_width_mm,
            "print_height_mm": s.print_height_mm,
        },
        "solver": {
            "candidate_widths_px": list(layout.candidate_widths),
            "no_lens_width_px": NO_LENS_WIDTH,
            "weight": layout.weight,
            "window": layout.window,
            "error_model": layout.error_model,
            "viewing": layout.viewing,
            "regular_px": layout.regular_px,
            "crossing_black_mm": layout.crossing_black_mm,
            **({"scanline_check": layout.scanline_check} if layout.scanline_check else {}),
            **({"colour_gamut": layout.colour_gamut} if layout.colour_gamut else {}),
            "lens_model": layout.lens_model,
            "image_surface": layout.image_surface,
            "total_error": layout.error,
            "regular_error": {str(k): v for k, v in sorted(layout.regular_error.items())},
        },
        "pixels_file": "layout.npz",
        "pixel_order": "bin order: pixels[r, s+j] is angular bin j of the element starting at column s",
    }


def _savez_streamed(path: Path, **arrays) -> None:
    """``np.savez_compressed`` (a zip of ``.npy`` members, fixed 1980 timestamps: the same arrays give the
    same bytes) written in slices of about 4 MB, so no copy of a large array is made."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for name, value in arrays.items():
            arr = np.asarray(value)
            if not arr.flags.c_contiguous:  # (ascontiguousarray would make a 0-d value 1-d)
                arr = arr.copy(order="C")
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array_header_1_0(member, np.lib.format.header_data_from_array_1_0(arr))
                flat = arr.reshape(-1)
                step = max(1, (4 << 20) // max(1, arr.itemsize))
                for i in range(0, flat.size, step):
                    member.write(memoryview(flat[i : i + step]).cast("B"))  # type: ignore[arg-type]  # ndarray is a buffer


def save_layout(layout: Layout, out_dir: str | Path) -> Path:
    """Write a layout as ``layout.json`` (sampling, solver settings, errors, embedded profile) and
    ``layout.npz`` (element widths (E,) int32, row offsets (rows+1,) int64, pixels (rows, columns, C)
    float64) into ``out_dir``, each atomically and durably.

    Parameters
    ----------
    layout : Layout
    out_dir : str or Path
        Created if missing.

    Returns
    -------
    Path
        The ``layout.json`` written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from .output import published

    # straight into the file (atomic and durable): a whole print's pixels are not held twice in memory
    with published(out / "layout.npz", out / ".layout.npz.tmp") as tmp:
        _savez_streamed(
            tmp,
            schema_version=np.int64(SCHEMA_VERSION),
            pixels=layout.pixels,
            widths=layout.widths,
            row_offsets=layout.row_offsets,
            row_error=layout.row_error,
            row_objective=layout.row_objective,
        )
    with published(out / "layout.json", out / ".layout.json.tmp") as tmp, open(tmp, "w", encoding="utf-8") as fh:
        _write_layout_json(layout, fh)
    return out / "layout.json"


def load_layout(path: str | Path) -> Layout:
    """Read a layout written by :func:`save_layout`.

    Parameters
    ----------
    path : str or Path
        The ``layout.json`` file, or the folder holding it (and ``layout.npz``).

    Returns
    -------
    Layout
        With its pixels (rows, columns, C) float64, element widths and errors; raises
        :class:`LayoutError` naming the file when either file is missing, damaged or inconsistent.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "layout.json"
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LayoutError(f"layout {p}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LayoutError(f"layout {p}: not a readable layout.json ({exc})") from None
    if not isinstance(meta, dict) or meta.get("schema") != SCHEMA:
        raise LayoutError(f"layout {p}: not a lenticad layout (expected schema {SCHEMA!r})")
    if meta.get("schema_version") != SCHEMA_VERSION:
        raise LayoutError(
            f"layout {p}: schema_version {meta.get('schema_version')!r}, this lenticad reads {SCHEMA_VERSION}"
        )
    npz_path = p.parent / str(meta.get("pixels_file", "layout.npz"))
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in ("pixels", "widths", "row_offsets", "row_error", "row_objective")}
    except FileNotFoundError:
        raise LayoutError(f"layout {p}: its pixel file {npz_path} is missing") from None
    except (OSError, ValueError, KeyError) as exc:
        raise LayoutError(f"layout {p}: pixel file {npz_path} is unreadable ({exc})") from None
    try:
        smp = meta["sampling"]
        sampling = Sampling(
            columns=int(smp["columns"]),
            rows=int(smp["rows"]),
            angular_samples=int(smp["angular_samples"]),
            channels=int(smp["channels"]),
            pixel_pitch_mm=smp.get("pixel_pitch_mm"),
            scanline_height_mm=smp.get("scanline_height_mm"),
            fov_deg=smp.get("fov_deg"),
        )
        solver = meta["solver"]
        layout = Layout(
            sampling=sampling,
            widths=arrays["widths"].astype(np.int32),
            row_offsets=arrays["row_offsets"].astype(np.int64),
            pixels=arrays["pixels"].astype(np.float64),
            row_error=arrays["row_error"].astype(np.float64),
            row_objective=arrays["row_objective"].astype(np.float64),
            candidate_widths=tuple(int(w) for w in solver["candidate_widths_px"]),
            regular_error={int(k): float(v) for k, v in solver.get("regular_error", {}).items()},
            weight=solver.get("weight"),
            window=int(solver.get("window", 0)),
            error_model=str(solver.get("error_model", "pinhole")),
            viewing=solver.get("viewing"),
            regular_px=None if solver.get("regular_px") is None else int(solver["regular_px"]),
            crossing_black_mm=None if solver.get("crossing_black_mm") is None else float(solver["crossing_black_mm"]),
            scanline_check=_scanline_check(solver.get("scanline_check"), str(p)),
            colour_gamut=_colour_gamut(solver.get("colour_gamut"), str(p)),
            # layouts written before these were recorded were solved for the then only lenses
            lens_model=str(solver.get("lens_model", "aspheric")),
            image_surface=str(solver.get("image_surface", "planar")),
            values=str(meta.get("values", "encoded")),
            profile=meta.get("profile"),
            source=str(meta.get("source", "")),
            source_reading=_source_reading(meta.get("source_reading", {}), str(p)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise LayoutError(f"layout {p}: missing or invalid field ({exc})") from None
    validate_layout(layout, str(p))
    # the readable widths must agree with the array ones
    for r, line in enumerate(meta.get("scanlines", [])):
        if [int(w) for w in line.get("widths_px", [])] != [int(w) for w in layout.scanline_widths(r)]:
            raise LayoutError(f"layout {p}: scanline {r} widths in layout.json disagree with {npz_path.name}")
    return layout


def _check_viewing(v, where: str) -> None:
    """``solver.viewing`` as written by the solve: None or a table of numbers (``distance_mm`` may be ``inf``)."""
    if v is None:
        return
    if not isinstance(v, dict):
        raise LayoutError(f"{where}: solver.viewing must be a table, got {type(v).__name__}")

    def number(x) -> bool:
        return isinstance(x, int | float) and not isinstance(x, bool)

    if "distance_mm" in v and v["distance_mm"] is not None and not number(v["distance_mm"]):
        raise LayoutError(f"{where}: solver.viewing.distance_mm must be a number (mm), got {v['distance_mm']!r}")
    for key in ("path_mm", "zone_mm"):
        x = v.get(key)
        if x is not None and not (isinstance(x, list | tuple) and len(x) == 2 and all(number(a) for a in x)):
            raise LayoutError(f"{where}: solver.viewing.{key} must be two numbers (mm), got {x!r}")


def validate_layout(layout: Layout, where: str = "layout") -> None:
    """Raise :class:`LayoutError` when the arrays of a layout do not fit together."""
    s = layout.sampling
    if layout.pixels.shape != (s.rows, s.columns, s.channels):
        raise LayoutError(f"{where}: pixels shaped {layout.pixels.shape}, expected {(s.rows, s.columns, s.channels)}")
    if (
        layout.row_offsets.shape != (s.rows + 1,)
        or layout.row_offsets[0] != 0
        or layout.row_offsets[-1] != layout.widths.size
    ):
        raise LayoutError(f"{where}: row offsets do not index the widths")
    if np.any(layout.widths < 1):
        raise LayoutError(f"{where}: element widths must be >= 1 pixel")
    if layout.profile is not None and not isinstance(layout.profile, dict):
        raise LayoutError(f"{where}: profile must be the embedded profile's table, got {type(layout.profile).__name__}")
    _check_viewing(layout.viewing, where)
    if layout.error_model not in ("pinhole", "optics"):
        raise LayoutError(f"{where}: solver.error_model must be 'pinhole' or 'optics', got {layout.error_model!r}")
    if layout.lens_model not in names(LensModel):
        raise LayoutError(f"{where}: solver.lens_model must be 'spherical' or 'aspheric', got {layout.lens_model!r}")
    if layout.image_surface not in names(ImageSurfaceKind):
        raise LayoutError(
            f"{where}: solver.image_surface must be planar, patches, facets or curve, got {layout.image_surface!r}"
        )
    sums = np.add.reduceat(layout.widths.astype(np.int64), layout.row_offsets[:-1]) if s.rows else np.zeros(0)
    if s.rows and np.any(np.diff(layout.row_offsets) == 0) or np.any(sums != s.columns):
        raise LayoutError(f"{where}: every scanline's widths must sum to {s.columns} columns")
    if not np.all(np.isfinite(layout.pixels)):
        raise LayoutError(f"{where}: pixel values hold NaN or infinity")


def _scanline_check(value: Any, where: str) -> dict[str, Any] | None:
    """``solver.scanline_check`` of a layout file (what :mod:`lenticad.simulation.scanline_check` recorded), or None."""
    if value is None:
        return None
    if not isinstance(value, dict) or not isinstance(value.get("scanlines_from"), dict):
        raise LayoutError(f"layout {where}: solver.scanline_check: expected the table the check writes, got {value!r}")
    return value


def _colour_gamut(value: Any, where: str) -> dict[str, Any] | None:
    """``solver.colour_gamut`` of a layout file, checked: None, or the profile and the out-of-gamut count."""
    if value is None:
        return None
    ok = isinstance(value, dict) and isinstance(value.get("profile"), str)
    counts = [value.get(k) for k in ("samples_out_of_gamut", "samples")] if ok else []
    if not ok or not all(isinstance(c, int) and c >= 0 for c in counts) or counts[0] > counts[1]:
        raise LayoutError(
            f"layout {where}: solver.colour_gamut: expected {{profile, samples_out_of_gamut, samples}}, got {value!r}"
        )
    return dict(value)


def _source_reading(value: Any, where: str) -> dict[str, Any]:
    """``source_reading`` of a layout file, checked field by field (how its input was read: see
    :attr:`lenticad.lightfield.LightField.reading`)."""
    if not isinstance(value, dict):
        raise LayoutError(f"layout {where}: source_reading: expected a table, got {value!r}")
    out: dict[str, Any] = {}
    if "reverse" in value:
        if not isinstance(value["reverse"], bool):
            got = value["reverse"]
            raise LayoutError(f"layout {where}: source_reading.reverse: expected true or false, got {got!r}")
        out["reverse"] = value["reverse"]
    if "scale" in value:
        sc = value["scale"]
        if not (isinstance(sc, (int, float)) and not isinstance(sc, bool) and math.isfinite(sc) and sc > 0):
            raise LayoutError(f"layout {where}: source_reading.scale: expected a number > 0, got {sc!r}")
        out["scale"] = float(sc)
    if "background" in value:
        bg = value["background"]
        ok = isinstance(bg, list) and len(bg) in (1, 3)
        if not (ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v <= 1 for v in bg)):
            raise LayoutError(
                f"layout {where}: source_reading.background: expected 1 or 3 values in [0, 1], got {bg!r}"
            )
        out["background"] = [float(v) for v in bg]
    if "grid" in value:
        grid = value["grid"]
        if not (isinstance(grid, list) and len(grid) == 2 and all(isinstance(v, int) and v >= 1 for v in grid)):
            raise LayoutError(f"layout {where}: source_reading.grid: expected [rows, cols], got {grid!r}")
        row, path = value.get("grid_row"), value.get("path")
        if not (isinstance(row, int) and 0 <= row < grid[0]):
            raise LayoutError(f"layout {where}: source_reading.grid_row: expected 0..{grid[0] - 1}, got {row!r}")
        if not isinstance(path, str):
            raise LayoutError(f"layout {where}: source_reading.path: expected the grid image's path, got {path!r}")
        out.update(grid=list(grid), grid_row=row, path=path)
    if "filter" in value:
        from .lightfield import RESAMPLING_FILTERS as FILTERS

        if value["filter"] not in FILTERS:
            got, names = value["filter"], ", ".join(FILTERS)
            raise LayoutError(f"layout {where}: source_reading.filter: expected one of {names}, got {got!r}")
        out["filter"] = value["filter"]
    return out
