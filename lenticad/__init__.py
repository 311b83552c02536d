"""lenticad: content-adaptive lenticular prints (Tompkin et al.), from light field to printable files."""

from .cad.export import export_print as export
from .exceptions import LayoutError, LenticadError, LightFieldError, ParameterError, ProfileError
from .layout import Layout, Lens, Sampling, ScanlineLayout, load_layout, save_layout
from .lightfield import LightField, load_lightfield
from .pipeline import optimize, prepare
from .profiles import PrintProfile, load_profile
from .simulate import simulate_pinhole as simulate
from .solver.lenses import DesignSpec, LensDesign, design_lens, design_lenses

try:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _dist_version

    __version__ = _dist_version("lenticad")
except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "0.0.0+unknown"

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
