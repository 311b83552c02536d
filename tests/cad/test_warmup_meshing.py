"""cad/warmup: the meshing kernels compiled up front, after which they count as cached."""

from __future__ import annotations

from lenticad.cad.warmup import meshing_kernels_cached, warm_up_meshing


def test_after_warming_up_the_meshing_kernels_are_cached(profile):
    warm_up_meshing(profile, gray="luminance")
    assert meshing_kernels_cached() is True
