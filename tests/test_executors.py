"""The local process pool retries the tasks of a worker that died, as dask.distributed does."""

from __future__ import annotations

import pytest
from helpers import always_die, die_once

from lenticad.executors import ProcessPool, WorkerError


def test_a_killed_worker_is_replaced_and_its_tasks_rerun(tmp_path):
    jobs = [(i, str(tmp_path / "marker") if i == 3 else None) for i in range(6)]
    with pytest.warns(UserWarning, match="worker process died"):
        results = sorted(ProcessPool(2)(die_once, jobs))
    assert results == [i * i for i in range(6)]  # every task's result exactly once
    assert (tmp_path / "marker").read_text() == "died once"


def test_workers_that_keep_dying_give_one_clear_error():
    with pytest.warns(UserWarning), pytest.raises(WorkerError, match="died 3 times"):
        list(ProcessPool(2, retries=2)(always_die, [1, 2]))
