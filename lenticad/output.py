"""The one owner of output files: staging, atomic and durable publishing, modes, names.

* :func:`staged_output` stages a command's files in a hidden sibling folder of ``-o`` and moves
  them in only when the command succeeded; on any failure (an error, Ctrl-C) the staging folder
  is removed, and a stale one left by a killed run is removed the next time.
* :func:`atomic_write_bytes` writes a file under a temporary name, flushes and fsyncs it, gives it
  the mode the umask allows (as ``open`` would), renames it into place and fsyncs the folder, so a
  power cut leaves the old file or the new one, never an empty one.
* :func:`check_name` refuses file-name stems that would leave ``-o`` (path separators, ``..``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from .exceptions import LenticadError, ParameterError

#: A staging folder older than this, left by a killed run, is removed by the next run into the same place.
STALE_STAGING_S = 6 * 3600


class OutputError(LenticadError):
    """The output folder cannot be written (it is a file, lies under a file, or is not writable)."""


def file_mode() -> int:
    """The mode ``open()`` gives a new file under the current umask (0o644 with the usual 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def fsync_dir(path: Path) -> None:
    """Make a folder's entries (renames) durable."""
    try:
        fd = os.open(str(path), os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically and durably, with the umask's file mode."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def check_name(name: str, option: str = "--name") -> str:
    """``name`` as a file-name stem inside the output folder, or :class:`ParameterError`."""
    bad = not name or name in (".", "..") or any(c in name for c in ("/", "\\", "\0")) or name.startswith(".")
    if bad or os.sep in name or (os.altsep and os.altsep in name):
        raise ParameterError(
            f"{option}: expected a plain file name stem (no path separators, not hidden), got {name!r}"
        )
    return name


def _check_target(out_dir: Path) -> None:
    for parent in [out_dir, *out_dir.parents]:
        if parent.exists() and not parent.is_dir():
            what = "is a file" if parent == out_dir else f"lies under {parent}, which is a file"
            raise OutputError(f"output folder {out_dir}: {what}; give a folder with -o")
        if parent.exists():
            break
    if out_dir.is_dir() and not os.access(out_dir, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {out_dir}: not writable")


def remove_stale_staging(out_dir: Path, older_than_s: float = STALE_STAGING_S) -> list[Path]:
    """Remove staging folders of ``out_dir`` left by killed runs (hidden ``.<name>.*.tmp`` siblings)."""
    removed = []
    now = time.time()
    for p in out_dir.parent.glob(f".{out_dir.name}.*.tmp"):
        try:
            if p.is_dir() and not p.is_symlink() and now - p.stat().st_mtime > older_than_s:
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
        except OSError:  # pragma: no cover - raced with another process
            continue
    return removed


@contextlib.contextmanager
def staged_output(out_dir: Path) -> Iterator[Path]:
    """Yield a temporary folder; on success move its contents into ``out_dir``, else delete it.

    Refuses (:class:`OutputError`, before any work) an ``out_dir`` that is a file, lies under a file,
    or is not writable; never follows a symlink inside ``out_dir`` (a planted link is replaced, not
    written through); fsyncs what it moved in.
    """
    out_dir = Path(os.path.abspath(out_dir))
    _check_target(out_dir)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_staging(out_dir)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
    except PermissionError:
        raise OutputError(f"output folder {out_dir}: cannot create it or write beside it (permission denied)") from None
    try:
        yield tmp
        out_dir.mkdir(exist_ok=True)
        for item in sorted(tmp.rglob("*")):
            target = out_dir / item.relative_to(tmp)
            if target.is_symlink():  # never write through a link planted in the output folder
                target.unlink()
            if item.is_dir():
                if target.exists() and not target.is_dir():
                    raise OutputError(
                        f"output folder {out_dir}: {target.name} is in the way (a file where a folder goes)"
                    )
                target.mkdir(exist_ok=True)
            else:
                if target.is_dir():
                    raise OutputError(f"output folder {out_dir}: {target.name} is a folder where a file goes")
                target.parent.mkdir(parents=True, exist_ok=True)
                item.replace(target)
        for folder in {out_dir, *(p.parent for p in out_dir.rglob("*") if p.is_file())}:
            fsync_dir(folder)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError) and exc.errno is not None:
            raise OutputError(f"output folder {out_dir}: {exc.strerror} ({exc.filename or out_dir})") from None
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
