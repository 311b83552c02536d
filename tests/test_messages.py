"""Library messages name parameters, not CLI flags; the CLI shows them as its flags (issue 24, item 3)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import lenticad
from lenticad.cli import main, parameter_flags
from lenticad.exceptions import PARAMETER_NAME, ParameterError, with_flags

PACKAGE = Path(lenticad.__file__).parent
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]+")
#: Modules that are the CLI's own presentation (the ``cli`` package and these): they may name its flags.
CLI_MODULES = {"summary.py"}


def _is_cli(path: Path) -> bool:
    return path.relative_to(PACKAGE).parts[0] == "cli" or path.name in CLI_MODULES


def _docstrings(tree: ast.AST) -> set[int]:
    kinds = (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
    return {
        id(n.body[0].value)
        for n in ast.walk(tree)
        if isinstance(n, kinds)
        and n.body
        and isinstance(n.body[0], ast.Expr)
        and isinstance(n.body[0].value, ast.Constant)
    }


def _library_strings():
    """(module, line, text) of every string literal in the library outside docstrings and the CLI's modules."""
    for path in sorted(PACKAGE.rglob("*.py")):
        if _is_cli(path):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
                yield path.relative_to(PACKAGE), node.lineno, node.value


def _message_strings():
    """Every string literal inside a ``raise`` or a ``warnings.warn(...)`` of the library."""
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            is_warn = isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "warn"
            if isinstance(node, ast.Raise) or is_warn:
                for sub in ast.walk(node):
                    if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                        yield path.relative_to(PACKAGE), sub.lineno, sub.value


def test_no_library_string_names_a_cli_flag():
    # a whole command line a user would type ("lenticad fit-surface ... --lens-width-mm W") is advice, not a name
    found = [
        f"{m}:{line}: {FLAG.search(s).group()}"
        for m, line, s in _library_strings()
        if FLAG.search(s) and "lenticad " not in s
    ]
    assert not found, "library messages name CLI flags (write `parameter`; the CLI maps it):\n" + "\n".join(found)


def test_every_parameter_a_library_message_names_has_a_flag():
    flags = parameter_flags()
    unknown = sorted(
        {
            f"{m}:{line}: `{match.group(1)}`"
            for m, line, s in _message_strings()
            if m.parts[0] != "cli"
            for match in PARAMETER_NAME.finditer(s)
            if match.group(1) not in flags
        }
    )
    assert not unknown, "messages name parameters no command has a flag for:\n" + "\n".join(unknown)


def test_with_flags_renders_names_values_and_switches():
    flags = {"jobs": ("--jobs", None), "crossing": ("--crossing", "--no-crossing"), "resume": ("--resume", "")}
    text = "try `jobs=1`, fewer `jobs`, `crossing=False` or `crossing=True`, `resume=False`; `other` stays"
    assert with_flags(text, flags) == (
        "try --jobs 1, fewer --jobs, --no-crossing or --crossing, no --resume; `other` stays"
    )


def test_the_cli_flag_follows_the_command():
    # the same parameter is --width-mm in optimize and --lens-width-mm where the command calls it that
    assert parameter_flags("optimize")["width_mm"] == ("--width-mm", None)
    assert parameter_flags("export")["rotation.viewer_distance_mm"] == ("--rotate-to-viewer-mm", None)
    assert parameter_flags("optimize")["crossing"][1] == "--no-crossing"


def test_api_error_names_the_parameter_cli_names_the_flag(tmp_path, capsys):
    from lenticad.solver.distribution import check_weight

    with pytest.raises(ParameterError) as info:
        check_weight(3.0)
    assert "`weight`" in str(info.value) and "--" not in str(info.value)

    code = main(["optimize", "samples/wall_and_discs", "-o", str(tmp_path / "o"), "--weight", "3"])
    err = capsys.readouterr().err
    assert code == 2 and "--weight:" in err and "`" not in err and not (tmp_path / "o").exists(), err


def test_cli_shows_an_option_objects_field_as_its_flag(tmp_path, capsys):
    from lenticad.solver.lenses import LensRotation

    with pytest.raises(ParameterError, match="`rotation.step_deg`"):
        LensRotation(600.0, 50.0)
    code = main(["export", str(tmp_path / "layout.json"), "-o", str(tmp_path / "p"), "--rotate-to-viewer-mm", "-5"])
    err = capsys.readouterr().err
    assert code == 2 and "--rotate-to-viewer-mm" in err and "`" not in err, err


def test_export_refuses_no_workers_in_one_line(tmp_path, capsys):
    # --jobs 0 was taken as "the default" by the export (every core): a silent reading of a mistake
    from helpers import make_layout

    from lenticad.cad.export import export_print
    from lenticad.layout import save_layout
    from lenticad.profiles import load_profile

    layout = make_layout([[1, 2, 5, 2]], seed=5)
    with pytest.raises(ParameterError, match="`jobs`"):
        export_print(layout, load_profile(), tmp_path / "api", jobs=0)
    save_layout(layout, tmp_path / "solve")
    code = main(["export", str(tmp_path / "solve" / "layout.json"), "-o", str(tmp_path / "p"), "--jobs", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "--jobs: expected a whole number" in err and not (tmp_path / "p").exists(), err
    assert not (tmp_path / "api").exists()
