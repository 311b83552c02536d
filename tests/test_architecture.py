"""The README's Architecture section, held to the code: imports point one way, down the layers it lists."""

from __future__ import annotations

import ast
from pathlib import Path

import lenticad

PACKAGE = Path(lenticad.__file__).parent

#: The layers of README's Architecture section, bottom first: a module imports from its own layer or below.
LAYERS = [
    {"exceptions", "interrupts", "heartbeat", "kernel_cache", "kinds", "color", "metrics", "optics"},
    {"lightfield", "profiles", "colour_printer", "executors"},
    {"layout", "output", "run_record", "summary"},
    {"solver"},
    {"fabricate"},
    {"cad"},
    {"simulation"},
    {"pipeline", "streaming"},
    {"cli", "__main__"},
]
LEVEL = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


def _unit(module: str) -> str:
    """``lenticad.solver.lenses`` -> ``solver``; ``lenticad.layout`` -> ``layout``; the package itself -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute lenticad module or name) of every import in ``path``, function-level ones included."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    module = ".".join(rel.parts[:-1] if path.name == "__init__.py" else rel.parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            targets = [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            out += [(node.lineno, t) for t in targets if t.split(".")[0] == "lenticad"]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "lenticad"]
    return out


def _units() -> set[str]:
    """The package's modules and subpackages (``lenticad/__init__.py``, the facade, aside)."""
    modules = {p.stem for p in PACKAGE.glob("*.py") if p.name != "__init__.py"}
    return modules | {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}


def _level(unit: str) -> int:
    """A unit's layer; a name imported from the package itself is its lazy facade, which reaches every layer."""
    return LEVEL[unit] if unit in _units() else len(LAYERS) - 1


def test_every_module_is_in_a_layer():
    missing = sorted(_units() - set(LEVEL))
    assert not missing, f"modules in no layer of README's Architecture section: {missing}"


def test_imports_point_down_the_layers():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "__init__.py":  # the public facade: its names load lazily from every layer
            continue
        here = _unit(".".join(("lenticad", *path.relative_to(PACKAGE).with_suffix("").parts)))
        for line, target in _imports(path):
            there = _unit(target)
            if there in ("", "__version__"):  # the package's version string (lenticad/__init__.py reads no module)
                continue
            if there != here and _level(there) > LEVEL[here]:
                upward.append(f"{path.relative_to(PACKAGE)}:{line} imports {target} (layer {here} < {there})")
    assert not upward, "imports against the layers:\n" + "\n".join(upward)


def test_the_solver_never_imports_the_simulator_and_optics_imports_nothing():
    for path in sorted((PACKAGE / "solver").rglob("*.py")):
        assert not [t for _, t in _imports(path) if _unit(t) == "simulation"], path
    for path in sorted((PACKAGE / "optics").rglob("*.py")):
        assert all(_unit(t) == "optics" for _, t in _imports(path)), path


def test_tests_outside_tests_cad_are_not_marked_cad(request):
    assert request.node.get_closest_marker("cad") is None


#: Modules whose own tests live in a file named for what they test together (the path under tests/). Every other
#: module ``lenticad/<package>/<name>.py`` has ``tests/<package>/test_<name>*.py``.
OWN_TESTS = {
    "cad/options.py": "cad/test_export_options.py",
    "cli/calibrate.py": "cad/test_cli_export.py",  # the calibrate and export commands build prints: tests/cad
    "cli/export.py": "cad/test_cli_export.py",
    "optics/image_surfaces.py": "optics/test_registries.py",  # the two registries, held to each other
    "optics/lens_models.py": "optics/test_registries.py",
    "simulation/cross_section.py": "simulation/test_trace.py",  # the physical trace, its cross-sections included
    "simulation/simulator.py": "simulation/test_scene_sim.py",
    "solver/errors.py": "solver/test_pinhole_kernels.py",
    "solver/options.py": "solver/test_solve_options.py",
    "solver/reference.py": "solver/test_distribution.py",  # the plain implementation the solver is checked against
    "summary.py": "test_cli_summary.py",
}
TESTS = Path(__file__).resolve().parent


def test_every_module_has_a_test_file_of_its_own():
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name in ("__init__.py", "__main__.py"):
            continue
        rel = path.relative_to(PACKAGE)
        folder = TESTS / rel.parent
        own = OWN_TESTS.get(rel.as_posix())
        if own is not None:
            text = (TESTS / own).read_text(encoding="utf-8") if (TESTS / own).is_file() else ""
            dotted = ".".join(("lenticad", *rel.with_suffix("").parts))
            # the file imports the module, or (a command's module) runs the command by name
            if dotted not in text and not (rel.parts[0] == "cli" and f'"{path.stem}"' in text):
                missing.append(f"{rel}: {own} is missing, or neither imports {dotted} nor runs its command")
        elif not list(folder.glob(f"test_{path.stem}*.py")):
            missing.append(f"{rel}: no tests/{rel.parent / ('test_' + path.stem)}*.py")
    assert not missing, "modules without a test file of their own:\n" + "\n".join(missing)
