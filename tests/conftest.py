"""Shared fixtures. Tests that read ../shared skip with a message when it is absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
SHARED_LIGHTFIELDS = ROOT.parent / "shared" / "lightfields"


def shared_lightfields() -> list[Path]:
    if not SHARED_LIGHTFIELDS.is_dir():
        return []
    return sorted(p for p in SHARED_LIGHTFIELDS.iterdir() if p.is_dir())


def sample_folders() -> list[Path]:
    return sorted(p for p in SAMPLES.iterdir() if p.is_dir() and any(p.glob("*.png")))


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED_LIGHTFIELDS.is_dir():
        pytest.skip(f"../shared/lightfields not found at {SHARED_LIGHTFIELDS}: real-data tests need the project's shared folder")
    return SHARED_LIGHTFIELDS


def write_image(path: Path, pixels: np.ndarray, fmt: str) -> None:
    """Write ``pixels`` (H, W, C) with OpenImageIO as ``fmt`` (uint8, uint16, half, float)."""
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    assert out is not None, oiio.geterror()
    assert out.open(str(path), oiio.ImageSpec(w, h, c, fmt))
    assert out.write_image(np.ascontiguousarray(pixels))
    out.close()
