"""Colour -> gray -> black-resin thickness, and the approximated-colour backlight."""

from .backlight import backlight_image, write_backlight
from .gray import ThicknessReport, color2gray, luminance, thickness_mm

__all__ = ["ThicknessReport", "backlight_image", "color2gray", "luminance", "thickness_mm", "write_backlight"]
