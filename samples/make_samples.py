"""Render the shipped sample light fields (paper Figure 3 style): textured layers at depths.

    python samples/make_samples.py            # rewrites samples/wall_and_discs/ and samples/layered_planes/

Each sample is one horizontal row of views, ``view_1.png`` .. ``view_N.png`` (natural order; view 1
is the leftmost camera). A layer at disparity ``d`` pixels per view moves by ``d * (v - centre)``
pixels in view ``v``: ``d = 0`` lies on the display plane, ``d > 0`` floats in front of it. Layers are
rendered at 4x resolution with whole-pixel shifts and box-filtered down, so parallax is sub-pixel
and anti-aliased. Deterministic: fixed seeds, no input files.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy import ndimage

SUPER = 4


def texture(rng: np.random.Generator, h: int, w: int, scale: float, colour_a, colour_b) -> np.ndarray:
    """(h, w, 3) smooth random texture blending two colours, in [0, 1]."""
    noise = ndimage.gaussian_filter(rng.standard_normal((h, w)), scale, mode="wrap")
    noise = (noise - noise.min()) / (np.ptp(noise) + 1e-12)
    a, b = np.asarray(colour_a, float), np.asarray(colour_b, float)
    return a[None, None] * (1 - noise[..., None]) + b[None, None] * noise[..., None]


def bricks(h: int, w: int, brick_h: int, brick_w: int) -> np.ndarray:
    """(h, w) mortar mask of a brick wall: 1 on bricks, 0 in mortar."""
    y, x = np.mgrid[0:h, 0:w]
    row = y // brick_h
    xs = x + (row % 2) * (brick_w // 2)
    mortar = (y % brick_h < SUPER) | (xs % brick_w < SUPER)
    return (~mortar).astype(float)


def disc(h: int, w: int, cy: float, cx: float, r: float) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w]
    return ((y - cy) ** 2 + (x - cx) ** 2 <= r * r).astype(float)


def render(layers, views: int, h: int, w: int, background: np.ndarray) -> np.ndarray:
    """Composite ``layers`` (list of (colour (H,W,3), alpha (H,W), disparity px/view)) back to front.

    Returns (views, h, w, 3) in [0, 1].
    """
    out = np.empty((views, h, w, 3))
    centre = (views - 1) / 2
    for v in range(views):
        img = background.copy()
        for colour, alpha, disparity in layers:
            shift = int(round(disparity * (v - centre) * SUPER))
            c = np.roll(colour, shift, axis=1)
            a = np.roll(alpha, shift, axis=1)[..., None]
            img = img * (1 - a) + c * a
        out[v] = img.reshape(h, SUPER, w, SUPER, 3).mean(axis=(1, 3))
    return np.clip(out, 0.0, 1.0)


def wall_and_discs(views: int = 15, h: int = 128, w: int = 192) -> np.ndarray:
    """A brick wall on the display plane and two discs floating in front (the paper's Figure 3)."""
    rng = np.random.default_rng(3)
    H, W = h * SUPER, w * SUPER
    wall = (
        texture(rng, H, W, 2.0, (0.55, 0.25, 0.18), (0.85, 0.55, 0.35))
        * bricks(H, W, 12 * SUPER, 24 * SUPER)[..., None]
    )
    wall += (1 - bricks(H, W, 12 * SUPER, 24 * SUPER))[..., None] * 0.8
    red = texture(rng, H, W, 12.0, (0.75, 0.05, 0.05), (0.95, 0.35, 0.25))
    green = texture(rng, H, W, 12.0, (0.2, 0.55, 0.1), (0.55, 0.85, 0.3))
    layers = [
        (green, disc(H, W, 0.62 * H, 0.68 * W, 0.2 * H), 0.9),
        (red, disc(H, W, 0.45 * H, 0.35 * W, 0.26 * H), 1.6),
    ]
    return render(layers, views, h, w, wall)


def layered_planes(views: int = 15, h: int = 128, w: int = 192) -> np.ndarray:
    """Three textured planes: behind the display plane, on it, and in front of it."""
    rng = np.random.default_rng(7)
    H, W = h * SUPER, w * SUPER
    back = texture(rng, H, W, 3.0, (0.1, 0.2, 0.5), (0.6, 0.75, 0.95))
    middle = texture(rng, H, W, 1.5, (0.9, 0.85, 0.2), (0.35, 0.3, 0.05))
    front = texture(rng, H, W, 6.0, (0.9, 0.9, 0.9), (0.2, 0.2, 0.2))
    y, x = np.mgrid[0:H, 0:W]
    band = ((x > 0.3 * W) & (x < 0.7 * W)).astype(float)
    stripe = ((y > 0.55 * H) & (y < 0.85 * H)).astype(float)
    layers = [(middle, band, 0.0), (front, stripe * ((x // (16 * SUPER)) % 2), 1.2)]
    return render([(back, np.ones((H, W)), -0.8)] + layers, views, h, w, np.zeros((H, W, 3)))


def write_views(folder: Path, views: np.ndarray) -> None:
    import OpenImageIO as oiio

    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("view_*.png"):
        old.unlink()
    for i, view in enumerate(views, start=1):
        path = folder / f"view_{i}.png"
        img = np.ascontiguousarray(np.rint(view * 255).astype(np.uint8))
        out = oiio.ImageOutput.create(str(path))
        out.open(str(path), oiio.ImageSpec(img.shape[1], img.shape[0], 3, "uint8"))
        out.write_image(img)
        out.close()


SAMPLES = {"wall_and_discs": wall_and_discs, "layered_planes": layered_planes}


def main(root: Path) -> None:
    for name, make in SAMPLES.items():
        write_views(root / name, make())
        print(f"wrote {root / name}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent)
