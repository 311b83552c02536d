"""lenticad.exceptions: the error classes' kinds and how a library message shows parameters as flags."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from lenticad import exceptions as E

FLAGS = {"width_mm": ("--width-mm", None), "crossing": ("--crossing", "--no-crossing"), "resume": ("--resume", "")}


@given(st.text(alphabet=st.characters(blacklist_characters="`"), max_size=80))
def test_text_without_backticks_is_left_as_it_is(text):
    assert E.with_flags(text, FLAGS) == text


@given(st.from_regex(r"[a-z_][a-z0-9_]{0,12}", fullmatch=True))
def test_a_parameter_the_command_does_not_know_keeps_its_backticks(name):
    if name not in FLAGS:
        assert E.with_flags(f"`{name}`: bad", FLAGS) == f"`{name}`: bad"


def test_names_values_and_switches():
    assert E.with_flags("`width_mm`: got -1", FLAGS) == "--width-mm: got -1"
    assert E.with_flags("use `width_mm=20`", FLAGS) == "use --width-mm 20"
    assert E.with_flags("`crossing=False` or `crossing=True`", FLAGS) == "--no-crossing or --crossing"
    assert E.with_flags("`resume=False`", FLAGS) == "no --resume"


def test_user_errors_and_crashes_are_told_apart():
    user = [E.LightFieldError, E.ProfileError, E.LayoutError, E.ParameterError, E.OutputError, E.FolderInUseError]
    user += [E.SceneError, E.LensDesignError, E.ManufacturingError, E.WorkerStartError]
    assert all(issubclass(cls, E.LenticadError) for cls in user)
    assert issubclass(E.WorkerError, E.InternalError) and not issubclass(E.WorkerError, E.LenticadError)
    assert not issubclass(E.InternalError, E.LenticadError)
    assert issubclass(E.WorkerStartError, E.WorkerError)  # caught as a worker failure, reported as the user's
