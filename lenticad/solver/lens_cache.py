"""The lens designs' cache: designs made once per :class:`~lenticad.solver.lens_types.DesignSpec` and kept on disk
(:func:`cache_dir`), the designs that ship with the package (:data:`SHIPPED_DESIGNS_DIR`), and this process's memo.

A damaged entry is simply designed again; an unwritable cache only costs time.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from .lens_types import DesignSpec, LensDesign


def cache_dir() -> Path:
    """Where designs are cached: ``$LENTICAD_CACHE_DIR``, else the user cache folder + ``lenses``.

    The user cache folder is platformdirs' ``user_cache_dir("lenticad")``: ``$XDG_CACHE_HOME/lenticad``
    or ``~/.cache/lenticad`` on Linux, ``~/Library/Caches/lenticad`` on macOS, ``%LOCALAPPDATA%`` on Windows.
    """
    if os.environ.get("LENTICAD_CACHE_DIR"):
        return Path(os.environ["LENTICAD_CACHE_DIR"])
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("lenticad", appauthor=False)) / "lenses"


def clear_cache() -> int:
    """Delete every cached design (and the crossing losses measured with them); returns how many files were
    removed."""
    folder = cache_dir()
    _MEMO.clear()
    removed = 0
    if folder.is_dir():
        for f in [*folder.glob("*.json"), *folder.glob("crossing-*.npz")]:
            f.unlink(missing_ok=True)
            removed += 1
    return removed


_MEMO: dict[str, LensDesign] = {}  # designs read or made in this process, by cache file


def cache_path(spec: DesignSpec) -> Path:
    """Where the design of ``spec`` is cached (it may not exist)."""
    return cache_dir() / f"{spec.key()}.json"


def is_cached(spec: DesignSpec) -> bool:
    """Whether the design of ``spec`` is at hand: in this process's memo, the cache or the shipped designs."""
    path = cache_path(spec)
    return str(path) in _MEMO or path.is_file() or shipped_path(spec).is_file()


#: Designs that ship with the package: the upright lenses of every shipped print profile (its default lens model
#: and image surface), made by ``python scripts/ship_lens_designs.py`` with this code and read like cached ones, so
#: a first run on a new machine does not spend its first ~17 s designing them. ``tests/solver/test_shipped_designs.py``
#: designs each again and holds the shipped one to it.
SHIPPED_DESIGNS_DIR = Path(__file__).resolve().parent.parent / "data" / "lens_designs"


def shipped_path(spec: DesignSpec) -> Path:
    """Where the package's own design of ``spec`` would be (:data:`SHIPPED_DESIGNS_DIR`; it may not exist)."""
    return SHIPPED_DESIGNS_DIR / f"{spec.key()}.json"


def shipped_specs(profile) -> list[DesignSpec]:
    """The specs whose designs ship for ``profile``: every lens width (> 1 px) of it, upright, with the
    default lens model and image surface."""
    return [
        DesignSpec(profile.fov_deg, profile.clear_refractive_index, int(w))
        for w in sorted(set(profile.candidate_widths_px))
        if w > 1
    ]


def cached_design(spec: DesignSpec) -> LensDesign | None:
    """The design of ``spec`` from this process's memo, the cache or the shipped designs; None when there is none
    (or it is damaged)."""
    path = cache_path(spec)
    design = _MEMO.get(str(path))
    for where in (path, shipped_path(spec)):
        if design is not None or not where.is_file():
            continue
        try:
            design = LensDesign.from_dict(json.loads(where.read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            design = None  # a damaged cache entry is simply redesigned
    return design


def store_design(spec: DesignSpec, design: LensDesign, *, on_disk: bool) -> None:
    """Keep ``design`` (of ``spec``) in this process's memo and, ``on_disk``, in the cache (written atomically)."""
    path = cache_path(spec)
    if on_disk:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                json.dump(design.to_dict(), fh)
            os.replace(tmp, path)
        except OSError:
            pass  # an unwritable cache only costs time
    if len(_MEMO) > 4096:
        _MEMO.clear()
    _MEMO[str(path)] = design
