"""Streaming solves: the same layout as in memory, byte for byte, in bounded blocks, and resumable."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import SAMPLES

from lenticad import load_lightfield, load_profile, optimize, streaming
from lenticad.streaming import open_lazy, optimize_streaming


@pytest.mark.parametrize("window,height_mm", [(0, None), (1, None), (2, 40.0)])
def test_streaming_equals_in_memory(tmp_path, window, height_mm):
    profile = load_profile()
    lf = load_lightfield(SAMPLES / "layered_planes")
    ref, _ = optimize(lf, profile, window=window, height_mm=height_mm, width_mm=60.0, progress=False)
    got = optimize_streaming(
        SAMPLES / "layered_planes",
        profile,
        tmp_path / "work",
        window=window,
        height_mm=height_mm,
        width_mm=60.0,
        block_rows=5,
    )
    np.testing.assert_array_equal(got.widths, ref.widths)
    np.testing.assert_array_equal(got.row_offsets, ref.row_offsets)
    assert got.pixels.tobytes() == ref.pixels.tobytes()
    assert got.row_error.tobytes() == ref.row_error.tobytes()
    assert got.regular_error == ref.regular_error
    assert len(list((tmp_path / "work" / "blocks").glob("*.npz"))) == -(-ref.rows // 5)


def test_lazy_rows_match_eager_loading():
    lazy = open_lazy(SAMPLES / "wall_and_discs")
    eager = load_lightfield(SAMPLES / "wall_and_discs")
    np.testing.assert_array_equal(lazy.read_rows(10, 17), eager.views[:, 10:17])
    assert (lazy.num_views, lazy.height, lazy.width, lazy.channels) == eager.views.shape


def test_resume_writes_only_the_missing_blocks(tmp_path, monkeypatch):
    profile = load_profile()
    work = tmp_path / "work"
    calls = []
    real = streaming._block_task

    def failing(job):
        if len(calls) == 3:
            raise KeyboardInterrupt  # the user stops the run
        calls.append(job.r0)
        return real(job)

    monkeypatch.setattr(streaming, "_block_task", failing)
    with pytest.raises(KeyboardInterrupt):
        optimize_streaming(SAMPLES / "wall_and_discs", profile, work, block_rows=4)
    assert len(list((work / "blocks").glob("*.npz"))) == 3
    assert len(json.loads((work / "progress.json").read_text())["blocks_done"]) == 3
    resumed = []
    monkeypatch.setattr(streaming, "_block_task", lambda job: (resumed.append(job.r0), real(job))[1])
    layout = optimize_streaming(SAMPLES / "wall_and_discs", profile, work, block_rows=4)
    assert not set(resumed) & set(calls) and len(resumed) + 3 == -(-layout.rows // 4)
    ref, _ = optimize(load_lightfield(SAMPLES / "wall_and_discs"), profile, progress=False)
    assert layout.pixels.tobytes() == ref.pixels.tobytes()
    with pytest.warns(UserWarning, match="solving again"):  # other options: never mixed in, solved again
        other = optimize_streaming(SAMPLES / "wall_and_discs", profile, work, block_rows=8)
    assert other.pixels.tobytes() == ref.pixels.tobytes()


def test_cli_streaming(tmp_path, capsys):
    from lenticad.cli import main
    from lenticad.layout import load_layout

    out = tmp_path / "solve"
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(out), "--block-rows", "8"]) == 0
    assert (tmp_path / "solve.blocks" / "progress.json").is_file()
    ref, _ = optimize(load_lightfield(SAMPLES / "wall_and_discs"), load_profile(), progress=False)
    assert load_layout(out / "layout.json").pixels.tobytes() == ref.pixels.tobytes()
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(tmp_path / "x"), "--block-rows", "0"]) == 2


def test_streaming_a_memory_mapped_npy(tmp_path):
    lf = load_lightfield(SAMPLES / "wall_and_discs")
    np.save(tmp_path / "lf.npy", np.rint(lf.views * 255).astype(np.uint8))
    profile = load_profile()
    ref, _ = optimize(load_lightfield(tmp_path / "lf.npy"), profile, progress=False)
    got = optimize_streaming(tmp_path / "lf.npy", profile, tmp_path / "work", block_rows=7)
    assert got.pixels.tobytes() == ref.pixels.tobytes()
    import pickle

    assert len(pickle.dumps(open_lazy(tmp_path / "lf.npy"))) < 10_000  # tasks carry the path, never the pixels


def test_a_memory_budget_chooses_the_block_size(tmp_path, capsys):
    """--memory-gb picks the largest block that fits; wider prints get shorter blocks; the layout
    is the same as in memory; a budget too small for one scanline is refused by name."""
    from lenticad.cli import main

    profile = load_profile()
    views = open_lazy(SAMPLES / "wall_and_discs")
    U = min(max(profile.candidate_widths_px), views.num_views)
    narrow = streaming.block_rows_for(0.32, views, 100, 100, U, 13)
    wide = streaming.block_rows_for(0.32, views, 100, 400, U, 13)
    assert 1 <= wide < narrow
    per_row = streaming.block_bytes_per_row(views, 100, 100, U, 13)
    assert (
        streaming.PROCESS_BASE_BYTES + narrow * per_row
        <= 0.32e9
        < streaming.PROCESS_BASE_BYTES + (narrow + 1) * per_row
    )
    with pytest.raises(Exception, match="`memory_gb` 0.3: one scanline"):
        streaming.block_rows_for(0.3, views, 100, 100, U, 13)
    with pytest.raises(Exception, match="give one of them"):
        optimize_streaming(SAMPLES / "wall_and_discs", profile, tmp_path / "w", block_rows=4, memory_gb=1.0)
    out = tmp_path / "solve"
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(out), "--memory-gb", "0.302"]) == 0
    mem = json.loads((tmp_path / "solve.blocks" / "peak_memory.json").read_text())
    assert mem["block_rows"] >= 1 and mem["estimated_block_process_gb"] <= 0.302
    assert "blocks of" in capsys.readouterr().err
    from lenticad.layout import load_layout

    ref, _ = optimize(load_lightfield(SAMPLES / "wall_and_discs"), profile, progress=False)
    assert load_layout(out / "layout.json").pixels.tobytes() == ref.pixels.tobytes()
    assert main(["optimize", str(SAMPLES / "wall_and_discs"), "-o", str(tmp_path / "x"), "--memory-gb", "-1"]) == 2


def test_changed_views_are_solved_again_not_mixed_with_old_blocks(tmp_path, capsys):
    """`optimize --block-rows`, change the views, rerun: a warning, and the layout of the new views."""
    import shutil
    import time as _time

    from lenticad.cli import main
    from lenticad.layout import load_layout

    views = tmp_path / "views"
    shutil.copytree(SAMPLES / "layered_planes", views)
    args = ["optimize", str(views), "--block-rows", "8", "--width-mm", "30", "--error-model", "pinhole"]
    assert main([*args, "-o", str(tmp_path / "o")]) == 0
    first = load_layout(tmp_path / "o")
    _time.sleep(0.01)
    src = sorted(views.glob("*.png"))
    shutil.copy(src[0], src[-1])  # the last view replaced: other content
    capsys.readouterr()
    assert main([*args, "-o", str(tmp_path / "o")]) == 0
    assert "solved from other views" in capsys.readouterr().err
    again = load_layout(tmp_path / "o")
    assert main([*args, "-o", str(tmp_path / "fresh"), "--work", str(tmp_path / "fresh.blocks")]) == 0
    fresh = load_layout(tmp_path / "fresh")
    assert np.array_equal(again.pixels, fresh.pixels) and not np.array_equal(again.pixels, first.pixels)


def test_the_assembly_holds_the_layout_once_and_the_budget_covers_it(tmp_path, capsys):
    """The assembled arrays are allocated once (traced numpy memory under 1.3 x the layout, where
    concatenating per-block copies needs 2 x); a budget the blocks fit but the assembled layout
    does not is refused up front by name; peak_memory.json reports the process tree."""
    import tracemalloc

    from lenticad.cli import main

    profile = load_profile()
    work = tmp_path / "w"
    ref = optimize_streaming(
        SAMPLES / "wall_and_discs", profile, work, block_rows=16, width_mm=600, error_model="pinhole"
    )
    settings = json.loads((work / "progress.json").read_text())["settings"]
    mem = json.loads((work / "peak_memory.json").read_text())
    assert mem["process_tree_peak_rss_mb"] > 50 and mem["estimated_main_process_gb"] > 0.3
    layout_bytes = ref.pixels.nbytes + ref.widths.nbytes + 3 * ref.rows * 8
    tracemalloc.start()
    got = streaming.assemble(work, settings, profile, ref.values, ref.sampling.channels)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert got.pixels.tobytes() == ref.pixels.tobytes() and np.array_equal(got.widths, ref.widths)
    assert layout_bytes > 4e6 and peak < 1.3 * layout_bytes + 0.5e6, (peak, layout_bytes)

    np.save(tmp_path / "tall.npy", np.random.default_rng(0).random((2, 100, 200, 3)).astype(np.float32))
    argv = [
        "optimize",
        str(tmp_path / "tall.npy"),
        "-o",
        str(tmp_path / "o"),
        "--width-mm",
        "100",
        "--height-mm",
        "1000",
    ]
    code = main([*argv, "--memory-gb", "0.301", "--error-model", "pinhole"])
    err = capsys.readouterr().err
    assert code == 2 and "the assembled layout of 200 x 400 pixels needs about 0.30 GB" in err, err
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.blocks").exists()
