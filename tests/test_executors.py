"""The local process pool retries the tasks of a worker that died, as dask.distributed does.

The scenarios kill worker processes on purpose, so each runs in a child Python of its own: whatever
happens to it cannot take the test session down with it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent

SCENARIO = """
import json, sys, warnings
sys.path.insert(0, {tests!r})
from helpers import always_die, die_once
from lenticad.executors import ProcessPool, WorkerError
out = {{}}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    jobs = [(i, {marker!r} if i == 3 else None) for i in range(6)]
    out["results"] = sorted(ProcessPool(2)(die_once, jobs))
    out["warnings_1"] = [str(w.message) for w in caught]
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    try:
        list(ProcessPool(2, retries=2)(always_die, [1, 2]))
        out["error"] = None
    except WorkerError as exc:
        out["error"] = str(exc)
    out["warnings_2"] = [str(w.message) for w in caught]
print(json.dumps(out))
"""


def test_dead_workers_are_replaced_their_tasks_rerun_and_a_hopeless_case_is_one_error(tmp_path):
    marker = tmp_path / "marker"
    code = SCENARIO.format(tests=str(TESTS), marker=str(marker))
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, encoding="utf-8", errors="replace", timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["results"] == [i * i for i in range(6)]  # every task's result exactly once
    assert marker.read_text() == "died once"
    assert any("worker process died" in w for w in out["warnings_1"])
    assert out["error"] is not None and "died 3 times" in out["error"]
    assert len(out["warnings_2"]) == 2  # retries 1 and 2 of 2, then the error


def test_shared_cores_give_each_worker_its_own_share():
    """ProcessPool(share_cores=True) pins each worker to a disjoint share of the cores, together all of them."""
    import os

    import pytest
    from helpers import worker_cores

    from lenticad.executors import ProcessPool

    if not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two cores and CPU affinity (Linux)")
    seen = dict(ProcessPool(2, share_cores=True)(worker_cores, range(4)))
    assert len(seen) == 2
    a, b = (set(c) for c in seen.values())
    assert a and b and not a & b and a | b == set(os.sched_getaffinity(0))
    plain = dict(ProcessPool(2)(worker_cores, range(4)))
    assert all(set(c) == set(os.sched_getaffinity(0)) for c in plain.values())


def test_a_script_on_stdin_gets_one_line_on_why_workers_cannot_start(tmp_path):
    """Spawned workers re-import the main module; read from stdin it is no file. The pool says so up front
    (it used to report 'a worker process died 4 times (killed, or out of memory?)')."""
    script = (
        f"import sys; sys.path.insert(0, {str(TESTS)!r})\n"
        "from helpers import die_once\n"
        "from lenticad.executors import ProcessPool, WorkerError\n"
        "try:\n"
        "    list(ProcessPool(2)(die_once, [(1, None), (2, None)]))\n"
        "except WorkerError as exc:\n"
        "    print('ERROR', exc)\n"
    )
    done = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "ERROR worker processes cannot start" in done.stdout
    assert "'<stdin>' is no file" in done.stdout and "`jobs=1`" in done.stdout
    assert "out of memory" not in done.stdout


def test_exit_codes_name_the_cause():
    import signal

    from lenticad.executors import death_cause

    term = -signal.SIGTERM  # what the pool sends the survivors: not the cause
    assert "out-of-memory killer" in death_cause([-signal.SIGKILL, term])
    assert "exited with code 1" in death_cause([1, term])
    assert "SIGSEGV" in death_cause([-signal.SIGSEGV])
    assert "out of memory" not in death_cause([1]) and "killer" not in death_cause([1])


def test_workers_that_cannot_import_their_task_are_named(tmp_path):
    """A worker that dies on its way to the task (here: the task's module vanished) is named by its exit code."""
    (tmp_path / "vanishing.py").write_text("def square(x):\n    return x * x\n")
    code = (
        "import sys, os, json\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "import vanishing\n"
        f"os.remove({str(tmp_path / 'vanishing.py')!r})\n"
        "from lenticad.executors import ProcessPool, WorkerError\n"
        "try:\n"
        "    list(ProcessPool(2, retries=1)(vanishing.square, [1, 2, 3]))\n"
        "    print(json.dumps(None))\n"
        "except WorkerError as exc:\n"
        "    print(json.dumps(str(exc)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    message = json.loads(done.stdout.strip().splitlines()[-1])
    assert message is not None
    assert "exited with code" in message and "out of memory" not in message
