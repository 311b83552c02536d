"""numba's on-disk cache of the package's kernels, keyed on the kernel sources: never stale.

numba keys a cached kernel on its own source file only: after an edit to a kernel it calls in another
module (or a constant it reads from one), the caller loads the old machine code. Here every lenticad
kernel is cached in a folder named after one hash of the sources it can depend on (every module that
defines kernels and, transitively, every lenticad module those import), and that hash is also the
index's source stamp. An edit to any of them moves every kernel to a fresh folder, compiled anew; an
unchanged tree finds its kernels where it left them.

The folder is numba's own choice with the hash appended: ``$NUMBA_CACHE_DIR/...``, else the module's
``__pycache__``, else the user-wide cache. Import this module before any kernel is decorated (the kernel
modules import it first); functions outside the package keep numba's own locators.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
from pathlib import Path

from numba.core import caching

PACKAGE_DIR = Path(__file__).resolve().parent

#: A module holds kernels when its source mentions numba (``import numba``, ``from numba ...``).
_KERNEL_MARKERS = ("import numba", "from numba")


def _module_path(name: str) -> Path | None:
    """The file of lenticad module ``name`` ("lenticad.solver.errors"), None outside the package."""
    parts = name.split(".")
    if parts[0] != "lenticad":
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _module_level(body: list[ast.stmt]):
    """The statements that run at import, into ``if``/``try``/``with`` blocks, not into functions, classes or
    ``if TYPE_CHECKING:`` (a kernel sees only its module's globals, made by these)."""
    for node in body:
        if isinstance(node, ast.If):
            if not (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"):
                yield from _module_level(node.body)
            yield from _module_level(node.orelse)
        elif isinstance(node, ast.Try):
            for part in (node.body, node.orelse, node.finalbody, *(h.body for h in node.handlers)):
                yield from _module_level(part)
        elif isinstance(node, ast.With):
            yield from _module_level(node.body)
        else:
            yield node


def _imports(path: Path) -> set[Path]:
    """The lenticad modules whose names ``path`` imports at module level (absolute or relative imports)."""
    rel = path.relative_to(PACKAGE_DIR).with_suffix("").parts
    package = ["lenticad", *rel[:-1]]  # the package a relative import starts from (also for an __init__)
    found: set[Path] = set()
    for node in _module_level(ast.parse(path.read_text(encoding="utf-8")).body):
        targets: list[Path | None] = []
        if isinstance(node, ast.Import):
            targets = [_module_path(a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            stem = ".".join(base + ([node.module] if node.module else []))
            # ``from pkg import name``: the submodule ``name`` where there is one, else ``pkg`` itself
            targets = [_module_path(f"{stem}.{a.name}") or _module_path(stem) for a in node.names]
        found.update(t for t in targets if t is not None)
    return found


@functools.lru_cache(maxsize=1)
def kernel_sources() -> tuple[Path, ...]:
    """Every package source a kernel can depend on, sorted: the modules that use numba and, transitively,
    the lenticad modules they import (found once per process; :func:`sources_hash` follows their edits)."""
    todo = [p for p in PACKAGE_DIR.rglob("*.py") if any(m in p.read_text(encoding="utf-8") for m in _KERNEL_MARKERS)]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        todo.extend(_imports(path) - seen)
    return tuple(sorted(seen))


@functools.cache
def _hash(stamps: tuple) -> str:
    digest = hashlib.sha256()
    for path, _mtime, _size in stamps:
        digest.update(str(Path(path).relative_to(PACKAGE_DIR)).encode())
        digest.update(b"\0")
        digest.update(Path(path).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def sources_hash() -> str:
    """16 hex digits of sha256 over :func:`kernel_sources` (names and bytes); rehashed when a file changes."""
    stamps = []
    for path in kernel_sources():
        st = path.stat()
        stamps.append((str(path), st.st_mtime_ns, st.st_size))
    return _hash(tuple(stamps))


def _in_package(py_file: str) -> bool:
    try:
        Path(py_file).resolve().relative_to(PACKAGE_DIR)
    except (ValueError, OSError):
        return False
    return True


class _KeyedMixin:
    """Narrows a numba locator to the package's files and keys its folder and stamp on :func:`sources_hash`."""

    def get_cache_path(self):
        return os.path.join(super().get_cache_path(), f"lenticad-{sources_hash()}")

    def get_source_stamp(self):
        return ("lenticad-kernel-sources", sources_hash())

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _in_package(py_file):
            return None
        return super().from_function(py_func, py_file)


def _numba_class(*names: str):
    """A class of numba's caching module by its name in this numba release (newer ones dropped the underscore)."""
    for name in names:
        if hasattr(caching, name):
            return getattr(caching, name)
    raise ImportError(f"numba {caching.__name__} has none of the cache locators {names}")


_BASES = (
    _numba_class("UserProvidedCacheLocator", "_UserProvidedCacheLocator"),
    _numba_class("InTreeCacheLocator", "_InTreeCacheLocator"),
    _numba_class("UserWideCacheLocator", "_UserWideCacheLocator"),
)
LOCATORS = tuple(type(f"Keyed{base.__name__.lstrip('_')}", (_KeyedMixin, base), {}) for base in _BASES)


def install() -> None:
    """Put the keyed locators first in numba's list (once per process)."""
    classes = _numba_class("CacheImpl", "_CacheImpl")._locator_classes
    if classes[: len(LOCATORS)] != list(LOCATORS):
        classes[:0] = [c for c in LOCATORS if c not in classes]


def cache_folder(module_file: str | Path) -> Path | None:
    """Where the kernels of ``module_file`` (a package source) are cached now, as numba would pick it; None
    when no folder is writable."""

    def probe():  # a stand-in function: locators need a function object for its line number
        return None

    for cls in LOCATORS:
        locator = cls.from_function(probe, str(module_file))
        if locator is not None:
            return Path(locator.get_cache_path())
    return None


install()
