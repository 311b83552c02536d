"""The command line: the main job on a sample, and every user mistake as one line with exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import SAMPLES, write_image
from helpers import cli_run as run


@pytest.mark.parametrize("command", ["optimize", "simulate", "run"])
def test_help(command, capsys):
    code, stdout, _ = run([command, "--help"], capsys)
    assert code == 0 and "Usage" in stdout and "-o" in stdout


def _bad_folder(tmp_path, case):
    folder = tmp_path / case
    folder.mkdir()
    v = np.random.default_rng(0).random((3, 6, 8, 3)).astype(np.float32)
    if case == "empty":
        return folder, "no view images"
    count = 1 if case == "one_view" else 3
    for i in range(count):
        write_image(folder / f"v{i}.exr", v[i], "float")
    if case == "one_view":
        return folder, "at least 2"
    if case == "sizes":
        write_image(folder / "v3.exr", np.zeros((2, 2, 3), np.float32), "float")
        return folder, "v3.exr"
    if case == "corrupt":
        (folder / "v3.png").write_bytes(b"garbage")
        return folder, "v3.png"
    bad = v[0].copy()
    bad[0, 0, 0] = {"nan": np.nan, "inf": np.inf, "negative": -1.0}[case]
    write_image(folder / "v0.exr", bad, "float")
    return folder, "v0.exr"


@pytest.mark.parametrize("case", ["empty", "one_view", "sizes", "corrupt", "nan", "inf", "negative"])
def test_bad_light_fields_exit_2_without_output(tmp_path, case, capsys):
    folder, message = _bad_folder(tmp_path, case)
    out = tmp_path / "out"
    code, stdout, stderr = run(["run", folder, "-o", out], capsys)
    assert code == 2
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("lenticad: error:") and message in lines[0]
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(
    "argv,message",
    [
        (["run", "{s}", "-o", "{o}", "--widths-px", "a,b"], "--widths-px"),
        (["run", "{s}", "-o", "{o}", "--weight", "2"], "weight"),
        (["run", "{s}", "-o", "{o}", "--window", "-1"], "--window"),
        (["run", "{s}", "-o", "{o}", "--profile", "nope"], "print profile"),
        (["run", "{s}", "-o", "{o}", "--filter", "sharp"], "filter"),
        (["run", "{s}", "-o", "{o}", "--width-mm", "-3"], "--width-mm"),
        (["run", "{s}", "-o", "{o}", "--grid", "3x3"], "--grid expects one grid image"),
        (["run", "{s}", "-o", "{o}", "--widths-px", "2,4", "--width-mm", "50.5"], "cannot be tiled"),
        (["run", "{s}", "-o", "{o}", "--bogus"], "No such option"),
        (["simulate", "{o}/layout.json", "-o", "{o}"], "no such file"),
        (["run", "-o", "{o}"], "Missing argument"),
    ],
)
def test_parameter_mistakes(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    argv = [a.format(s=SAMPLES / "wall_and_discs", o=out) for a in argv]
    code, _, stderr = run(argv, capsys)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and message in lines[0], stderr
    assert not out.exists()


def test_console_script_exit_code(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "lenticad.cli", "optimize", str(tmp_path / "missing"), "-o", str(tmp_path / "o")],
        capture_output=True,
        encoding="utf-8",
        errors="replace",
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("lenticad: error:") and "Traceback" not in proc.stderr


def test_version_short_help_and_python_m(capsys):
    from lenticad import __version__

    code, stdout, _ = run(["--version"], capsys)
    assert code == 0 and stdout.strip() == f"lenticad {__version__}" and __version__ != "0.0.0+unknown"
    code, stdout, _ = run(["-h"], capsys)
    assert code == 0 and "Exit codes" in stdout and "130" in stdout
    code, stdout, _ = run(["export", "-h"], capsys)
    assert code == 0 and "Usage" in stdout
    done = subprocess.run(
        [sys.executable, "-m", "lenticad", "--version"],
        capture_output=True,
        encoding="utf-8",
        errors="replace",
        timeout=120,
    )
    assert done.returncode == 0 and done.stdout.strip() == f"lenticad {__version__}"


@pytest.mark.smoke
def test_the_installed_console_script_runs(tmp_path):
    # the `lenticad` command a shop types: pip's wrapper script beside this interpreter
    from pathlib import Path

    from lenticad import __version__

    script = Path(sys.executable).parent / ("lenticad.exe" if sys.platform == "win32" else "lenticad")
    if not script.exists():
        pytest.skip(f"no console script at {script}: the package is not installed in this environment")
    done = subprocess.run([str(script), "--version"], capture_output=True, encoding="utf-8", timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == f"lenticad {__version__}", done.stderr
    bad = subprocess.run(
        [str(script), "optimize", "no/such/folder", "-o", "x"], capture_output=True, encoding="utf-8", cwd=tmp_path
    )
    assert bad.returncode == 2 and bad.stderr.startswith("lenticad: error:") and "Traceback" not in bad.stderr


def _start_sample_run(out) -> subprocess.Popen:
    """``python -m lenticad run`` on the shipped sample into ``out``, with SIGINT's default disposition."""
    import signal

    # CI may run the suite as a background job, where SIGINT is ignored and a child inherits that
    # (Python then installs no KeyboardInterrupt handler): give the child the terminal's default
    return subprocess.Popen(
        [sys.executable, "-m", "lenticad", "run", str(SAMPLES / "wall_and_discs"), "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        encoding="utf-8",
        errors="replace",
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def test_ctrl_c_exits_130_and_leaves_nothing(tmp_path):
    import signal
    import time

    out = tmp_path / "out"
    proc = _start_sample_run(out)
    deadline = time.time() + 600  # a cold lens-design cache takes minutes
    while (
        time.time() < deadline and proc.poll() is None and not any(p.name.startswith(".") for p in tmp_path.iterdir())
    ):
        time.sleep(0.1)  # wait until it stages output (the solve is done, the export under way)
    time.sleep(1.0)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "command, option, choices",
    [
        ("optimize", "--filter", "<cubic|linear|box|lanczos3>"),
        ("optimize", "--error-model", "<optics|pinhole>"),
        ("export", "--model", "<spherical|aspheric>"),
        ("export", "--gray", "<color2gray|luminance|value>"),
        ("lenses", "--image-surface", "<planar|patches|facets|curve>"),
    ],
)
def test_fixed_choices_are_shown_in_help(capsys, command, option, choices):
    code, stdout, _ = run([command, "--help"], capsys)
    assert code == 0 and f"{option} {choices}" in stdout


@pytest.mark.parametrize("width, message", [("0.3", "narrower than its smallest lens"), ("100000", "needs about")])
def test_prints_too_small_or_too_large_are_refused_up_front(tmp_path, capsys, width, message):
    code, _, err = run(["optimize", SAMPLES / "layered_planes", "-o", tmp_path / "o", "--width-mm", width], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_quiet_prints_no_messages_and_verbose_is_accepted(tmp_path, capsys):
    code, stdout, err = run(
        ["-q", "optimize", SAMPLES / "layered_planes", "-o", tmp_path / "q", "--width-mm", "20"], capsys
    )
    assert code == 0 and err.strip() == "" and (tmp_path / "q" / "layout.json").is_file()
    code, _, err = run(
        ["-q", "optimize", SAMPLES / "layered_planes", "-o", tmp_path / "x", "--width-mm", "0.3"], capsys
    )
    assert code == 2 and "narrower than its smallest lens" in err  # errors are never quiet
    code, _, err = run(["-v", "optimize", SAMPLES / "layered_planes", "-o", tmp_path / "v", "--width-mm", "20"], capsys)
    assert code == 0 and "wrote" in err
    code, _, err = run(["-q", "-v", "optimize", SAMPLES / "layered_planes", "-o", tmp_path / "b"], capsys)
    assert code == 2 and "give one of them" in err


def test_importing_the_package_or_the_cli_loads_no_heavy_library():
    # names load on first use, so the CLI starts (and handles Ctrl-C) before numba, scipy or OCP load
    probe = (
        "import sys, lenticad, lenticad.cli; "
        "print(sorted(m for m in ('numba', 'scipy', 'OCP', 'build123d', 'OpenImageIO') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, encoding="utf-8", timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stderr


def test_reading_a_layout_and_asking_the_cli_for_help_load_no_heavy_library(tmp_path):
    # the README's promise: a script that only reads layouts, and `lenticad --version` / `-h`, start no
    # numba, scipy or OCP
    from helpers import make_layout

    from lenticad.layout import save_layout

    save_layout(make_layout([[1, 2, 5, 2]], seed=1), tmp_path / "lay")
    probe = "\n".join(
        [
            "import contextlib, io, sys",
            "import lenticad, lenticad.cli",
            f"assert lenticad.load_layout({str(tmp_path / 'lay')!r}).sampling.columns == 10",
            "out = io.StringIO()",
            "with contextlib.redirect_stdout(out):",
            "    codes = [lenticad.cli.main(['--version']), lenticad.cli.main(['-h'])]",
            "assert codes == [0, 0] and 'Exit codes' in out.getvalue(), codes",
            "print(sorted(m for m in ('numba', 'scipy', 'OCP', 'build123d', 'OpenImageIO') if m in sys.modules))",
        ]
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, encoding="utf-8", timeout=120)
    assert done.returncode == 0 and done.stdout.strip().splitlines()[-1] == "[]", done.stdout + done.stderr


def test_every_public_name_and_submodule_loads_on_first_use():
    probe = (
        "import lenticad; "
        "assert all(getattr(lenticad, n) is not None for n in lenticad.__all__); "
        "assert lenticad.solver.distribute and lenticad.__version__ != '0.0.0+unknown'; "
        "assert set(lenticad.__all__) <= set(dir(lenticad)); "
        "import pytest; pytest.raises(AttributeError, getattr, lenticad, 'no_such_name')"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, encoding="utf-8", timeout=300)
    assert done.returncode == 0, done.stderr
    # `simulate` is the function, `simulation` the package (a plain module: no custom module type), whichever
    # loads first; every import form works
    for first in ("import lenticad.simulation.render", "import lenticad; lenticad.simulate"):
        probe = (
            f"{first}; import lenticad.simulation.effects, lenticad; from lenticad import simulate; "
            "import lenticad.simulation.simulator as S; from lenticad.simulation import simulate_pinhole, scene; "
            "assert lenticad.simulate is simulate is simulate_pinhole and S.simulate_views and scene.Scene; "
            "import types; assert type(lenticad.simulation) is types.ModuleType and not callable(lenticad.simulation); "
            "assert simulate_pinhole.__module__ == 'lenticad.simulation.render'"
        )
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, encoding="utf-8", timeout=300)
        assert done.returncode == 0, (first, done.stderr)


def test_calling_lenticad_simulate_runs_the_pinhole_simulation(tmp_path):
    # the README's Python example: lenticad.simulate(layout, out) is simulate_pinhole, with its parameters shown
    import inspect

    from helpers import make_layout

    import lenticad
    from lenticad.simulation import simulate_pinhole

    table = lenticad.simulate(make_layout([[2, 3], [5]]), tmp_path / "s")
    assert (tmp_path / "s" / "psnr.json").is_file() and (tmp_path / "s" / "views").is_dir() and "adaptive_db" in table
    assert inspect.signature(lenticad.simulate) == inspect.signature(simulate_pinhole)
    assert "grid : (U, rows, n, C)" in inspect.getdoc(lenticad.simulate)


@pytest.mark.parametrize("delay_s", [0.15, 0.3, 0.5, 1.0, 2.0])
def test_ctrl_c_while_the_cli_starts_exits_130_in_one_line(tmp_path, delay_s):
    # Ctrl-C before the command has started its work (Python importing the CLI and its libraries)
    import signal
    import time

    proc = _start_sample_run(tmp_path / "out")
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    # -SIGINT: it arrived before Python had installed its handler, and the process ended as a shell's 130
    assert proc.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert os.listdir(tmp_path) == []


def test_a_bare_lenticad_prints_its_help_not_an_error(capsys):
    code, stdout, err = run([], capsys)
    assert code == 0 and "Usage: lenticad" in stdout and "Commands" in stdout
    assert "error" not in err
