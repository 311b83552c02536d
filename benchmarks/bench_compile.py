"""What a cold start compiles: every numba kernel the quick start's solve, scoring and export compile, with its time.

    python benchmarks/bench_compile.py          # an empty numba cache (a temporary NUMBA_CACHE_DIR), this tree

Each part runs in its own process with an empty numba cache, as on a fresh machine: the optics solve's kernels (the
quick start's problem: 15 angular samples, 192 columns, the shipped profile's 13 widths, synthetic transfer
matrices of the same types), the pinhole scoring (``solver.warmup.warm_up_scoring``) and the export's meshing
(``cad.warmup.warm_up_meshing``). numba's compile events (``numba.core.event``) give each kernel's time; "self" is
its time less that of the kernels compiled inside it (numba compiles a callee while typing its caller). Written to
the bench_compile section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _results import machine_line, update_section  # noqa: E402

PARTS = {
    "optics solve": (
        "import numpy as np\n"
        "from lenticad.profiles import load_profile\n"
        "from lenticad.solver.warmup import warm_up, synthetic_transfer\n"
        "w = tuple(load_profile().candidate_widths_px)\n"
        "g = np.random.default_rng(0).random((15, 1, 192, 3))\n"
        "warm_up(g, w, weight=None, window=0, error_model='optics', transfer=synthetic_transfer(w, 15))\n"
    ),
    "pinhole scoring": (
        "from lenticad.profiles import load_profile\n"
        "from lenticad.solver.warmup import warm_up_scoring\n"
        "warm_up_scoring(load_profile())\n"
    ),
    "export meshing": (
        "from lenticad.profiles import load_profile\n"
        "from lenticad.cad.warmup import warm_up_meshing\n"
        "warm_up_meshing(load_profile())\n"
    ),
}

RECORDER = """
import json, sys, time
from numba.core import event
recording = event.install_recorder("numba:compile")  # kept: collecting it would uninstall the recorder
recorder = recording.__enter__()
t0 = time.perf_counter()
exec(compile(sys.argv[1], "<part>", "exec"))
wall = time.perf_counter() - t0
stack, rows = [], {}
for ts, ev in recorder.buffer:
    d = ev.data["dispatcher"]
    name = d.py_func.__module__ + "." + d.py_func.__qualname__
    if ev.is_start:
        stack.append([ts, 0.0])
    else:
        start, inner = stack.pop()
        dt = ts - start
        if stack:
            stack[-1][1] += dt
        row = rows.setdefault(name, [0.0, 0.0, 0])
        row[0] += dt
        row[1] += dt - inner
        row[2] += 1
print(json.dumps({"wall": wall, "rows": rows}))
"""


def run_part(code: str) -> dict:
    """Run ``code`` in a fresh process with an empty numba cache; its wall time and per-kernel compile times."""
    with tempfile.TemporaryDirectory(prefix="lenticad-compile-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        done = subprocess.run(
            [sys.executable, "-c", RECORDER, code], capture_output=True, text=True, env=env, cwd=HERE.parent
        )
    if done.returncode != 0:
        raise SystemExit(done.stderr[-2000:])
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    machine = machine_line().split(" Cache state:")[0]  # its cache state is this tree's; here every part starts empty
    state = "Cache state: an empty numba cache for each part (a temporary NUMBA_CACHE_DIR); this tree's sources."
    lines = ["## Kernel compile times (`benchmarks/bench_compile.py`)", "", f"{machine} {state}", ""]
    lines += [
        "Each part in its own process with an empty numba cache. Per kernel: compile time including the kernels "
        "compiled inside it, and its own share (self); lenticad's kernels and numba's own helpers that cost 0.3 s or "
        "more.",
        "",
    ]
    t_all = time.perf_counter()
    for part, code in PARTS.items():
        res = run_part(code)
        rows = sorted(res["rows"].items(), key=lambda kv: -kv[1][1])
        lines += [f"### {part}: {res['wall']:.1f} s wall", "", "| kernel | compiled (s) | self (s) | signatures |"]
        lines += ["|---|---:|---:|---:|"]
        for name, (incl, own, count) in rows:
            if name.startswith("lenticad.") or own >= 0.3:
                lines.append(f"| `{name}` | {incl:.2f} | {own:.2f} | {count} |")
        lines.append("")
    lines.append(
        f"Rerun: `python benchmarks/bench_compile.py` (measured {time.strftime('%Y-%m-%d')}, "
        f"{time.perf_counter() - t_all:.0f} s)."
    )
    text = "\n".join(lines)
    print(text)
    update_section("bench_compile", text)


if __name__ == "__main__":
    main()
