"""Every public function, class and method has a docstring; the public API's say what their parameters hold."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import lenticad

PACKAGE = Path(lenticad.__file__).resolve().parent


def test_every_public_definition_has_a_docstring():
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            items = [node]
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                items += [n for n in node.body if isinstance(n, ast.FunctionDef)]
            for n in items:
                if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_"):
                    if not ast.get_docstring(n):
                        missing.append(f"{path.relative_to(PACKAGE)}:{n.lineno} {n.name}")
    assert not missing, "\n".join(missing)


def test_the_public_api_documents_its_parameters():
    undocumented = []
    for name in lenticad.__all__:
        obj = getattr(lenticad, name)
        if isinstance(obj, type) and issubclass(obj, Exception):
            continue
        doc = inspect.getdoc(obj) or ""
        params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
        if params and "Parameters" not in doc and "Attributes" not in doc:
            undocumented.append(name)
    assert not undocumented, undocumented
