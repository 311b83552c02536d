"""Loading every accepted input, rejecting every bad one, and resampling."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import write_image

from lenticad.exceptions import LightFieldError, ParameterError
from lenticad.lightfield import (
    linear_to_srgb,
    load_lightfield,
    natural_key,
    resample_axis,
    resampling_matrix,
    srgb_to_linear,
    to_display_grid,
)


def views(V=4, H=6, W=8, C=3, seed=0):
    return np.random.default_rng(seed).random((V, H, W, C))


def test_natural_sort():
    names = ["8_10.bmp", "8_2.bmp", "8_1.bmp", "view_11.png", "view_2.png", "8_9.bmp"]
    assert sorted(names, key=natural_key) == ["8_1.bmp", "8_2.bmp", "8_9.bmp", "8_10.bmp", "view_2.png", "view_11.png"]


@pytest.mark.smoke
@pytest.mark.parametrize(
    "suffix,fmt,tol",
    [
        (".png", "uint8", 1 / 255),
        (".png", "uint16", 1 / 65535),
        (".jpg", "uint8", 0.2),
        (".tif", "uint16", 1 / 65535),
        (".tif", "float", 1e-7),
        (".bmp", "uint8", 1 / 255),
        (".exr", "half", 1e-3),
        (".exr", "float", 1e-7),
    ],
)
def test_formats_load_in_natural_order(tmp_path, suffix, fmt, tol):
    if suffix == ".jpg":  # lossy: smooth views whose brightness gives their index
        v = np.broadcast_to((np.arange(11) / 12 + 0.05)[:, None, None, None], (11, 6, 8, 3)).copy()
    else:
        v = views(V=11)
    for i in range(11):  # view_1 .. view_11 must come back in numeric order
        data = v[i]
        if fmt == "uint8":
            data = np.rint(data * 255).astype(np.uint8)
        elif fmt == "uint16":
            data = np.rint(data * 65535).astype(np.uint16)
        elif fmt == "half":
            data = data.astype(np.float16)
        else:
            data = data.astype(np.float32)
        write_image(tmp_path / f"view_{i + 1}{suffix}", data, fmt)
    (tmp_path / "notes.txt").write_text("not an image")
    (tmp_path / "depth.pfm").write_bytes(b"PF\n")  # other files are ignored
    lf = load_lightfield(tmp_path)
    assert lf.views.shape == (11, 6, 8, 3) and lf.views.dtype == np.float64
    assert lf.encoding == ("srgb" if fmt.startswith("uint") else "linear")
    if suffix == ".jpg":
        np.testing.assert_allclose(lf.views, v, atol=0.03)
    else:
        np.testing.assert_allclose(lf.views, v, atol=tol)
    rev = load_lightfield(tmp_path, reverse=True)
    np.testing.assert_array_equal(rev.views, lf.views[::-1])


def test_linear_decodes_srgb_only_for_integer_images(tmp_path):
    v = np.rint(views() * 255).astype(np.uint8)
    for i in range(4):
        write_image(tmp_path / f"{i}.png", v[i], "uint8")
    lf = load_lightfield(tmp_path, linear=True)
    assert lf.encoding == "linear"
    np.testing.assert_allclose(lf.views, srgb_to_linear(v / 255.0))
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(v / 255.0)), v / 255.0, atol=1e-12)


def test_alpha_and_gray(tmp_path):
    v = np.rint(np.random.default_rng(1).random((2, 5, 5, 4)) * 255).astype(np.uint8)
    for i in range(2):
        write_image(tmp_path / f"{i}.png", v[i], "uint8")
    assert load_lightfield(tmp_path).channels == 3
    g = tmp_path / "gray"
    g.mkdir()
    for i in range(2):
        write_image(g / f"{i}.png", v[i, :, :, :1], "uint8")
    assert load_lightfield(g).channels == 1


@pytest.mark.smoke
def test_grid_image(tmp_path):
    v = views(V=6, H=4, W=5)  # a 2x3 quilt
    quilt = np.concatenate([np.concatenate(list(v[r * 3 : r * 3 + 3]), axis=1) for r in range(2)], axis=0)
    write_image(tmp_path / "quilt.exr", quilt.astype(np.float32), "float")
    lf = load_lightfield(tmp_path / "quilt.exr", grid="2x3", grid_row=1)
    np.testing.assert_allclose(lf.views, v[3:], atol=1e-7)
    with pytest.raises(ParameterError, match="`grid_row`"):
        load_lightfield(tmp_path / "quilt.exr", grid="2x3", grid_row=2)
    with pytest.raises(LightFieldError, match="do not split"):
        load_lightfield(tmp_path / "quilt.exr", grid="3x3")
    with pytest.raises(ParameterError, match="ROWSxCOLS"):
        load_lightfield(tmp_path / "quilt.exr", grid="two by three")
    with pytest.raises(LightFieldError, match="single image is one view"):
        load_lightfield(tmp_path / "quilt.exr")


def test_numpy_files(tmp_path):
    v = views()
    np.save(tmp_path / "lf.npy", v)
    np.testing.assert_array_equal(load_lightfield(tmp_path / "lf.npy").views, v)
    np.savez(tmp_path / "lf.npz", lightfield=v, other=v)
    np.testing.assert_array_equal(load_lightfield(tmp_path / "lf.npz").views, v)
    np.save(tmp_path / "u8.npy", (v * 255).astype(np.uint8))
    assert load_lightfield(tmp_path / "u8.npy").views.max() <= 1.0
    np.savez(tmp_path / "two.npz", a=v, b=v)
    with pytest.raises(LightFieldError, match="two.npz.*one array"):
        load_lightfield(tmp_path / "two.npz")
    np.save(tmp_path / "flat.npy", v[0, 0])
    with pytest.raises(LightFieldError, match="flat.npy.*expected"):
        load_lightfield(tmp_path / "flat.npy")


@pytest.mark.parametrize("case", ["empty", "one", "sizes", "corrupt", "nan", "inf", "negative", "missing", "truncated"])
def test_bad_inputs_name_the_file(tmp_path, case):
    folder = tmp_path / "lf"
    folder.mkdir()
    v = views()
    if case != "empty":
        for i in range(1 if case == "one" else 3):
            write_image(folder / f"v{i}.exr", v[i].astype(np.float32), "float")
    expected = {"empty": "no view images", "one": "at least 2", "missing": "no such file"}
    target = folder
    if case == "sizes":
        write_image(folder / "v9.exr", np.zeros((3, 3, 3), np.float32), "float")
        expected[case] = "v9.exr.*expected 8x6"
    elif case == "corrupt":
        (folder / "v5.png").write_bytes(b"\x89PNG\r\n\x1a\nthis is not a png")
        expected[case] = "v5.png"
    elif case == "truncated":
        write_image(folder / "v7.png", np.zeros((60, 80, 3), np.uint8), "uint8")
        data = (folder / "v7.png").read_bytes()
        (folder / "v7.png").write_bytes(data[: len(data) // 2])
        expected[case] = "v7.png"
    elif case in ("nan", "inf", "negative"):
        bad = v[0].astype(np.float32)
        bad[2, 3, 1] = {"nan": np.nan, "inf": np.inf, "negative": -0.5}[case]
        write_image(folder / "v1.exr", bad, "float")
        expected[case] = "v1.exr.*" + ("negative" if case == "negative" else "NaN or infinite")
    elif case == "missing":
        target = tmp_path / "nowhere"
    with pytest.raises(LightFieldError, match=expected[case]):
        load_lightfield(target)


def test_resampling_identity_is_bit_for_bit():
    v = views(V=5, H=7, W=9)
    from lenticad.lightfield import LightField

    grid = to_display_grid(LightField(views=v), 5, 7, 9)
    assert grid.tobytes() == v.tobytes()


@pytest.mark.parametrize("filter", ["cubic", "linear", "box", "lanczos3"])
@pytest.mark.parametrize("old,new", [(10, 4), (4, 10), (25, 7), (7, 25), (13, 13)])
def test_resampling_preserves_constants_and_means(filter, old, new):
    m = resampling_matrix(old, new, filter) if old != new else None
    if m is not None:
        np.testing.assert_allclose(np.asarray(m.sum(axis=1)).ravel(), 1.0, rtol=1e-12)
    a = np.full((old, 3), 0.7)
    np.testing.assert_allclose(resample_axis(a, 0, new, filter), 0.7, rtol=1e-12)
    # enlarging: a linear ramp stays exactly linear away from the edges (cubic and linear kernels
    # reproduce degree-1 signals at integer spacing; shrinking widens them, which is only close)
    if filter in ("cubic", "linear") and new > old:
        ramp = np.arange(old, dtype=float)
        out = resample_axis(ramp, 0, new, filter)
        centre = (np.arange(new) + 0.5) * old / new - 0.5
        inner = (centre > 2 * max(1, old / new)) & (centre < old - 1 - 2 * max(1, old / new))
        np.testing.assert_allclose(out[inner], centre[inner], atol=1e-9)


def test_resampling_shape_and_unknown_filter():
    from lenticad.lightfield import LightField

    lf = LightField(views=views(V=9, H=20, W=30))
    grid = to_display_grid(lf, 5, 4, 60)
    assert grid.shape == (5, 4, 60, 3)
    with pytest.raises(ParameterError, match="filter"):
        to_display_grid(lf, 5, 4, 60, "bogus")


@pytest.mark.parametrize("old, new", [(10, 4), (7, 13), (5, 2), (3, 11)])
@pytest.mark.parametrize("filter", ["cubic", "linear", "lanczos3"])
def test_resampling_mirrors_the_edges_like_matlab_imresize(old, new, filter):
    """Independent of the sparse matrix: pad the signal symmetrically (Matlab's index extension), then
    evaluate the (widened) kernel at every output position directly."""
    from lenticad.lightfield import _kernel, resampling_matrix

    x = np.random.default_rng(old * 31 + new).random(old)
    kernel, support = _kernel(filter)
    scale = new / old
    widen = 1 / scale if scale < 1 else 1.0
    pad = int(np.ceil(support * widen)) + 2 + old
    padded = np.pad(x, pad, mode="symmetric")
    pos = np.arange(-pad, old + pad)
    out = np.empty(new)
    for i in range(new):
        c = (i + 0.5) / scale - 0.5
        w = kernel((c - pos) / widen)
        out[i] = np.sum(w * padded) / np.sum(w)
    assert np.allclose(resampling_matrix(old, new, filter) @ x, out, atol=1e-12)


def test_scale_divides_floating_point_light_and_is_refused_for_integers(tmp_path):
    from lenticad.lightfield import load_lightfield

    v8 = (views() * 255).round().astype(np.uint8)
    np.save(tmp_path / "u8.npy", v8)
    np.save(tmp_path / "f255.npy", v8.astype(np.float32))  # floats holding 0..255
    with pytest.raises(LightFieldError, match="divide by 255"):
        load_lightfield(tmp_path / "f255.npy")
    lf = load_lightfield(tmp_path / "f255.npy", scale=255)
    np.testing.assert_allclose(lf.views, load_lightfield(tmp_path / "u8.npy").views, rtol=0, atol=1e-12)
    assert lf.encoding == "linear" and lf.reading == {"scale": 255.0}
    with pytest.raises(LightFieldError, match="`scale`"):
        load_lightfield(tmp_path / "u8.npy", scale=255)
    for bad in (0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ParameterError, match="`scale`"):
            load_lightfield(tmp_path / "f255.npy", scale=bad)


def test_background_composites_alpha_in_linear_light(tmp_path):
    from lenticad.lightfield import linear_to_srgb, load_lightfield, srgb_to_linear
    from lenticad.streaming import open_lazy

    rgb = (views(V=2, H=3, W=4) * 255).round()
    alpha = np.full(rgb.shape[:3] + (1,), 128.0)
    alpha[:, 0, 0] = 255.0  # an opaque corner: its colour as stored
    import OpenImageIO as oiio

    for i in range(2):  # the colour stored as given (unassociated), not divided by alpha on the way out
        spec = oiio.ImageSpec(4, 3, 4, "uint8")
        spec.attribute("oiio:UnassociatedAlpha", 1)
        out = oiio.ImageOutput.create(str(tmp_path / f"{i}.png"))
        assert out.open(str(tmp_path / f"{i}.png"), spec)
        assert out.write_image(np.ascontiguousarray(np.concatenate([rgb[i], alpha[i]], axis=2).astype(np.uint8)))
        out.close()
    dropped = load_lightfield(tmp_path)
    np.testing.assert_allclose(dropped.views, rgb / 255, atol=1e-12)  # alpha dropped: the colour as stored
    over = load_lightfield(tmp_path, background="1,0.5,0")
    a = 128 / 255
    bg = srgb_to_linear(np.array([1.0, 0.5, 0.0]))
    want = linear_to_srgb(srgb_to_linear(rgb / 255) * a + bg * (1 - a))
    want[:, 0, 0] = rgb[:, 0, 0] / 255
    np.testing.assert_allclose(over.views, want, atol=1e-12)
    assert over.reading == {"background": [1.0, 0.5, 0.0]}
    lazy = open_lazy(tmp_path, background="1,0.5,0")  # the streaming reader reads the same values
    np.testing.assert_allclose(lazy.read_rows(0, 3), over.views, atol=0)
    gray = load_lightfield(tmp_path, background="0.25")  # one value: every channel
    np.testing.assert_allclose(
        gray.views[:, 1, 1], load_lightfield(tmp_path, background="0.25,0.25,0.25").views[:, 1, 1]
    )
    with pytest.raises(ParameterError, match="`background`"):
        load_lightfield(tmp_path, background="1,0")
    with pytest.raises(LightFieldError, match="no alpha"):
        np.save(tmp_path / "a.npy", rgb.astype(np.uint8))
        open_lazy(tmp_path / "a.npy", background="1")
