"""STEP files written by OCCT's translators (``--step-writer occt`` and the assembly), their bytes made
reproducible (fixed time stamp, session counters dropped, occurrences renumbered), and gzip compression."""

from __future__ import annotations

import os
from pathlib import Path

from ..output import published
from .geometry import BLACK, CLEAR
from .threemf import COLOURS

STEP_TIMESTAMP = "2000-01-01T00:00:00"  # fixed, so exports are byte-for-byte reproducible


def compress_step(path: Path) -> Path:
    """Gzip ``path`` (a written ``.step``) into ``.stpZ`` beside it (FreeCAD's compressed STEP) and
    remove the ``.step``. The gzip header carries no name or time: the same STEP gives the same bytes."""
    import gzip
    import shutil as _shutil

    target = path.with_suffix(".stpZ")
    with published(target, target.with_name(f".{target.name}.tmp")) as tmp:
        with open(path, "rb") as src, open(tmp, "wb") as raw:
            with gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=6, mtime=0) as gz:
                _shutil.copyfileobj(src, gz, 1 << 22)
    path.unlink()
    return target


def write_step_plain(path: Path, solids, *, pcurves: bool) -> None:
    """One material's solids as a STEP file with OCCT's plain writer (no XDE document: faster)."""
    from build123d import Compound
    from OCP.Interface import Interface_Static
    from OCP.Message import Message, Message_Gravity
    from OCP.STEPControl import STEPControl_StepModelType, STEPControl_Writer

    for printer in Message.DefaultMessenger_s().Printers():  # OCCT's translation statistics stay off stdout
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.TCollection import TCollection_HAsciiString

    writer = STEPControl_Writer()
    Interface_Static.SetIVal_s("write.surfacecurve.mode", int(pcurves))
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    # one product holding every solid (not a sub-assembly per solid, which OCCT would name after a
    # per-process counter), named after the file
    Interface_Static.SetIVal_s("write.step.assembly", 0)
    Interface_Static.SetCVal_s("write.step.product.name", path.stem)
    writer.Transfer(Compound(solids).wrapped, STEPControl_StepModelType.STEPControl_AsIs)
    header = APIHeaderSection_MakeHeader(writer.Model())
    header.SetName(TCollection_HAsciiString(path.stem))
    header.SetTimeStamp(TCollection_HAsciiString(STEP_TIMESTAMP))  # the same inputs give the same bytes
    with published(path, path.with_suffix(".tmp.step")) as tmp:
        if int(writer.Write(str(tmp))) != 1:  # IFSelect_RetDone
            raise OSError(f"cannot write {path}")
        _drop_session_counter(tmp, path.stem)


def _drop_session_counter(path: Path, stem: str) -> None:
    """OCCT appends a per-process translation counter to the product name ('stem 3'); remove it so
    the same solids give the same bytes in any process. Only the file's head is rewritten."""
    import re
    import shutil as _shutil

    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
        pattern = re.compile(
            rb"PRODUCT\('" + re.escape(stem.encode()) + rb" \d+','" + re.escape(stem.encode()) + rb" \d+'"
        )
        fixed = pattern.sub(b"PRODUCT('" + stem.encode() + b"','" + stem.encode() + b"'", head, count=1)
        if fixed == head:
            return
        out = path.with_suffix(".fix")
        try:
            with open(out, "wb") as dst:
                dst.write(fixed)
                _shutil.copyfileobj(fh, dst, 1 << 22)
        except BaseException:
            out.unlink(missing_ok=True)
            raise
    os.replace(out, path)


def _init_step_controllers() -> None:
    """Initialise OCCT's STEP controllers before any writer exists. build123d initialises them only
    after creating its writer, so the first assembly a process writes would carry its colours in a
    different structure from every later one (same model, other bytes)."""
    from OCP.IGESControl import IGESControl_Controller
    from OCP.STEPCAFControl import STEPCAFControl_Controller
    from OCP.STEPControl import STEPControl_Controller

    STEPCAFControl_Controller.Init_s()
    STEPControl_Controller.Init_s()
    IGESControl_Controller.Init_s()


def _renumber_occurrences(src: Path, dst: Path) -> None:
    """Copy a STEP file, numbering its NEXT_ASSEMBLY_USAGE_OCCURRENCE ids 1, 2, ... in file order.

    OCCT takes those ids from a counter that lives as long as the process, so the same assembly
    written by another process (or after other assemblies) would differ in them, and in where
    OCCT wrapped those records' lines (a longer id moves the break). Each such record is written
    back on one line. Streamed in chunks cut after whole records, so memory stays small.
    """
    import re

    pattern = re.compile(rb"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('\d+'([^;]*);", re.DOTALL)
    count = 0

    def number(match) -> bytes:
        nonlocal count
        count += 1
        rest = re.sub(rb"\r?\n[ \t]*", b"", match.group(1))
        return b"NEXT_ASSEMBLY_USAGE_OCCURRENCE('%d'" % count + rest + b";"

    with open(src, "rb") as fin, open(dst, "wb") as fout:
        rest = b""
        while True:
            chunk = fin.read(1 << 22)
            if not chunk:
                fout.write(pattern.sub(number, rest))
                break
            chunk = rest + chunk
            cut = chunk.rfind(b";\n") + 2
            if cut == 1:  # no record ends in this chunk yet
                rest = chunk
                continue
            fout.write(pattern.sub(number, chunk[:cut]))
            rest = chunk[cut:]


def write_step_assembly(
    path: Path, solids: dict, names: dict, stem: str, *, pcurves: bool, colours: bool = False
) -> None:
    """Both materials as named parts of one assembly STEP (build123d's XDE writer).

    Without ``colours`` the bytes depend only on the solids: not on the process, nor on what it
    wrote before. With them, OCCT writes the colour styles in the order of a hash map keyed by
    memory addresses, so the same model comes out in a different entity order from run to run
    (same content, other bytes); the per-material files and the 3MF carry the materials anyway.
    """
    from build123d import Color, Compound, export_step

    _init_step_controllers()
    parts = [Compound(solids[m], label=names[m], color=Color(*COLOURS[m]) if colours else None) for m in (CLEAR, BLACK)]
    raw = path.with_suffix(".raw.step")
    try:
        with published(path, path.with_suffix(".tmp.step")) as tmp:
            export_step(Compound(children=parts, label=stem), str(raw), write_pcurves=pcurves, timestamp=STEP_TIMESTAMP)
            _renumber_occurrences(raw, tmp)
    finally:
        raw.unlink(missing_ok=True)
