"""LightField: a horizontal row of views, loaded with OpenImageIO, validated, resampled.

Accepted inputs
---------------
* a folder of views: PNG, JPEG, TIFF, BMP or OpenEXR files (8/16-bit integer, half or float),
  ordered by natural sort of their names (``8_2`` before ``8_10``); other files are ignored;
* one grid ("quilt") image holding ROWS x COLS views, with the row to use;
* a ``.npy`` / ``.npz`` array shaped (views, height, width[, channels]).

For prints larger than memory, :func:`open_lazy` opens a folder of views or a ``.npy`` without reading its
pixels and :class:`LazyViews` reads a range of rows at a time, with the same checks and values as the in-memory
reader (the streaming solve, :mod:`lenticad.streaming`, reads its blocks so).

Values
------
Integer images are normalised to [0, 1] (8-bit / 255, 16-bit / 65535); float images and float
arrays are taken as stored. By default the solver works on these values *as stored*: for 8/16-bit
files that is the sRGB-encoded signal, which is roughly perceptually uniform, like the Matlab
original. ``linear=True`` (CLI ``--linear``) decodes sRGB integer images to linear light first;
float inputs (EXR, float TIFF, arrays) are taken to be linear already. The light field records
which it holds in ``encoding`` ("srgb" or "linear") so outputs can be displayed correctly.
Alpha channels are dropped.

Arrays are shaped (views, rows, cols, channels) and float64.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.sparse

from .color import linear_to_srgb, srgb_to_linear  # noqa: F401  (also lenticad.lightfield.srgb_to_linear, as before)
from .exceptions import LightFieldError, ParameterError
from .kinds import ResamplingFilter, names

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".exr"})
#: Integer image types read as their range: stored value / this = the light value in [0, 1].
INT_SCALE = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}


@dataclass(frozen=True)
class LightField:
    """A row of views.

    Attributes
    ----------
    views : (V, H, W, C) float64
        View 0 is the leftmost camera position.
    encoding : str
        "srgb" (values as stored in integer images) or "linear".
    source : str
        Where it was read from.
    reading : dict
        How, beyond the file itself (what :func:`load_lightfield` needs to read it again the same way):
        ``reverse`` (True when the views were reversed), ``grid`` ([rows, cols]), ``grid_row`` and ``path``
        (the grid image) for a row of a grid image; empty when read as stored.
    """

    views: np.ndarray
    encoding: str = "srgb"
    source: str = ""
    reading: dict = field(default_factory=dict)

    @property
    def num_views(self) -> int:
        """Number of views V of ``views`` (V, H, W, C)."""
        return self.views.shape[0]

    @property
    def height(self) -> int:
        """View height H in pixels."""
        return self.views.shape[1]

    @property
    def width(self) -> int:
        """View width W in pixels."""
        return self.views.shape[2]

    @property
    def channels(self) -> int:
        """Channels C per pixel (1 gray or 3 RGB)."""
        return self.views.shape[3]

    def reversed(self) -> LightField:
        """The same views in the opposite order (for rigs that move right to left)."""
        reading = {k: v for k, v in self.reading.items() if k != "reverse"}
        if not self.reading.get("reverse"):
            reading["reverse"] = True
        return replace(self, views=self.views[::-1].copy(), reading=reading)


def natural_key(name: str) -> tuple:
    """Sort key that orders embedded numbers by value: ``8_2`` < ``8_10``."""
    parts = re.split(r"(\d+)", name)
    return tuple((0, int(p), p) if p.isdigit() else (1, p.lower(), p) for p in parts if p != "")


_FD2_LOCK = threading.Lock()  # one redirection of fd 2 at a time (threads share it)


@contextlib.contextmanager
def c_stderr_silenced():
    """Silence what C libraries write straight to file descriptor 2 while an image is read (libpng
    prints its own "libpng error: ..." lines), so a bad file gives lenticad's one line; the
    library's message reaches the user through OpenImageIO's ``geterror``."""
    sys.stderr.flush()
    with _FD2_LOCK:  # dup inside the lock: another thread's redirection must not be saved as "stderr"
        try:
            saved = os.dup(2)
        except OSError:  # pragma: no cover - no fd 2
            yield
            return
        try:
            with open(os.devnull, "wb") as sink:
                os.dup2(sink.fileno(), 2)
                yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def one_line(message: str) -> str:
    """The first non-empty line of a library's (possibly multi-line) error."""
    return next((line.strip() for line in message.splitlines() if line.strip()), "")


def read_image(
    path: Path, rows: tuple[int, int] | None = None, background: tuple[float, ...] | None = None
) -> tuple[np.ndarray, bool]:
    """Read one image with OpenImageIO (only the scanlines ``rows = (y0, y1)`` when given).

    Alpha is dropped, or with ``background`` (sRGB-encoded values in [0, 1], one per colour channel or one for all)
    the colour is composited over it (:func:`composite_over`).

    Returns
    -------
    pixels : (H, W, C) float64, alpha dropped or composited, integers normalised to [0, 1]
    is_integer : bool
        Whether the file stores integer samples (so holds an encoded signal).
    """
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # the colour as stored: alpha is dropped, not multiplied in
    with c_stderr_silenced():
        inp = oiio.ImageInput.open(str(path), config)
        if inp is None:
            raise LightFieldError(f"{path}: cannot read image ({one_line(oiio.geterror()) or 'unknown format'})")
        try:
            spec = inp.spec()
            if rows is None:
                data = inp.read_image(0, 0, 0, spec.nchannels, "unknown")
            else:
                data = inp.read_scanlines(0, 0, rows[0], rows[1], 0, 0, spec.nchannels, "unknown")
            if data is None:
                raise LightFieldError(f"{path}: corrupt or truncated image ({one_line(inp.geterror())})")
            alpha = spec.alpha_channel
            associated = not spec.get_int_attribute("oiio:UnassociatedAlpha", 0)
        finally:
            inp.close()
    data = np.asarray(data)
    if data.ndim == 2:
        data = data[:, :, None]
    is_integer = np.issubdtype(data.dtype, np.integer)
    if is_integer:
        scale = INT_SCALE.get(data.dtype, float(np.iinfo(data.dtype).max))
        pixels = data.astype(np.float64) / scale
    else:
        pixels = data.astype(np.float64)
    if pixels.shape[2] in (2, 4) or 0 <= alpha < pixels.shape[2]:
        a = alpha if alpha >= 0 else pixels.shape[2] - 1
        keep = [c for c in range(pixels.shape[2]) if c != a]
        coverage = pixels[:, :, a : a + 1]
        pixels = pixels[:, :, keep]
        if background is not None:
            check_channels(pixels.shape[2], str(path), stored=data.shape[2])  # before the background's size is read
            pixels = composite_over(pixels, coverage, background, encoded=is_integer, associated=associated)
    check_channels(pixels.shape[2], str(path), stored=data.shape[2])
    return pixels, is_integer


def parse_background(text: str | Sequence[float] | None) -> tuple[float, ...] | None:
    """``--background``: "G" or "R,G,B" (sRGB-encoded, each in [0, 1]) -> a tuple; None stays None."""
    if text is None:
        return None
    parts = text.split(",") if isinstance(text, str) else list(text)
    try:
        values = tuple(float(v) for v in parts)
    except (TypeError, ValueError):
        values = ()
    if len(values) not in (1, 3) or not all(math.isfinite(v) and 0 <= v <= 1 for v in values):
        raise ParameterError(
            f"`background`: expected one gray or three R,G,B values in [0, 1] (sRGB-encoded), got {text!r}"
        )
    return values


def check_scale(scale: float | None) -> float | None:
    """``--scale``: a finite divisor > 0 for floating-point light, or None."""
    if scale is None:
        return None
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ParameterError(f"`scale`: expected a finite number > 0 to divide floating-point light by, got {scale!r}")
    return float(scale)


def composite_over(
    colour: np.ndarray, alpha: np.ndarray, background: Sequence[float], *, encoded: bool, associated: bool = False
) -> np.ndarray:
    """``colour`` (H, W, C) with coverage ``alpha`` (H, W, 1) over a flat ``background`` (sRGB-encoded, one value
    per channel or one for all), in linear light: ``c a + b (1 - a)`` (``c + b (1 - a)`` for associated,
    premultiplied alpha as EXR stores it). ``encoded`` values (integer images: sRGB) are decoded first and encoded
    again after."""
    bg = np.asarray(background, dtype=np.float64)
    if bg.size not in (1, colour.shape[2]):
        raise ParameterError(f"`background`: {bg.size} values for an image with {colour.shape[2]} colour channel(s)")
    bg_lin = srgb_to_linear(bg).reshape(1, 1, -1)
    a = np.clip(alpha, 0.0, 1.0)
    if associated:  # premultiplied: stored as is, blended in the space it is stored in
        b = bg_lin if not encoded else bg.reshape(1, 1, -1)
        return colour + b * (1.0 - a)
    lin = srgb_to_linear(colour) if encoded else colour
    out = lin * a + bg_lin * (1.0 - a)
    return linear_to_srgb(out) if encoded else out


#: Floating-point light above this is refused (a print shows at most white; half floats round 1 to 1 exactly).
MAX_FLOAT_VALUE = 1.001


def validate_values(pixels: np.ndarray, where: str, floating: bool = True) -> None:
    """Refuse (one :class:`LightFieldError` naming ``where``) light that is not finite, negative, or (for
    ``floating`` values) above 1 as stored."""
    if not np.all(np.isfinite(pixels)):
        raise LightFieldError(f"{where}: holds NaN or infinite values; expected finite light values")
    if np.any(pixels < 0):
        raise LightFieldError(f"{where}: holds negative values (min {pixels.min():g}); expected light values >= 0")
    top = float(pixels.max()) if pixels.size else 0.0
    if floating and top > MAX_FLOAT_VALUE:
        hint = " (0..255 data: divide by 255 or store as uint8)" if top > 2 else ""
        raise LightFieldError(f"{where}: floating-point values up to {top:g}; expected linear light in [0, 1]{hint}")


def scaled_values(pixels: np.ndarray, integer: bool, scale: float | None, where: str) -> np.ndarray:
    """Floating-point light divided by ``scale`` (``--scale``, e.g. 255 for 0..255 data, the peak of HDR views);
    integer data is already scaled by its range: refused with a scale."""
    if scale is None:
        return pixels
    if integer:
        raise LightFieldError(
            f"{where}: stores integers (scaled by their range, 255 or 65535); `scale` applies to "
            "floating-point light only"
        )
    return pixels / scale


def _reading(scale: float | None, background: tuple | None) -> dict:
    out: dict = {}
    if scale is not None:
        out["scale"] = scale
    if background is not None:
        out["background"] = list(background)
    return out


def _finish(
    views: np.ndarray, integer: bool, linear: bool, reverse: bool, source: str, reading: dict | None = None
) -> LightField:
    if views.shape[0] < 2:
        raise LightFieldError(f"{source}: {views.shape[0]} view(s); a light field needs at least 2")
    encoding = "srgb" if integer else "linear"
    if linear and integer:
        views = srgb_to_linear(views)
        encoding = "linear"
    lf = LightField(
        views=np.ascontiguousarray(views, dtype=np.float64), encoding=encoding, source=source, reading=reading or {}
    )
    return lf.reversed() if reverse else lf


def view_files(folder: Path) -> list[Path]:
    """The image files of a folder of views, in natural order."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
    return sorted(files, key=lambda p: natural_key(p.name))


def load_folder(
    folder: Path,
    *,
    linear: bool = False,
    reverse: bool = False,
    scale: float | None = None,
    background: tuple[float, ...] | None = None,
) -> LightField:
    """Load a folder of views (see the module docstring; ``scale``, ``background``: :func:`load_lightfield`)."""
    files = view_files(folder)
    if not files:
        kinds = ", ".join(sorted(IMAGE_SUFFIXES))
        raise LightFieldError(f"{folder}: no view images found (expected files ending in {kinds})")
    if len(files) < 2:
        raise LightFieldError(f"{folder}: only 1 view ({files[0].name}); a light field needs at least 2")
    views = []
    integer_kinds: set[bool] = set()
    first_shape = None
    for f in files:
        pixels, integer = read_image(f, background=background)
        pixels = scaled_values(pixels, integer, scale, str(f))
        if first_shape is None:
            first_shape = pixels.shape
        elif pixels.shape != first_shape:
            h, w, c = pixels.shape
            raise LightFieldError(
                f"{f}: view is {w}x{h} with {c} channel(s), expected {first_shape[1]}x{first_shape[0]} "
                f"with {first_shape[2]} like {files[0].name}"
            )
        validate_values(pixels, str(f), floating=not integer)
        integer_kinds.add(integer)
        views.append(pixels)
    if len(integer_kinds) > 1:
        raise LightFieldError(f"{folder}: mixes integer and floating-point images; expected one kind")
    return _finish(np.stack(views), integer_kinds.pop(), linear, reverse, str(folder), _reading(scale, background))


def parse_grid(text: str) -> tuple[int, int]:
    """``"ROWSxCOLS"`` -> (rows, cols)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise ParameterError(f"`grid`: expected ROWSxCOLS such as 5x9, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def load_grid_image(
    path: Path,
    grid: tuple[int, int],
    row: int | None = None,
    *,
    linear: bool = False,
    reverse: bool = False,
    scale: float | None = None,
    background: tuple[float, ...] | None = None,
) -> LightField:
    """Load one row of a grid ("quilt") image of ``grid = (rows, cols)`` views.

    ``row`` counts from the top, from 0; by default the middle row. Views are read left to right.
    """
    rows, cols = grid
    pixels, integer = read_image(path, background=background)
    pixels = scaled_values(pixels, integer, scale, str(path))
    h, w, _ = pixels.shape
    if h % rows or w % cols:
        raise LightFieldError(f"{path}: {w}x{h} pixels do not split into a {rows}x{cols} grid of equal views")
    if row is None:
        row = rows // 2
    if not 0 <= row < rows:
        raise ParameterError(f"`grid_row`: expected 0..{rows - 1} for a {rows}x{cols} grid, got {row}")
    vh, vw = h // rows, w // cols
    strip = pixels[row * vh : (row + 1) * vh]
    views = np.stack([strip[:, c * vw : (c + 1) * vw] for c in range(cols)])
    validate_values(views, str(path), floating=not integer)
    reading = {"grid": [rows, cols], "grid_row": int(row), "path": str(Path(path).resolve())}
    reading.update(_reading(scale, background))
    return _finish(views, integer, linear, reverse, f"{path} row {row}", reading)


def load_array(path: Path, *, linear: bool = False, reverse: bool = False, scale: float | None = None) -> LightField:
    """Load a ``.npy`` or ``.npz`` light field shaped (views, height, width[, channels]).

    A ``.npz`` must hold one array, or one named ``lightfield``. uint8/uint16 arrays are
    normalised like image files; float arrays are taken as linear values as stored.
    """
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                keys = list(z.keys())
                if "lightfield" in keys:
                    arr = z["lightfield"]
                elif len(keys) == 1:
                    arr = z[keys[0]]
                else:
                    raise LightFieldError(f"{path}: holds arrays {keys}; expected one array, or one named 'lightfield'")
        else:
            arr = np.load(path, allow_pickle=False)
    except LightFieldError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise LightFieldError(f"{path}: not a readable NumPy file ({exc})") from None
    if arr.ndim == 3:
        arr = arr[..., None]
    if arr.ndim != 4:
        raise LightFieldError(f"{path}: array shaped {arr.shape}; expected (views, height, width[, channels])")
    check_array_dtype(arr.dtype, str(path))
    check_channels(arr.shape[3], str(path))
    integer = np.issubdtype(arr.dtype, np.integer)
    views = arr.astype(np.float64) / INT_SCALE.get(arr.dtype, 1.0) if integer else arr.astype(np.float64)
    if min(views.shape[1:]) < 1:
        raise LightFieldError(f"{path}: array shaped {arr.shape} has an empty axis")
    views = scaled_values(views, integer, scale, str(path))
    validate_values(views, str(path), floating=not integer)
    return _finish(views, integer, linear, reverse, str(path), _reading(scale, None))


def check_array_dtype(dtype, where: str) -> None:
    """A NumPy light field holds uint8 or uint16 (scaled by their range) or floats (linear light in [0, 1]):
    refuse any other kind, naming the input (the in-memory and the streaming readers alike)."""
    dtype = np.dtype(dtype)
    if np.issubdtype(dtype, np.floating) or dtype in INT_SCALE:
        return
    raise LightFieldError(
        f"{where}: array of {dtype}; expected uint8 or uint16 (scaled by 255 or 65535) or floating-point linear "
        "light in [0, 1]"
    )


def check_channels(channels: int, where: str, stored: int | None = None) -> None:
    """A print is gray or colour: refuse arrays with another number of channels (``stored``: before the alpha
    channel was dropped), naming the input."""
    if channels not in (1, 3):
        what = f"{channels} channels" if stored in (None, channels) else f"{stored} channels ({channels} without alpha)"
        raise LightFieldError(f"{where}: {what}; expected 1 (gray) or 3 (RGB) per pixel, with or without alpha")


def load_lightfield(
    source: str | Path,
    *,
    grid: str | tuple[int, int] | None = None,
    grid_row: int | None = None,
    linear: bool = False,
    reverse: bool = False,
    scale: float | None = None,
    background: str | Sequence[float] | None = None,
) -> LightField:
    """Load a light field from a folder of views, a grid image, or a NumPy file.

    Parameters
    ----------
    source : path
        Folder, image file (with ``grid``), or ``.npy``/``.npz``.
    grid : "ROWSxCOLS" or (rows, cols), optional
        The source is one image holding this grid of views.
    grid_row : int, optional
        Row of the grid to use (from the top, from 0); default the middle row.
    linear : bool
        Decode sRGB integer images to linear light before solving.
    reverse : bool
        Reverse the view order.
    scale : float, optional
        Divide floating-point light by this (``--scale``): 255 for floats holding 0..255, the peak of HDR
        views; without it floats must lie in [0, 1]. Integer images are scaled by their range and refuse it.
    background : "G", "R,G,B" or a sequence, optional
        Composite views with alpha over this flat colour (sRGB-encoded, in [0, 1]; ``--background``), in
        linear light; without it alpha is dropped (the colour as stored). Arrays have no alpha.
    """
    scale = check_scale(scale)
    background = parse_background(background)
    path = Path(source)
    if not path.exists():
        raise LightFieldError(f"{path}: no such file or folder")
    if grid is not None:
        shape = parse_grid(grid) if isinstance(grid, str) else tuple(grid)
        if path.is_dir():
            raise LightFieldError(f"{path}: `grid` expects one grid image, got a folder")
        return load_grid_image(
            path,
            shape,  # type: ignore[arg-type]
            grid_row,
            linear=linear,
            reverse=reverse,
            scale=scale,
            background=background,
        )
    if path.is_dir():
        return load_folder(path, linear=linear, reverse=reverse, scale=scale, background=background)
    if path.suffix.lower() in (".npy", ".npz"):
        return load_array(path, linear=linear, reverse=reverse, scale=scale)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        raise LightFieldError(f"{path}: a single image is one view; pass `grid` ROWSxCOLS if it is a grid of views")
    raise LightFieldError(f"{path}: expected a folder of views, a grid image or a .npy/.npz file")


# --------------------------------------------------------------------------- resampling


def _kernel(name: str):
    def cubic(x):  # Keys, a = -0.5 (Matlab's imresize "bicubic")
        ax = np.abs(x)
        return np.where(
            ax <= 1, 1.5 * ax**3 - 2.5 * ax**2 + 1, np.where(ax < 2, -0.5 * ax**3 + 2.5 * ax**2 - 4 * ax + 2, 0.0)
        )

    def linear(x):
        return np.clip(1 - np.abs(x), 0.0, None)

    def box(x):
        return ((x >= -0.5) & (x < 0.5)).astype(np.float64)

    def lanczos3(x):
        return np.where(np.abs(x) < 3, np.sinc(x) * np.sinc(x / 3), 0.0)

    kernels = {"cubic": (cubic, 2.0), "linear": (linear, 1.0), "box": (box, 0.5), "lanczos3": (lanczos3, 3.0)}
    if name not in kernels:
        raise ParameterError(f"resampling `filter`: expected one of {', '.join(kernels)}, got {name!r}")
    return kernels[name]


RESAMPLING_FILTERS = names(ResamplingFilter)


def resampling_matrix(old: int, new: int, filter: str = "cubic") -> scipy.sparse.csr_matrix:
    """(new, old) sparse matrix resampling one axis, pixel-area aligned, antialiased when shrinking.

    Follows Matlab's ``imresize``: output sample ``i`` sits at input coordinate
    ``(i + 0.5) * old / new - 0.5``; when shrinking the kernel is widened by ``old / new``; beyond the
    edges the signal is mirrored with the edge sample repeated (Matlab's ``[1:N, N:-1:1]`` index
    extension, NumPy's ``pad(mode="symmetric")``); each row sums to one.
    """
    kernel, support = _kernel(filter)
    scale = new / old
    widen = 1.0 / scale if scale < 1 else 1.0
    centre = (np.arange(new) + 0.5) / scale - 0.5
    half = support * widen
    first = np.floor(centre - half).astype(np.int64)
    taps = int(np.ceil(2 * half)) + 2
    idx = first[:, None] + np.arange(taps)[None, :]
    wts = kernel((centre[:, None] - idx) / widen)
    period = 2 * old  # mirror: index ... 1 0 | 0 1 ... N-1 | N-1 N-2 ...
    folded = np.mod(idx, period)
    idx = np.where(folded < old, folded, period - 1 - folded)
    wts = wts / wts.sum(axis=1, keepdims=True)
    m = scipy.sparse.csr_matrix((wts.ravel(), (np.repeat(np.arange(new), taps), idx.ravel())), shape=(new, old))
    m.sum_duplicates()
    return m


def resample_axis(a: np.ndarray, axis: int, new: int, filter: str = "cubic") -> np.ndarray:
    """Resample ``a`` along ``axis`` to ``new`` samples; the identity (same array) when unchanged."""
    old = a.shape[axis]
    if new == old:
        return a
    m = resampling_matrix(old, new, filter)
    moved = np.moveaxis(a, axis, 0)
    out = m @ moved.reshape(old, -1)
    return np.moveaxis(np.asarray(out).reshape((new,) + moved.shape[1:]), 0, axis)


def to_display_grid(
    lightfield: LightField, angular_samples: int, rows: int, columns: int, filter: str = "cubic"
) -> np.ndarray:
    """Resample a light field once to the print's sampling.

    Returns
    -------
    (U, rows, columns, C) float64
        Bit-for-bit the input views when the sampling already matches.
    """
    for name, value in (("angular samples", angular_samples), ("rows", rows), ("columns", columns)):
        if int(value) < 1:
            raise ParameterError(f"{name}: expected >= 1, got {value}")
    grid = lightfield.views
    grid = resample_axis(grid, 0, int(angular_samples), filter)
    grid = resample_axis(grid, 1, int(rows), filter)
    grid = resample_axis(grid, 2, int(columns), filter)
    return np.ascontiguousarray(grid, dtype=np.float64)


def print_size(
    lightfield: LightField,
    pixel_pitch_mm: float,
    scanline_height_mm: float,
    width_mm: float | None = None,
    height_mm: float | None = None,
) -> tuple[int, int]:
    """Columns and rows of the print.

    By default one print column per input column; a missing height keeps the views' aspect ratio.
    Returns (columns, rows) = (round(width / pitch), round(height / scanline height)), each >= 1.
    """
    for name, v in (("`width_mm`", width_mm), ("`height_mm`", height_mm)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{name}: expected a positive size in mm, got {v}")
    if width_mm is None:
        width_mm = (
            lightfield.width * pixel_pitch_mm if height_mm is None else height_mm * lightfield.width / lightfield.height
        )
    if height_mm is None:
        height_mm = width_mm * lightfield.height / lightfield.width
    columns = max(1, int(round(width_mm / pixel_pitch_mm)))
    rows = max(1, int(round(height_mm / scanline_height_mm)))
    return columns, rows


# --------------------------------------------------------------------------- the lazy reader (streaming solves)


@dataclass
class LazyViews:
    """A folder of views (or a .npy) read a range of rows at a time. Shape (V, H, W, C)."""

    files: list[Path]
    height: int
    width: int
    channels: int
    integer: bool
    linear: bool = False
    reverse: bool = False
    npy_dtype: str | None = None  # set for a .npy source (mapped afresh for each block, never pickled)
    views: int = 0
    scale: float | None = None  # floating-point light divided by this (--scale)
    background: tuple[float, ...] | None = None  # alpha composited over this (--background)

    @property
    def num_views(self) -> int:
        """Number of views."""
        return self.views if self.npy_dtype is not None else len(self.files)

    @property
    def encoding(self) -> str:
        """'srgb' for integer images (encoded values), 'linear' for float ones."""
        return "linear" if (self.linear or not self.integer) else "srgb"

    def read_rows(self, y0: int, y1: int) -> np.ndarray:
        """(V, y1-y0, W, C) float64 rows of every view, validated."""
        if self.npy_dtype is not None:
            # map the file afresh for every block: pages of earlier blocks are unmapped again, so the
            # resident set stays at one block however large the file
            arr = np.load(self.files[0], mmap_mode="r", allow_pickle=False)
            block = np.asarray(arr[:, y0:y1], dtype=np.float64)
            del arr
            if block.ndim == 3:
                block = block[..., None]
            block = block / INT_SCALE.get(np.dtype(self.npy_dtype), 1.0) if self.integer else block
            block = scaled_values(block, self.integer, self.scale, str(self.files[0]))
            validate_values(block, f"{self.files[0]} rows {y0}..{y1 - 1}", floating=not self.integer)
        else:
            views = []
            for f in self.files:
                px, _ = read_image(f, rows=(y0, y1), background=self.background)
                px = scaled_values(px, self.integer, self.scale, str(f))
                validate_values(px, f"{f} rows {y0}..{y1 - 1}", floating=not self.integer)
                views.append(px)
            block = np.stack(views)
        if self.linear and self.integer:
            block = srgb_to_linear(block)
        return block[::-1] if self.reverse else block


def open_lazy(
    source: str | Path,
    *,
    linear: bool = False,
    reverse: bool = False,
    scale: float | None = None,
    background: str | tuple[float, ...] | None = None,
) -> LazyViews:
    """Open a folder of views or a .npy file without reading its pixels (``scale``, ``background``: as
    :func:`lenticad.lightfield.load_lightfield` reads them)."""
    from dataclasses import replace

    scale, background = check_scale(scale), parse_background(background)
    lazy = _open_lazy(source, linear, reverse)
    if lazy.integer and scale is not None:
        scaled_values(np.zeros(0), True, scale, str(source))  # refused: one message for every reader
    if background is not None and lazy.npy_dtype is not None:
        raise LightFieldError(f"{source}: an array has no alpha to composite over `background`")
    return replace(lazy, scale=scale, background=background)


def _open_lazy(source: str | Path, linear: bool, reverse: bool) -> LazyViews:
    path = Path(source)
    if path.is_dir():
        import OpenImageIO as oiio

        files = view_files(path)
        if len(files) < 2:
            raise LightFieldError(
                f"{path}: {len(files)} view image(s); a light field needs at least 2 "
                f"(files ending in {', '.join(sorted(IMAGE_SUFFIXES))})"
            )
        shapes, kinds = set(), set()
        for f in files:
            with c_stderr_silenced():
                inp = oiio.ImageInput.open(str(f))
            if inp is None:
                raise LightFieldError(f"{f}: cannot read image ({one_line(oiio.geterror()) or 'unknown format'})")
            spec = inp.spec()
            inp.close()
            ch = spec.nchannels - (1 if spec.nchannels in (2, 4) or spec.alpha_channel >= 0 else 0)
            check_channels(ch, str(f), stored=spec.nchannels)
            shapes.add((spec.height, spec.width, ch))
            kinds.add(spec.format.basetype in (oiio.UINT8, oiio.UINT16, oiio.UINT32, oiio.INT8, oiio.INT16, oiio.INT32))
            if len(shapes) > 1:
                raise LightFieldError(f"{f}: view size or channels differ from {files[0].name}")
        if len(kinds) > 1:
            raise LightFieldError(f"{path}: mixes integer and floating-point images; expected one kind")
        h, w, c = shapes.pop()
        return LazyViews(files, h, w, c, kinds.pop(), linear, reverse)
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, mmap_mode="r", allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise LightFieldError(f"{path}: not a readable NumPy file ({exc})") from None
        if arr.ndim not in (3, 4) or arr.shape[0] < 2:
            raise LightFieldError(f"{path}: array shaped {arr.shape}; expected (views >= 2, height, width[, channels])")
        c = arr.shape[3] if arr.ndim == 4 else 1
        check_array_dtype(arr.dtype, str(path))  # the same checks as the in-memory path (lightfield.load_array)
        check_channels(c, str(path))
        return LazyViews(
            [path],
            arr.shape[1],
            arr.shape[2],
            c,
            arr.dtype in INT_SCALE,
            linear,
            reverse,
            npy_dtype=str(arr.dtype),
            views=int(arr.shape[0]),
        )
    raise LightFieldError(f"{path}: streaming reads a folder of views or a .npy file")
