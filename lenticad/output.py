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
import errno
import os
import shutil
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from .exceptions import LenticadError, OutputError, ParameterError
from .interrupts import raise_if_interrupted

#: A staging folder older than this, left by a killed run, is removed by the next run into the same place
#: (sooner when its owner file names a process of this machine that no longer runs).
STALE_STAGING_S = 6 * 3600
#: Written into each staging folder (never published): the process and machine that own it.
OWNER_FILE = ".lenticad-staging.json"


#: A write error with less free space than this on the output's device is reported as a full disk.
LOW_SPACE_BYTES = 16 * 2**20


def _free_bytes(path: Path) -> int | None:
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return None


def _raise_if_disk_full(exc: BaseException, out_dir: Path, free: int | None, outcome: str) -> None:
    if isinstance(exc, LenticadError) or free is None or free >= LOW_SPACE_BYTES:
        return
    raise OutputError(
        f"output folder {out_dir}: no space left on the device ({free / 1e6:.1f} MB free) while writing; {outcome}"
    ) from None


@contextlib.contextmanager
def disk_full_reported(out_dir: Path) -> Iterator[None]:
    """For writes straight into ``out_dir`` (``export --resume``): a write error on a full disk becomes
    one :class:`OutputError` line (the finished files stay, for the next ``--resume``)."""
    try:
        yield
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            raise OutputError(
                f"output folder {out_dir}: no space left on the device ({exc.filename or out_dir})"
            ) from None
        raise
    except Exception as exc:
        _raise_if_disk_full(exc, out_dir, _free_bytes(out_dir), "free some space and rerun with `resume=True`")
        raise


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


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically and durably, with the umask's file mode (:func:`published`)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    with published(path, Path(tmp)) as t:
        t.write_bytes(data)


@contextlib.contextmanager
def published(path: Path, tmp: Path | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` for a library to write into; on success fsync it, give it
    the umask's mode, rename it to ``path`` and fsync the folder; on any failure remove it.

    ``tmp`` names the temporary (e.g. to keep an extension a writer picks its format by)."""
    path = Path(path)
    tmp = Path(tmp) if tmp is not None else path.with_name(f".{path.name}.tmp")
    try:
        yield tmp
        raise_if_interrupted()
        _fsync_file(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def check_name(name: str, option: str = "`name`") -> str:
    """``name`` as a file-name stem inside the output folder, or :class:`ParameterError`."""
    bad = not name or name in (".", "..") or any(c in name for c in ("/", "\\", "\0")) or name.startswith(".")
    if bad or os.sep in name or (os.altsep and os.altsep in name):
        raise ParameterError(
            f"{option}: expected a plain file name stem (no path separators, not hidden), got {name!r}"
        )
    return name


def check_output_folder(out_dir: Path, source: Path | None = None, command: str | None = None) -> Path:
    """Refuse, before any work, an output folder the command cannot write or must not write into: a file, under
    a file, not writable, or (``source``: the input light field) a folder of views itself or a folder inside it,
    where the outputs would mix with the views. With ``command``, takes the folder's lock for the rest of the
    command (:func:`lenticad.run_record.lock_output_folder`). Returns the absolute folder."""
    out_dir = Path(os.path.abspath(out_dir))
    _check_target(out_dir)
    if source is not None:
        src = Path(os.path.abspath(source))
        if src.is_dir() and (out_dir == src or src in out_dir.parents):  # a folder of views: not among them
            where = (
                "is the input light field's folder of views"
                if out_dir == src
                else f"lies inside the input folder {src}"
            )
            raise OutputError(f"output folder {out_dir}: {where}; give another folder with -o")
        if not src.is_dir() and (out_dir == src or src in out_dir.parents):
            raise OutputError(f"output folder {out_dir}: is the input file; give another folder with -o")
    if command is not None:  # held until the command ends: a second command into this folder refuses at once
        from .run_record import lock_output_folder

        lock_output_folder(out_dir, command)
    return out_dir


def _check_target(out_dir: Path) -> None:
    for parent in [out_dir, *out_dir.parents]:
        if parent.exists() and not parent.is_dir():
            what = "is a file" if parent == out_dir else f"lies under {parent}, which is a file"
            raise OutputError(f"output folder {out_dir}: {what}; give a folder with -o")
        if parent.exists():
            break
    if out_dir.is_dir() and not os.access(out_dir, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {out_dir}: not writable")


def _owner_gone(folder: Path) -> bool:
    """Whether the staging folder's owner file names a process of this machine that has ended."""
    import json
    import socket

    try:
        owner = json.loads((folder / OWNER_FILE).read_text(encoding="utf-8"))
        pid, host = int(owner["pid"]), str(owner["host"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if host != socket.gethostname() or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # alive, someone else's
        return False
    return False


def _write_owner(folder: Path) -> None:
    import json
    import socket

    (folder / OWNER_FILE).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}), encoding="utf-8")


def remove_stale_staging(out_dir: Path, older_than_s: float = STALE_STAGING_S) -> list[Path]:
    """Remove staging folders of ``out_dir`` left by killed runs (hidden ``.<name>.*.tmp`` siblings):
    at once when their owner process (this machine) has ended, else once older than ``older_than_s``."""
    removed = []
    now = time.time()
    for p in out_dir.parent.glob(f".{out_dir.name}.*.tmp"):
        try:
            if p.is_dir() and not p.is_symlink() and (_owner_gone(p) or now - p.stat().st_mtime > older_than_s):
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
        except OSError:  # pragma: no cover - raced with another process
            continue
    return removed


@contextlib.contextmanager
def staged_output(out_dir: Path, command: str | None = None, inputs: Sequence[Path] = ()) -> Iterator[Path]:
    """Yield a temporary folder; on success move its contents into ``out_dir``, else delete it.

    Refuses (:class:`OutputError`, before any work) an ``out_dir`` that is a file, lies under a file,
    or is not writable; holds the folder's lock (:func:`lenticad.run_record.lock_output_folder`) while it
    publishes; never follows a symlink inside ``out_dir`` (a planted link is replaced, not written
    through); fsyncs what it moved in. With ``command``, the folder's ``run.json`` records what it wrote
    (and ``inputs``' sha256) and the files of the kinds it replaces that it did not write again are removed
    (:mod:`lenticad.run_record`). The publish is all or nothing: on a failure while moving files in, every
    file already moved is taken out and every old file put back, so the folder is as it was.
    """
    from .run_record import lock_output_folder, release_output_folder

    out_dir = Path(os.path.abspath(out_dir))
    _check_target(out_dir)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_staging(out_dir)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
        _write_owner(tmp)
    except PermissionError:
        raise OutputError(f"output folder {out_dir}: cannot create it or write beside it (permission denied)") from None
    took_lock = False
    try:
        took_lock = lock_output_folder(out_dir, command or "lenticad")
        yield tmp
        raise_if_interrupted()  # Ctrl-C that a library callback swallowed still publishes nothing
        _publish(tmp, out_dir, command, inputs)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError) and exc.errno is not None:
            raise OutputError(f"output folder {out_dir}: {exc.strerror} ({exc.filename or out_dir})") from None
        raise
    except Exception as exc:
        # a library's own write error (Lib3MF: "Writing to a stream was not possible") on a full disk
        free = _free_bytes(tmp)
        shutil.rmtree(tmp, ignore_errors=True)
        _raise_if_disk_full(exc, out_dir, free, "nothing was written")
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if took_lock:
            release_output_folder(out_dir)


def _publish(tmp: Path, out_dir: Path, command: str | None, inputs: Sequence[Path]) -> None:
    """Move the staged files of ``tmp`` into ``out_dir``, all or nothing (see :func:`staged_output`)."""
    import json

    from .run_record import RUN_RECORD, read_record, stale_files, updated_record

    staged = [p for p in sorted(tmp.rglob("*")) if p != tmp / OWNER_FILE]
    files = [p.relative_to(tmp).as_posix() for p in staged if p.is_file() and not p.is_symlink()]
    record = read_record(out_dir) if command is not None else None
    stale = stale_files(record, command, files) if record is not None else []
    if record is not None:
        (tmp / RUN_RECORD).write_text(
            json.dumps(updated_record(record, command, files, inputs), indent=1) + "\n", encoding="utf-8"
        )
        files.append(RUN_RECORD)
    for p in staged:  # a folder where a file goes, or a file where a folder goes: refused before anything moves
        target = out_dir / p.relative_to(tmp)
        if p.is_dir() and target.exists() and not target.is_symlink() and not target.is_dir():
            raise OutputError(f"output folder {out_dir}: {target.name} is in the way (a file where a folder goes)")
        if p.is_file() and target.is_dir() and not target.is_symlink():
            raise OutputError(f"output folder {out_dir}: {target.name} is a folder where a file goes")
    backup = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".old.tmp", dir=out_dir.parent))
    moved_away: list[str] = []  # old files (replaced or stale), now in backup
    placed: list[str] = []
    made_dirs: list[Path] = []
    try:
        if not out_dir.exists():
            out_dir.mkdir()
            made_dirs.append(out_dir)
        for rel in [*stale, *files]:
            target = out_dir / rel
            if (target.exists() or target.is_symlink()) and not (target.is_dir() and not target.is_symlink()):
                keep = backup / rel
                keep.parent.mkdir(parents=True, exist_ok=True)
                os.replace(target, keep)  # a planted link is moved away too: never written through
                moved_away.append(rel)
        for rel in files:
            item, target = tmp / rel, out_dir / rel
            for parent in reversed(target.relative_to(out_dir).parents[:-1]):
                d = out_dir / parent
                if not d.exists():
                    d.mkdir()
                    made_dirs.append(d)
            _fsync_file(item)  # its bytes on disk before its name: a power cut leaves old or new
            os.replace(item, target)
            placed.append(rel)
        for folder in {out_dir, *((out_dir / rel).parent for rel in files)}:
            fsync_dir(folder)
        for rel in stale:  # folders left empty by stale files (an old views/ or print/)
            for parent in (out_dir / rel).parents:
                if parent == out_dir or not parent.is_dir() or any(parent.iterdir()):
                    break
                parent.rmdir()
    except BaseException:
        for rel in reversed(placed):
            (out_dir / rel).unlink(missing_ok=True)
        for rel in moved_away:
            target = out_dir / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(backup / rel, target)
        for d in reversed(made_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
    finally:
        shutil.rmtree(backup, ignore_errors=True)
