"""The one owner of output: refusals before work, nothing outside -o, modes from the umask, no stale staging."""

from __future__ import annotations

import os
import stat
import time

import pytest
from helpers import make_layout

from lenticad.cli import main
from lenticad.layout import save_layout
from lenticad.output import STALE_STAGING_S, atomic_write_bytes, check_name, staged_output


def run(argv, capsys):
    code = main([str(a) for a in argv])
    return code, capsys.readouterr()


def _listing(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("name", ["a/b", "../x", "..", ".hidden", ""])
def test_export_names_with_path_separators_are_refused_and_nothing_leaves_o(tmp_path, capsys, name):
    layout = make_layout([[1, 2, 5, 2]], seed=1)
    save_layout(layout, tmp_path / "solve")
    before = _listing(tmp_path)
    code, out = run(["export", tmp_path / "solve" / "layout.json", "-o", tmp_path / "o", "--name", name], capsys)
    assert code == 2 and "--name" in out.err and len(out.err.strip().splitlines()) == 1 and "Traceback" not in out.err
    assert _listing(tmp_path) == before  # no -o, no staging, no file beside it


@pytest.mark.parametrize("case", ["is_file", "under_file", "not_writable"])
def test_unusable_output_folders_are_one_line_and_exit_2(tmp_path, capsys, case):
    layout = make_layout([[1, 2, 5, 2]], seed=1)
    save_layout(layout, tmp_path / "solve")
    if case == "is_file":
        out = tmp_path / "taken"
        out.write_text("a user's file")
    elif case == "under_file":
        (tmp_path / "f").write_text("x")
        out = tmp_path / "f" / "sub"
    else:
        if os.geteuid() == 0:
            pytest.skip("root can write into read-only folders")
        out = tmp_path / "ro"
        out.mkdir()
        out.chmod(0o500)
    before = _listing(tmp_path)
    code, res = run(["simulate", tmp_path / "solve" / "layout.json", "-o", out], capsys)
    assert code == 2 and "output folder" in res.err and len(res.err.strip().splitlines()) == 1
    assert _listing(tmp_path) == before
    if case == "is_file":
        assert out.read_text() == "a user's file"


def test_written_files_get_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        layout = make_layout([[1, 2, 5, 2]], seed=1)
        save_layout(layout, tmp_path)
        for name in ("layout.json", "layout.npz"):
            assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644, name
        os.umask(0o027)
        atomic_write_bytes(tmp_path / "x.bin", b"1")
        assert stat.S_IMODE((tmp_path / "x.bin").stat().st_mode) == 0o640
    finally:
        os.umask(old)


def test_staging_is_removed_on_failure_and_stale_staging_from_a_killed_run_next_time(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(RuntimeError):
        with staged_output(out) as tmp:
            (tmp / "half.bin").write_bytes(b"x")
            raise RuntimeError("boom")
    assert _listing(tmp_path) == []
    stale = tmp_path / ".o.killed.tmp"  # what a SIGKILLed run leaves
    stale.mkdir()
    (stale / "big.bin").write_bytes(b"x" * 1000)
    old = time.time() - STALE_STAGING_S - 60
    os.utime(stale, (old, old))
    fresh = tmp_path / ".o.running.tmp"  # another run still at work: left alone
    fresh.mkdir()
    with staged_output(out) as tmp:
        (tmp / "ok.txt").write_text("done")
    assert not stale.exists() and fresh.exists() and (out / "ok.txt").read_text() == "done"


def test_a_symlink_planted_in_the_output_folder_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    out = tmp_path / "o"
    out.mkdir()
    (out / "report.txt").symlink_to(victim)
    with staged_output(out) as tmp:
        (tmp / "report.txt").write_text("new")
    assert victim.read_text() == "keep me"
    assert not (out / "report.txt").is_symlink() and (out / "report.txt").read_text() == "new"


def test_check_name():
    assert check_name("print") == "print"
    for bad in ("a/b", "a\\b", "..", ".x", ""):
        with pytest.raises(Exception, match="`name`"):
            check_name(bad)


class _SignalsInDel:
    """Sends this process SIGINT from ``__del__``, where Python swallows the KeyboardInterrupt."""

    def __del__(self):
        import signal

        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # let the handler run here, inside __del__


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_ctrl_c_swallowed_by_a_callback_still_publishes_nothing(tmp_path, python_sigint):
    # the CI failure of 2026-12-15: SIGINT landed in a weakref callback, Python printed "Exception
    # ignored", and the run published its files and exited 0
    import gc
    import signal

    from lenticad.interrupts import interrupted, recording_interrupts

    out = tmp_path / "out"
    with recording_interrupts():
        with pytest.raises(KeyboardInterrupt):
            with staged_output(out) as tmp:
                (tmp / "layout.json").write_text("{}")
                _SignalsInDel()  # dropped at once: its __del__ interrupts and the interrupt is swallowed
                gc.collect()
                assert interrupted()  # the run went on, as in the CI log
        assert not out.exists() and _listing(tmp_path) == []
        with pytest.raises(KeyboardInterrupt):
            atomic_write_bytes(tmp_path / "f.bin", b"x")
        assert _listing(tmp_path) == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    with recording_interrupts():
        assert not interrupted()  # a new call starts clean
        atomic_write_bytes(tmp_path / "f.bin", b"x")
    assert (tmp_path / "f.bin").read_bytes() == b"x"


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_cli_returns_130_when_an_interrupt_was_swallowed(tmp_path, capsys, monkeypatch, python_sigint):

    import lenticad.cli as cli

    def swallowing_app(**kwargs):
        _SignalsInDel()
        return 0

    monkeypatch.setattr(cli, "app", swallowing_app)
    assert cli.main(["version"]) == 130
    assert "lenticad: interrupted" in capsys.readouterr().err
    from lenticad.interrupts import interrupted

    assert not interrupted()  # nothing carries over to code run after the CLI returned
    atomic_write_bytes(tmp_path / "after.bin", b"x")
    assert (tmp_path / "after.bin").read_bytes() == b"x"


def test_cli_reports_an_interrupt_that_broke_a_library_as_the_interrupt(tmp_path, capsys, monkeypatch, python_sigint):
    # the CI failure of 2026-12-15 (second kind): SIGINT landed in numba's LLVM object-cache callback,
    # Python printed "Exception ignored" with a traceback, and numba then raised "RuntimeError: no compiled
    # object yet": the run exited 1 with a traceback instead of 130
    import lenticad.cli as cli

    def breaking_app(**kwargs):
        _SignalsInDel()
        raise RuntimeError("no compiled object yet for <Library 'exact_error_table'>")

    monkeypatch.setattr(cli, "app", breaking_app)
    assert cli.main(["version"]) == 130
    err = capsys.readouterr().err
    assert "lenticad: interrupted" in err and "Traceback" not in err and "Exception ignored" not in err


def test_an_error_without_an_interrupt_is_not_reported_as_one(monkeypatch, python_sigint, tmp_path, capsys):
    # a bug is a crash: one line asking for a report, the traceback in a log file, exit code 1 (not 130, not 2)
    import lenticad.cli as cli

    def failing_app(**kwargs):
        raise RuntimeError("a real bug")

    monkeypatch.setenv("LENTICAD_LOG_DIR", str(tmp_path / "logs"))
    monkeypatch.setattr(cli, "app", failing_app)
    assert cli.main(["version"]) == 1
    err = capsys.readouterr().err
    said = [ln for ln in err.splitlines() if ln.strip()]
    assert len(said) == 1 and "internal error: RuntimeError: a real bug" in said[0] and "please report" in said[0]
    assert "interrupted" not in err and "Traceback" not in err
    (log,) = (tmp_path / "logs").glob("crash-*.log")
    assert str(log) in said[0]
    text = log.read_text()
    assert "command: lenticad version" in text and "Traceback" in text and "RuntimeError: a real bug" in text


def test_worker_crashes_exit_1_and_a_setup_the_user_can_fix_exits_2(monkeypatch, tmp_path, capsys):
    import lenticad.cli as cli
    from lenticad.exceptions import WorkerError, WorkerStartError

    monkeypatch.setenv("LENTICAD_LOG_DIR", str(tmp_path / "logs"))
    for error, code in ((WorkerError("a worker process died 4 times"), 1), (WorkerStartError("save the script"), 2)):

        def failing_app(error=error, **kwargs):
            raise error

        monkeypatch.setattr(cli, "app", failing_app)
        assert cli.main(["export"]) == code
        err = capsys.readouterr().err
        assert str(error) in err and ("please report" in err) == (code == 1), err
    # unwritable log folder: the traceback goes to stderr instead, still exit 1
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("LENTICAD_LOG_DIR", str(tmp_path / "file" / "logs"))
    monkeypatch.setattr(cli, "app", lambda **kwargs: 1 / 0)
    assert cli.main(["run"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError" in err and "with the traceback above" in err


def test_ctrl_c_inside_numbas_compile_callback_exits_130_without_a_traceback(tmp_path):
    # the CI failure itself, reproduced with the real libraries in a real process: SIGINT arrives inside
    # LLVM's object-cache callback while numba compiles a cached kernel, so numba later raises
    # "RuntimeError: no compiled object yet" while saving its cache
    import signal
    import subprocess
    import sys
    import textwrap

    (tmp_path / "kernel_module.py").write_text(
        textwrap.dedent(
            """
            import numba

            @numba.njit(cache=True)
            def interrupted_kernel(x):
                return x + 1.0
            """
        )
    )
    script = textwrap.dedent(
        """
        import os, signal, sys, time
        import numba.core.codegen as codegen

        original = codegen.CPUCodeLibrary._object_compiled_hook.__func__

        def hook(cls, ll_module, buf):
            if "interrupted_kernel" in ll_module.name:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the handler runs here, inside the ctypes callback
            return original(cls, ll_module, buf)

        codegen.CPUCodeLibrary._object_compiled_hook = classmethod(hook)
        import lenticad.cli as cli

        def compiling_app(**kwargs):
            import kernel_module

            kernel_module.interrupted_kernel(1.0)
            return 0

        cli.app = compiling_app
        sys.exit(cli.main(["version"]))
        """
    )
    python_path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        encoding="utf-8",
        errors="replace",
        timeout=300,
        cwd=tmp_path,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PYTHONPATH": python_path},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "lenticad: interrupted", proc.stderr
