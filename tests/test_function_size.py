"""The house's size rules, held to the code: short functions, few parameters.

A function's code (its body after the docstring) is under :data:`MAX_BODY_LINES` lines, compiled kernels
included. Outside numba kernels (whose arrays go in one argument each, see ``solver/distribution.py``) and the
CLI's command functions (one parameter per option, as typer declares them) no function takes more than
:data:`MAX_PARAMETERS` parameters (``self``/``cls`` aside; ``*args`` and ``**kwargs`` count one each).
"""

from __future__ import annotations

import ast
from pathlib import Path

import lenticad

PACKAGE = Path(lenticad.__file__).parent
MAX_BODY_LINES = 80
MAX_PARAMETERS = 8


def _functions():
    """(path, node, whether a numba kernel) of every function in the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                kernel = any("njit" in ast.unparse(d) for d in node.decorator_list)
                yield path, node, kernel


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = node.body
    if len(body) > 1 and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]  # the docstring
    return node.end_lineno - body[0].lineno + 1


def _parameters(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = node.args
    names = [*a.posonlyargs, *a.args, *a.kwonlyargs]
    count = len(names) + (a.vararg is not None) + (a.kwarg is not None)
    return count - (1 if names and names[0].arg in ("self", "cls") else 0)


def _commands() -> set[str]:
    from lenticad.cli import COMMANDS

    return {command.__name__ for _, command in COMMANDS}


def test_every_function_body_is_short():
    long = [
        f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}: {_body_lines(node)} lines"
        for path, node, _ in _functions()
        if _body_lines(node) >= MAX_BODY_LINES
    ]
    assert not long, f"functions of {MAX_BODY_LINES} lines or more:\n" + "\n".join(long)


def test_few_parameters_outside_kernels_and_commands():
    commands = _commands()
    many = [
        f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}: {_parameters(node)} parameters"
        for path, node, kernel in _functions()
        if not kernel and node.name not in commands and _parameters(node) > MAX_PARAMETERS
    ]
    assert not many, f"functions with more than {MAX_PARAMETERS} parameters:\n" + "\n".join(many)


def test_the_rules_see_what_they_measure():
    """The counters on a known function: the rules cannot pass by measuring nothing."""
    tree = ast.parse('def f(a, b, *c, d, **e):\n    """Doc."""\n    x = 1\n    return x\n')
    node = tree.body[0]
    assert isinstance(node, ast.FunctionDef)
    assert _body_lines(node) == 2
    assert _parameters(node) == 5
    assert sum(1 for _ in _functions()) > 500
    assert {"optimize_cmd", "run_cmd", "export_cmd"} <= _commands()
