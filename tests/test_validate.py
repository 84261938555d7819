"""slicer.validate: the checks every option and scene key goes through."""

import numpy as np
import pytest

from slicer import validate
from slicer.errors import OptionError, SceneError


@pytest.mark.parametrize("value, kw, message", [
    (float("nan"), {}, "x must be a finite number, got nan"),
    (True, {}, "x must be a finite number, got True"),
    ("3", {}, "x must be a finite number, got '3'"),
    (0, dict(lo=0, lo_open=True), "x must be positive, got 0"),
    (2.5, dict(integer=True, lo=1), "x must be an integer at least 1, got 2.5"),
    (1.0, dict(lo=0, hi=1, hi_open=True), "x must be a number in [0, 1), got 1.0"),
    (-1, dict(lo=0), "x must be a number at least 0, got -1"),
    (0, dict(integer=True, lo=0, lo_open=True), "x must be a positive integer, got 0"),
    (10 ** 400, dict(integer=True, lo=0), "x must be an integer at least 0, got 1" + "0" * 39
     + "... (401 characters) (too large)"),
    (-2, dict(lo=0, also="'auto'"), "x must be a number at least 0 or 'auto', got -2"),
])
def test_number_refuses_with_the_name_the_value_and_what_is_accepted(value, kw, message):
    with pytest.raises(OptionError) as info:
        validate.number(value, "x", **kw)
    assert str(info.value) == message


def test_number_converts_and_keeps_the_error_type():
    assert validate.number(np.float32(0.5), "x") == 0.5
    assert validate.number(3.0, "n", integer=True) == 3 and isinstance(
        validate.number(3.0, "n", integer=True), int)
    assert validate.number(np.int64(7), "n", integer=True, lo=1) == 7
    with pytest.raises(SceneError, match=r"^\[view\] azimuth must be a finite number, got inf$"):
        validate.number(float("inf"), "[view] azimuth", error=SceneError)
    assert not issubclass(OptionError, ValueError)  # argparse passes it through


def test_choice_vector_text_flag_and_suggest():
    assert validate.choice("gl", "--renderer", ("gl", "software")) == "gl"
    with pytest.raises(OptionError, match=r"got 'sofware'; did you mean 'software'\?$"):
        validate.choice("sofware", "--renderer", ("gl", "software"))
    assert validate.vector([0, 1, 2], "v", 3) == (0.0, 1.0, 2.0)
    for bad in ([0, 1], [0, "1", 2], [0, True, 2], "abc", [0, float("nan"), 1], {"a": 1}):
        with pytest.raises(OptionError, match="v must be a list of 3 finite numbers"):
            validate.vector(bad, "v", 3)
    with pytest.raises(OptionError, match=r"in \[0, 1\], got \[0, 2, 0\]"):
        validate.vector([0, 2, 0], "v", 3, lo=0, hi=1)
    with pytest.raises(OptionError, match="must be a string, got 5"):
        validate.text(5, "s")
    with pytest.raises(OptionError, match="must be true or false, got 1"):
        validate.flag(1, "f")
    assert validate.suggest("azimut", ["azimuth", "elevation"]) == " did you mean 'azimuth'?"
    assert validate.suggest("qqq", ["azimuth"]) == ""


def test_cli_number_types_for_the_options_other_commands_add():
    """The argparse types the viewer, sweep and perspective options use."""
    import argparse

    from slicer.cli._common import number, number_list, positive
    angles = number_list("--azimuths", lo=-360, hi=360)
    assert angles("0,30, 60") == [0.0, 30.0, 60.0]
    with pytest.raises(OptionError, match=r"^--azimuths must be a number in \[-360, 360\], "
                                          r"got nan$"):
        angles("0,nan")
    with pytest.raises(argparse.ArgumentTypeError):
        angles("1,,2")
    port = number("--port", integer=True, lo=1, hi=65535)
    assert port("8080") == 8080
    with pytest.raises(OptionError, match=r"^--port must be an integer in \[1, 65535\], "
                                          r"got 0$"):
        port("0")
    with pytest.raises(OptionError, match="^--budget-ms must be positive, got -5$"):
        positive("--budget-ms")("-5")
    with pytest.raises(argparse.ArgumentTypeError, match="a number expected, got '1_0'"):
        positive("--budget-ms")("1_0")
