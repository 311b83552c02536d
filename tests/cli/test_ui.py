"""cli/ui: library messages shown with the running command's flags, and the flag of each parameter."""

from __future__ import annotations

import lenticad.cli  # noqa: F401  (registers the commands)
from lenticad.cli import ui


def test_every_option_is_known_by_its_parameter():
    flags = ui.parameter_flags("optimize")
    assert flags["width_mm"] == ("--width-mm", None)  # a valued option
    on, off = flags["crossing"]
    assert on == "--crossing" and off == "--no-crossing"  # an on/off pair
    every = ui.parameter_flags(None)
    assert set(flags) <= set(every) and "step" in every  # export's --step/--no-step


def test_a_library_message_names_the_commands_flag(monkeypatch):
    monkeypatch.setattr(ui, "COMMAND", "optimize")
    assert "--width-mm" in ui.for_user("`width_mm`: expected a print width > 0 mm, got -1")
