"""The same tasks on dask.distributed: identical layouts and files, also when a worker dies mid-run."""

from __future__ import annotations

import os
import sys
from functools import partial
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'lenticad[dask]')")

import cloudpickle  # noqa: E402  (comes with distributed)
from helpers import SAMPLES, make_layout  # noqa: E402

from lenticad.executors import DaskCluster  # noqa: E402
from lenticad.profiles import load_profile  # noqa: E402
from lenticad.streaming import optimize_streaming  # noqa: E402

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import the test module


def die_once(marker: str, func, job):
    """Kill the worker running the first task (a hard crash, mid-task); later runs proceed."""
    if not Path(marker).exists():
        Path(marker).touch()
        os._exit(1)
    return func(job)


@pytest.fixture(scope="module")
def cluster():
    with DaskCluster("local", workers=2) as c:
        yield c


@pytest.mark.slow
@pytest.mark.smoke
def test_streaming_on_a_cluster_matches_local(tmp_path, cluster):
    profile = load_profile()
    local = optimize_streaming(SAMPLES / "wall_and_discs", profile, tmp_path / "local", block_rows=4, window=1)
    dask = optimize_streaming(
        SAMPLES / "wall_and_discs", profile, tmp_path / "dask", block_rows=4, window=1, map_blocks=cluster
    )
    assert dask.pixels.tobytes() == local.pixels.tobytes() and (dask.widths == local.widths).all()
    for a, b in zip(
        sorted((tmp_path / "local" / "blocks").glob("*.npz")), sorted((tmp_path / "dask" / "blocks").glob("*.npz"))
    ):
        assert a.read_bytes() != b"" and a.name == b.name


def test_a_dying_worker_still_gives_identical_output(tmp_path, cluster):
    profile = load_profile()
    local = optimize_streaming(SAMPLES / "layered_planes", profile, tmp_path / "local", block_rows=3)
    marker = str(tmp_path / "died")

    def flaky(func, jobs):
        return cluster(partial(die_once, marker, func), jobs)

    dask = optimize_streaming(SAMPLES / "layered_planes", profile, tmp_path / "dask", block_rows=3, map_blocks=flaky)
    assert Path(marker).exists()  # a worker really died
    assert dask.pixels.tobytes() == local.pixels.tobytes() and dask.row_error.tobytes() == local.row_error.tobytes()


def test_export_on_a_cluster_writes_the_same_files(tmp_path, cluster):
    from lenticad.cad.export import export_print

    layout = make_layout([[1, 2, 5, 2], [5, 5]], seed=4)
    profile = load_profile()
    a = export_print(layout, profile, tmp_path / "local", jobs=1, gray="luminance", assembly=True)
    b = export_print(layout, profile, tmp_path / "dask", gray="luminance", map_tasks=cluster, assembly=True)
    # every file byte for byte, the assembly STEP included
    files_a = {(s["index"], k): v["sha256"] for s in a["strips"] for k, v in s["files"].items()}
    files_b = {(s["index"], k): v["sha256"] for s in b["strips"] for k, v in s["files"].items()}
    assert files_a == files_b and any(k == "step_assembly" for _, k in files_a)
    for sa, sb in zip(a["strips"], b["strips"]):
        for mat in ("clear", "black"):
            assert sa["materials"][mat]["step_volume_mm3"] == sb["materials"][mat]["step_volume_mm3"]


def die_midway_once(marker: str, func, job):
    """Kill the worker of the first export task after it has left half-written files behind."""
    if not Path(marker).exists():
        Path(marker).touch()
        out = Path(job.out_dir)
        (out / "print_t00.3mf").write_bytes(b"half a file")
        (out / "print_t00_clear.tmp.step").write_bytes(b"ISO-10303-21;\nHEADER;")
        os._exit(1)
    return func(job)


def test_export_survives_a_dying_worker(tmp_path, cluster):
    from lenticad.cad.export import export_print

    layout = make_layout([[1, 2, 5, 2], [5, 5]], seed=4)
    profile = load_profile()
    a = export_print(layout, profile, tmp_path / "local", jobs=1, gray="luminance")
    marker = str(tmp_path / "died")

    def flaky(func, jobs):
        return cluster(partial(die_midway_once, marker, func), jobs)

    b = export_print(layout, profile, tmp_path / "dask", gray="luminance", map_tasks=flaky)
    assert Path(marker).exists()  # a worker really died, mid-export
    files_a = {(s["index"], k): v["sha256"] for s in a["strips"] for k, v in s["files"].items()}
    files_b = {(s["index"], k): v["sha256"] for s in b["strips"] for k, v in s["files"].items()}
    assert files_a == files_b
    for s in b["strips"]:
        for f in s["files"].values():
            import hashlib

            assert hashlib.sha256((tmp_path / "dask" / f["path"]).read_bytes()).hexdigest() == f["sha256"]
    assert not list((tmp_path / "dask").glob("*.tmp*"))  # the dead attempt's leftovers were replaced
