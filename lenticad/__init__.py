"""lenticad: content-adaptive lenticular prints (Tompkin et al.), from light field to printable files."""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names below, for type checkers and IDEs; at run time they load on first use
    from .cad.export import export_print as export
    from .exceptions import LayoutError, LenticadError, LightFieldError, ParameterError, ProfileError
    from .layout import Layout, Lens, Sampling, ScanlineLayout, load_layout, save_layout
    from .lightfield import LightField, load_lightfield
    from .pipeline import optimize, prepare
    from .profiles import PrintProfile, load_profile
    from .simulation import simulate_pinhole as simulate
    from .solver.lenses import DesignSpec, LensDesign, design_lens, design_lenses

# public name -> (module, attribute). Loaded lazily (PEP 562): importing the package, or the CLI, costs
# no numba, scipy or OCP start-up until a name that needs them is used, so the CLI is running (and
# Ctrl-C is handled) within a fraction of a second, and `lenticad --version` stays fast.
_LAZY: dict[str, tuple[str, str]] = {
    "export": (".cad.export", "export_print"),
    "LayoutError": (".exceptions", "LayoutError"),
    "LenticadError": (".exceptions", "LenticadError"),
    "LightFieldError": (".exceptions", "LightFieldError"),
    "ParameterError": (".exceptions", "ParameterError"),
    "ProfileError": (".exceptions", "ProfileError"),
    "Layout": (".layout", "Layout"),
    "Lens": (".layout", "Lens"),
    "Sampling": (".layout", "Sampling"),
    "ScanlineLayout": (".layout", "ScanlineLayout"),
    "load_layout": (".layout", "load_layout"),
    "save_layout": (".layout", "save_layout"),
    "LightField": (".lightfield", "LightField"),
    "load_lightfield": (".lightfield", "load_lightfield"),
    "optimize": (".pipeline", "optimize"),
    "prepare": (".pipeline", "prepare"),
    "PrintProfile": (".profiles", "PrintProfile"),
    "load_profile": (".profiles", "load_profile"),
    "DesignSpec": (".solver.lenses", "DesignSpec"),
    "LensDesign": (".solver.lenses", "LensDesign"),
    "design_lens": (".solver.lenses", "design_lens"),
    "design_lenses": (".solver.lenses", "design_lenses"),
    "simulate": (".simulation", "simulate_pinhole"),
}


def _installed_version() -> str:
    """The installed distribution's version ("0.0.0+unknown" for a source tree never installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lenticad")
    except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
        return "0.0.0+unknown"


def __getattr__(name: str) -> Any:
    """Load a public name on first use (PEP 562); a submodule such as ``lenticad.solver`` too."""
    if name == "__version__":
        globals()[name] = value = _installed_version()
        return value
    if name in _LAZY:
        module, attribute = _LAZY[name]
        value = getattr(import_module(module, __name__), attribute)
        globals()[name] = value  # later lookups do not come here again
        return value
    if not name.startswith("_"):
        try:
            return import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise  # the submodule exists but something it imports does not
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names, the lazily loaded public ones included."""
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "DesignSpec",
    "LensDesign",
    "design_lens",
    "design_lenses",
    "export",
    "Layout",
    "LayoutError",
    "Lens",
    "LenticadError",
    "LightField",
    "LightFieldError",
    "ParameterError",
    "PrintProfile",
    "ProfileError",
    "Sampling",
    "ScanlineLayout",
    "load_layout",
    "load_lightfield",
    "load_profile",
    "optimize",
    "prepare",
    "save_layout",
    "simulate",
]
