"""Replace one named section of benchmarks/RESULTS.md, leaving the others as they are."""

from __future__ import annotations

import os
import platform
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"
HEADER = (
    "# Benchmark results\n\nEvery number here was measured by the script named in its section, on the "
    "machine it names; rerun the script to refresh its section.\n"
)


def machine_line() -> str:
    """The machine and versions a section was measured with, and the state of the caches it started from
    (:func:`_fresh.cache_state`: every section says whether compiled kernels or lens designs were warm)."""
    import numba
    import numpy as np
    from _fresh import cache_state

    return (
        f"Machine: {platform.machine()}, {os.cpu_count()} cores ({numba.get_num_threads()} numba threads), "
        f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}. {cache_state()}"
    )


def update_section(name: str, text: str) -> None:
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{text}\n{end}"
    old = RESULTS.read_text(encoding="utf-8") if RESULTS.exists() else HEADER
    if begin in old:
        head, rest = old.split(begin, 1)
        new = head + block + rest.split(end, 1)[1]
    else:
        new = old.rstrip() + "\n\n" + block + "\n"
    RESULTS.write_text(new, encoding="utf-8")


def mean_psnr(values) -> float:
    """Mean of the per-view PSNRs (dB), the identical views (None) left out; inf when every view is identical."""
    import numpy as np

    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else float("inf")


def light_field_sources(quick: bool) -> list:
    """(name, folder) of the shipped samples, and of ../shared/lightfields when present and not ``quick``."""
    root = Path(__file__).resolve().parent.parent
    out = [(p.name, p) for p in sorted((root / "samples").iterdir()) if p.is_dir() and p.name != "scenes"]
    shared = root.parent / "shared" / "lightfields"
    if not quick and shared.is_dir():
        out += [(p.name, p) for p in sorted(shared.iterdir()) if p.is_dir()]
    return out


def bench_args(doc: str, quick: bool = True, extra=None):
    """The arguments every light-field benchmark takes: ``--no-write`` (print only) and, with ``quick``,
    ``--quick`` (the two samples); ``extra(parser)`` adds a benchmark's own."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    if quick:
        ap.add_argument("--quick", action="store_true", help="the two shipped samples only")
    ap.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    if extra is not None:
        extra(ap)
    return ap.parse_args()
