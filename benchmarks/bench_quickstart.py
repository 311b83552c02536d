"""The README's first run: ``lenticad run samples/wall_and_discs -o OUT``, stderr piped as a log would be.

    python benchmarks/bench_quickstart.py --fresh   # a fresh clone, empty numba and lens caches (the README's figure)
    python benchmarks/bench_quickstart.py           # this tree as it is (warm caches: the second run's time)

Measures the wall time of the command and the longest time stderr stayed silent (the README promises a line
at least every 10 s), and writes both, with every stderr line's time, to the bench_quickstart section of
benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _fresh import rerun_fresh  # noqa: E402
from _results import machine_line, update_section  # noqa: E402


def timed_run(cmd: list[str], cwd: Path) -> tuple[float, list[tuple[float, str]], int]:
    """Run ``cmd``; (wall seconds, [(seconds since start, stderr line)], exit code)."""
    lines: list[tuple[float, str]] = []
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append((time.perf_counter() - t0, line.rstrip()))

    reader = threading.Thread(target=read)
    reader.start()
    code = proc.wait()
    reader.join()
    return time.perf_counter() - t0, lines, code


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fresh", action="store_true", help="run in a fresh clone with empty caches")
    args = ap.parse_args()
    if args.fresh:
        raise SystemExit(rerun_fresh(Path(__file__), []))
    repo = HERE.parent
    out = Path(tempfile.mkdtemp(prefix="lenticad-quickstart-"))
    try:
        cmd = [sys.executable, "-m", "lenticad", "run", "samples/wall_and_discs", "-o", str(out / "wall_and_discs")]
        wall, lines, code = timed_run(cmd, repo)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    if code != 0:
        print("\n".join(text for _, text in lines), file=sys.stderr)
        raise SystemExit(f"lenticad run exited with {code}")
    stamps = [0.0] + [t for t, _ in lines] + [wall]
    silent = max(b - a for a, b in zip(stamps, stamps[1:]))
    body = "\n".join(f"    {t:6.1f} s  {text}" for t, text in lines if text.strip())
    text = "\n".join(
        [
            "## Quick start (`benchmarks/bench_quickstart.py`)",
            "",
            machine_line(),
            "",
            f"`lenticad run samples/wall_and_discs -o OUT` with stderr piped: **{wall:.1f} s** wall, the longest "
            f"silence on stderr **{silent:.1f} s**. Its stderr, with the time of each line:",
            "",
            body,
            "",
            f"Rerun: `python benchmarks/bench_quickstart.py --fresh` (measured {time.strftime('%Y-%m-%d')}).",
        ]
    )
    print(text)
    update_section("bench_quickstart", text)


if __name__ == "__main__":
    main()
