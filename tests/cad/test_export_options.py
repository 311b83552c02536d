"""ExportOptions and ExportRun: validated where made, naming the field; recorded as the manifest and resume record."""

from __future__ import annotations

import pickle
from dataclasses import replace

import pytest

from lenticad.cad.options import ExportOptions, ExportRun, split_export_keywords
from lenticad.cad.tasks import PartTask
from lenticad.exceptions import ParameterError


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"tolerance_mm": 0.0}, "`tolerance_mm`"),
        ({"tolerance_mm": float("nan")}, "`tolerance_mm`"),
        ({"tolerance_mm": "fine"}, "`tolerance_mm`"),
        ({"name": "a/b"}, "name"),
        ({"step_writer": "freecad"}, "`step_writer`"),
        ({"black_lift": 1.5}, "`black_lift`"),
        ({"black_lift": float("nan")}, "`black_lift`"),
    ],
)
def test_a_bad_option_is_refused_where_it_is_made_naming_its_field(fields, named):
    with pytest.raises(ParameterError, match=named):
        ExportOptions(**fields)


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_a_bad_job_count_is_refused(jobs):
    with pytest.raises(ParameterError, match="`jobs`"):
        ExportRun(jobs=jobs)


def test_pcurves_write_with_occt_and_the_record_says_so():
    options = ExportOptions(pcurves=True)
    assert options.step_writer == "lenticad" and options.writer == "occt"
    assert options.record()["step_writer"] == "occt"
    assert replace(options, pcurves=False).writer == "lenticad"  # no hidden state left behind


def test_the_record_holds_every_option_a_file_depends_on_and_black_lift_only_when_used():
    record = ExportOptions().record()
    assert set(record) == {
        "name",
        "tolerance_mm",
        "pcurves",
        "step",
        "step_compress",
        "step_writer",
        "assembly",
        "assembly_colours",
        "model",
        "image_surface",
        "gray",
        "max_black_mm",
        "tiling",
        "rotation",
    }
    assert ExportOptions(black_lift=0.5).record()["black_lift"] == 0.5


def test_options_are_values_hashable_and_equal_by_field():
    assert ExportOptions(tolerance_mm=0.002) == ExportOptions(tolerance_mm=0.002)
    assert hash(ExportOptions(tolerance_mm=0.002)) == hash(ExportOptions(tolerance_mm=0.002))
    assert ExportOptions(tolerance_mm=0.002) != ExportOptions()
    assert ExportRun(tiles=[3, 1]).tiles == frozenset({1, 3})


def test_keywords_apply_to_the_objects_and_an_unknown_one_is_refused():
    base = ExportOptions(gray="luminance")
    options, run = split_export_keywords(base, None, {"tolerance_mm": 0.002, "jobs": 2})
    assert options == ExportOptions(gray="luminance", tolerance_mm=0.002) and run == ExportRun(jobs=2)
    assert split_export_keywords(base, None, {})[0] is base
    with pytest.raises(ParameterError, match="unknown option.*tolerance"):
        split_export_keywords(None, None, {"tolerance": 0.002})


def test_a_task_pickles_with_its_options_for_the_worker_processes(tmp_path):
    from helpers import make_layout

    from lenticad.cad.export import prepare
    from lenticad.cad.tasks import plan_tasks
    from lenticad.profiles import load_profile

    options = ExportOptions(gray="luminance", step_writer="occt")
    fab = prepare(make_layout([[5, 5]] * 4, seed=1), load_profile(), options)
    tasks = plan_tasks(fab, tmp_path, {"clear": "c", "black": "b"}, options, "f" * 64)
    assert [t.part for t in tasks] == ["mesh", "step"] * len(fab.strips)
    assert [t.index for t in tasks] == list(range(len(tasks)))
    back = pickle.loads(pickle.dumps(tasks[1]))
    assert isinstance(back, PartTask) and back.options == options and back.stem == "print_t00"


def test_prepare_takes_only_what_is_built():
    # prepare builds the geometry: a run keyword (jobs, tiles ...) means nothing there and is refused, not dropped
    from helpers import make_layout

    from lenticad.cad.export import prepare
    from lenticad.profiles import load_profile

    with pytest.raises(ParameterError, match="unknown option.*jobs"):
        prepare(make_layout([[5, 5]] * 2, seed=1), load_profile(), gray="luminance", jobs=2)
