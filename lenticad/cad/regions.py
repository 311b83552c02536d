"""Filled 2-D regions from contours, across manifold3d releases.

The scanline profiles give each cross-section as loops with the non-zero winding rule (CCW outer loops, CW
holes, overlaps filled). manifold3d 3.x reads that rule from ``CrossSection(loops, FillRule.NonZero)``;
4.0 removed ``FillRule`` and reads it from the named constructor ``CrossSection.non_zero(loops)``. This is
the one place that knows which.
"""

from __future__ import annotations

import numpy as np


def nonzero_section(loops: list[np.ndarray]):
    """The ``manifold3d.CrossSection`` filled where the winding number of ``loops`` ((N, 2) arrays) is not 0."""
    import manifold3d as m3d

    named = getattr(m3d.CrossSection, "non_zero", None)  # manifold3d >= 4.0
    if named is not None:
        return named(loops)
    return m3d.CrossSection(loops, m3d.FillRule.NonZero)  # manifold3d 3.x
