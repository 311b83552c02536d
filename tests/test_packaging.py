"""The README's promise about dependencies, read from the files a new install uses: every dependency bounded above,
and ``constraints.txt`` pinning versions that the bounds allow."""

from __future__ import annotations

import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent


def _requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    texts = list(project["dependencies"]) + [r for group in project["optional-dependencies"].values() for r in group]
    # an extra that names another extra of lenticad itself (dev = lenticad[test] + ...) is bounded by that one
    return [r for r in map(Requirement, texts) if canonicalize_name(r.name) != canonicalize_name(project["name"])]


def test_every_dependency_has_an_upper_and_a_lower_bound():
    for req in _requirements():
        ops = {spec.operator for spec in req.specifier}
        assert "<" in ops or "<=" in ops or "==" in ops, f"{req}: no upper bound"
        assert ">=" in ops or "==" in ops, f"{req}: no lower bound"


def test_constraints_pin_versions_the_bounds_allow():
    pins = {}
    for line in (ROOT / "constraints.txt").read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[canonicalize_name(name)] = Version(version.strip())
    for req in _requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"constraints.txt does not pin {req.name}"
        assert req.specifier.contains(pins[name], prereleases=True), f"{req.name}=={pins[name]} is outside {req}"
