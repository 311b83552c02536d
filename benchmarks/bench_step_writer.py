"""What lenticad's STEP writer and the mesh changes buy, on one 490 x 40 mm strip of the train-scale layout.

    python benchmarks/bench_step_writer.py     # updates the bench_step_writer section of benchmarks/RESULTS.md

Rows: writing each material's STEP with lenticad's writer and with OCCT's translator (its B-rep build
counted separately), the file sizes, and how long OCCT's reader (build123d ``import_step``) takes to read
the clear file back; the lower clear region cut into 32- or 64-pixel pieces; two mesh tasks at once in a
two-process pool with and without each worker pinned to its own core.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402
from bench_export import train_layout  # noqa: E402

from lenticad.cad.export import prepare  # noqa: E402
from lenticad.cad.geometry import margin_boxes  # noqa: E402
from lenticad.cad.step_occt import write_step_plain  # noqa: E402
from lenticad.profiles import load_profile  # noqa: E402


def _strip(chunk_px: int):
    profile = load_profile()
    fab = prepare(train_layout(profile, 490.0, 40.0), profile, gray="luminance")
    strip = fab.strips[0]
    g = fab.geometry.for_strip(strip)
    g = replace(g, source=replace(g.source, lower_chunk_px=chunk_px))
    return g, strip, margin_boxes(g, strip)


def _read_s(path: Path) -> float:
    from build123d import import_step

    t = time.perf_counter()
    import_step(str(path))
    return time.perf_counter() - t


def mesh_task(_job) -> float:
    """One strip's meshes (clear, black and both as one, as the export makes them), in a pool worker;
    returns its time."""
    from lenticad.cad.mesh import strip_meshes

    g, strip, boxes = _strip(32)
    t = time.perf_counter()
    strip_meshes(g, strip, boxes, 1e-3, whole=True)
    return time.perf_counter() - t


def main() -> None:
    from lenticad.cad.brep import strip_solids
    from lenticad.cad.step import write_step_direct
    from lenticad.executors import ProcessPool

    out = Path(tempfile.mkdtemp(prefix="lenticad-bench-step-"))
    lines = ["## STEP writer and meshes (`benchmarks/bench_step_writer.py`)", "", machine_line()]
    lines += ["One 490 x 40 mm strip of `bench_export.py`'s train-scale layout (14 scanlines).", ""]
    rows = []
    for chunk in (64, 32):
        g, strip, boxes = _strip(chunk)
        t, size = 0.0, 0
        for mat in ("clear", "black"):
            t0 = time.perf_counter()
            write_step_direct(out / f"direct{chunk}_{mat}.step", g, strip, boxes, mat)
            t += time.perf_counter() - t0
            size += (out / f"direct{chunk}_{mat}.step").stat().st_size
        read = _read_s(out / f"direct{chunk}_clear.step")
        label = "lenticad's writer" + (" (default, 64-pixel pieces)" if chunk == 64 else ", 32-pixel pieces")
        rows.append((label, "-", f"{t:.1f}", f"{size / 1e6:.1f}", f"{read:.1f}"))
    g, strip, boxes = _strip(32)
    t0 = time.perf_counter()
    solids = strip_solids(g, strip, boxes)
    t_brep = time.perf_counter() - t0
    t, size = 0.0, 0
    for mat in ("clear", "black"):
        t0 = time.perf_counter()
        write_step_plain(out / f"occt_{mat}.step", solids[mat], pcurves=False)
        t += time.perf_counter() - t0
        size += (out / f"occt_{mat}.step").stat().st_size
    rows.append(("OCCT's translator (--step-writer occt), 32-pixel pieces", f"{t_brep:.1f}", f"{t:.1f}",
                 f"{size / 1e6:.1f}", f"{_read_s(out / 'occt_clear.step'):.1f}"))  # fmt: skip
    lines += [
        "| STEP of both materials | B-rep build (s) | writing (s) | size (MB) | OCCT reads the clear file (s) |",
        "|---|---:|---:|---:|---:|",
    ]
    lines += [f"| {' | '.join(r)} |" for r in rows]

    # two mesh tasks at once
    pool_s = {}
    for share in (False, True):
        t0 = time.perf_counter()
        list(ProcessPool(2, share_cores=share)(mesh_task, [0, 1]))
        pool_s[share] = time.perf_counter() - t0
    lines += [
        "",
        "| meshes | time (s) |",
        "|---|---:|",
        f"| two mesh tasks at once, 2 worker processes, unpinned (wall, with their start) | {pool_s[False]:.1f} |",
        f"| the same, each worker on its own share of the cores (the export's pool) | {pool_s[True]:.1f} |",
        "",
        f"Rerun: `python benchmarks/bench_step_writer.py` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    text = "\n".join(lines)
    print(text)
    update_section("bench_step_writer", text)


if __name__ == "__main__":
    main()
