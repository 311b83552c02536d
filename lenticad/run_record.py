"""One run, one folder: the lock on an output folder and the record of what each command wrote into it.

* :func:`lock_output_folder` takes an exclusive lock on ``-o`` for the whole command (a hidden ``.<name>.lock`` file
  beside the folder, removed again at the end; ``flock``: released by the kernel when the process ends, so a killed
  run never leaves it held, only its empty file).
  A second command into the same folder refuses at once, in one line naming the holder.
* ``run.json`` in the folder lists every file lenticad wrote there, each with its kind (``layout``, ``simulation``,
  ``summary``, ``print``, ``calibration``, ``lenses``), and per command what it was run with (arguments, version,
  the inputs' sha256). Publishing a command's files removes the files of the kinds it replaces that it did not
  write again: a rerun with fewer views leaves no old view, ``run --no-export`` no old print, and a new layout
  (``optimize``, ``run``) removes everything made from the old one. Files lenticad did not write are never touched.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from .exceptions import FolderInUseError

RUN_RECORD = "run.json"
RECORD_SCHEMA = "lenticad.run"

#: The kinds of file each command's publish replaces (``None``: every kind: a new layout makes the rest stale).
REPLACES: dict[str, frozenset[str] | None] = {
    "run": None,
    "optimize": None,
    "simulate": frozenset({"simulation"}),
    "export": frozenset({"print"}),
    "calibrate": frozenset({"calibration"}),
    "lenses": frozenset({"lenses"}),
}

#: Inputs larger than this in all are recorded by size and modification time instead of their sha256.
MAX_HASHED_BYTES = 2**30

#: The command line recorded in ``run.json`` (set by the CLI's ``main``; ``sys.argv`` otherwise).
ARGV: list[str] | None = None
#: Wait for a held output folder instead of refusing (the CLI's ``--wait``).
WAIT = False


def file_kind(command: str, rel: str) -> str:
    """The kind of output file ``rel`` (a POSIX path inside the folder) that ``command`` wrote."""
    if command in ("run", "optimize"):
        if rel.startswith("print/"):
            return "print"
        if rel in ("layout.json", "layout.npz"):
            return "layout"
        if rel == "summary.png":
            return "summary"
        return "simulation"
    return {"simulate": "simulation", "export": "print", "calibrate": "calibration"}.get(command, command)


# --------------------------------------------------------------------------- lock

_HELD: dict[Path, int] = {}  # output folder -> the lock file's descriptor, held by this process


def _lock_path(out_dir: Path) -> Path:
    return out_dir.parent / f".{out_dir.name}.lock"


def lock_output_folder(out_dir: Path, command: str = "lenticad") -> bool:
    """Hold the output folder's lock until :func:`release_output_folder` (or the process ends); True when this call
    took it, False when this process already held it. Raises :class:`FolderInUseError` naming the other holder."""
    out_dir = Path(os.path.abspath(out_dir))
    if out_dir in _HELD:
        return False
    try:
        import fcntl
    except ImportError:  # no flock (Windows): no lock, as before
        return False
    path = _lock_path(out_dir)
    for _ in range(100):  # a lock file unlinked by its releasing holder between our open and our flock: again
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            return False  # an unwritable parent is reported by the output checks, with its own message
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                holder = json.loads(os.read(fd, 4096).decode("utf-8") or "{}")
            except (OSError, ValueError):
                holder = {}
            if WAIT:  # until the holder ends (its lock goes with its process), then as if it had never been there
                sys.stderr.write(
                    f"lenticad: waiting for the output folder {out_dir}: in use by lenticad "
                    f"{holder.get('command', '?')} (pid {holder.get('pid', '?')})\n"
                )
                sys.stderr.flush()
                fcntl.flock(fd, fcntl.LOCK_EX)
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
                continue
            os.close(fd)
            who = f"lenticad {holder.get('command', '?')} (pid {holder.get('pid', '?')} on {holder.get('host', '?')}"
            since = holder.get("since")
            who += f", since {time.strftime('%H:%M:%S', time.localtime(since))})" if since else ")"
            raise FolderInUseError(
                f"output folder {out_dir}: in use by {who}; wait for it to finish or give another folder with -o"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except OSError:
            same = False
        if same:
            break
        os.close(fd)
    else:  # pragma: no cover - a hundred holders in a row
        return False
    info = {"pid": os.getpid(), "host": socket.gethostname(), "command": command, "since": time.time()}
    os.ftruncate(fd, 0)
    os.write(fd, json.dumps(info).encode("utf-8"))
    _HELD[out_dir] = fd
    return True


def release_output_folder(out_dir: Path | None = None) -> None:
    """Release the lock on ``out_dir`` (every lock this process holds when None)."""
    folders = list(_HELD) if out_dir is None else [Path(os.path.abspath(out_dir))]
    for folder in folders:
        fd = _HELD.pop(folder, None)
        if fd is not None:
            # unlinked while still held, so nothing is left beside the folder; a process that opened it meanwhile
            # finds, once it holds it, that the name is gone and takes a fresh file (lock_output_folder)
            try:
                os.unlink(_lock_path(folder))
            except OSError:
                pass
            os.close(fd)  # closing the descriptor releases the flock


# --------------------------------------------------------------------------- record


def read_record(out_dir: Path) -> dict:
    """The folder's ``run.json``; a folder lenticad wrote before ``run.json`` existed is read by its files
    (:func:`legacy_record`); an empty record when there is neither or the record is not lenticad's."""
    try:
        rec = json.loads((Path(out_dir) / RUN_RECORD).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return legacy_record(Path(out_dir))
    except (OSError, ValueError):
        return {"schema": RECORD_SCHEMA, "files": {}, "commands": {}}
    if not isinstance(rec, dict) or rec.get("schema") != RECORD_SCHEMA or not isinstance(rec.get("files"), dict):
        return {"schema": RECORD_SCHEMA, "files": {}, "commands": {}}
    rec.setdefault("commands", {})
    return rec


#: The files ``run``, ``optimize`` and ``simulate`` wrote at the top of a folder before ``run.json`` existed, and the
#: folders of their ``view_NNN.png``; an export's files are the ones its ``manifest.json`` lists.
LEGACY_FILES = (
    "layout.json",
    "layout.npz",
    "psnr.json",
    "psnr.png",
    "epi_input_vs_output.png",
    "epi_output.png",
    "summary.png",
    "report.md",
    "scene.json",
    "scene_epi.png",
    "scene_psnr.png",
    "parallax.gif",
)
LEGACY_FOLDERS = ("views", "scene_views")


def _manifest_listed(folder: Path) -> list[str]:
    """The files a lenticad ``manifest.json`` in ``folder`` lists (itself included), or none."""
    from .summary import manifest_files

    try:
        m = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(m, dict) or m.get("schema") != "lenticad.manifest":
        return []
    return [n for n in manifest_files(m) if (folder / n).is_file()]


def legacy_record(out_dir: Path) -> dict:
    """The record of a folder lenticad wrote before ``run.json`` existed, read from its files: when its
    ``layout.json`` is lenticad's, the files of :data:`LEGACY_FILES` and :data:`LEGACY_FOLDERS` present and the
    print its ``print/manifest.json`` lists; when the folder is an export's (a lenticad ``manifest.json``), the files
    that manifest lists. A rerun into it then removes its stale files as in any recorded folder; a shop's own files
    are never among them. Empty for any other folder."""
    files: dict[str, dict] = {}
    try:
        layout = json.loads((out_dir / "layout.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        layout = None
    if isinstance(layout, dict) and layout.get("schema") == "lenticad.layout":
        rels = [n for n in LEGACY_FILES if (out_dir / n).is_file()]
        for folder in LEGACY_FOLDERS:  # lenticad's views: view_NNN.png, nothing else in them
            rels += sorted(f"{folder}/{p.name}" for p in (out_dir / folder).glob("view_*.png") if p.is_file())
        rels += [f"print/{n}" for n in _manifest_listed(out_dir / "print")]
        files = {rel: {"kind": file_kind("run", rel), "command": "before run.json"} for rel in rels}
    else:
        files = {rel: {"kind": "print", "command": "before run.json"} for rel in _manifest_listed(out_dir)}
    return {"schema": RECORD_SCHEMA, "files": dict(sorted(files.items())), "commands": {}}


def stale_files(record: dict, command: str, written: Iterable[str]) -> list[str]:
    """The recorded files that publishing ``command``'s ``written`` files makes stale (POSIX paths, sorted)."""
    replaces = REPLACES.get(command, frozenset({command}))
    written = set(written)
    out = []
    for rel, meta in record["files"].items():
        kind = meta.get("kind") if isinstance(meta, dict) else None
        if rel not in written and (replaces is None or kind in replaces):
            out.append(rel)
    return sorted(out)


def _inputs_digest(inputs: Iterable[Path]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    files: list[Path] = []
    for p in inputs:
        p = Path(p)
        if p.is_dir():
            files += sorted(f for f in p.rglob("*") if f.is_file())
        elif p.is_file():
            files.append(p)
    total = sum(f.stat().st_size for f in files)
    for f in files:
        st = f.stat()
        entry: dict = {"bytes": st.st_size}
        if total <= MAX_HASHED_BYTES:
            h = hashlib.sha256()
            with open(f, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 20), b""):
                    h.update(chunk)
            entry["sha256"] = h.hexdigest()
        else:
            entry["mtime"] = st.st_mtime
        out[str(f.resolve())] = entry
    return out


def updated_record(record: dict, command: str, written: Iterable[str], inputs: Iterable[Path]) -> dict:
    """``record`` after ``command`` published ``written`` (its stale files gone, its own files and run added)."""
    from . import __version__

    written = sorted(set(written))
    stale = set(stale_files(record, command, written))
    files = {rel: meta for rel, meta in record["files"].items() if rel not in stale}
    for rel in written:
        files[rel] = {"kind": file_kind(command, rel), "command": command}
    replaces = REPLACES.get(command, frozenset({command}))
    commands = {} if replaces is None else dict(record.get("commands", {}))
    commands[command] = {
        "argv": list(sys.argv[1:] if ARGV is None else ARGV),
        "version": __version__,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "inputs": _inputs_digest(inputs),
    }
    return {"schema": RECORD_SCHEMA, "files": dict(sorted(files.items())), "commands": commands}


def record_in_place(out_dir: Path, command: str, written: Iterable[str], inputs: Iterable[Path] = ()) -> list[str]:
    """``run.json`` of ``out_dir`` after ``command`` wrote ``written`` (POSIX paths) straight into the folder, as
    ``export --resume`` does (it keeps finished strips between tries instead of staging them): the command and its
    files recorded, the files of the kinds it replaces that it did not write again removed (lenticad's own, as
    recorded), the record replaced atomically. Returns the removed files."""
    out_dir = Path(out_dir)
    record = read_record(out_dir)
    written = sorted(set(written))
    stale = stale_files(record, command, written)
    for rel in stale:
        (out_dir / rel).unlink(missing_ok=True)
    text = json.dumps(updated_record(record, command, written, inputs), indent=1) + "\n"
    tmp = out_dir / f".{RUN_RECORD}.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out_dir / RUN_RECORD)
    return stale
