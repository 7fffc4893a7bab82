"""Text parsers of command-line values, for the ``parse`` of settings fields
(``armlaws.core.fields.setting``) and for options the commands add themselves."""

from __future__ import annotations

from armlaws.core.errors import ConfigError
from armlaws.core.io.toml_file import read_toml


def comma_names(text: str) -> tuple:
    """'a, b,' -> ('a', 'b'); '' -> () (e.g. --lock '' locks nothing)."""
    return tuple(x.strip() for x in text.split(",") if x.strip())


def yes_no(text: str) -> bool:
    """``--armature-in-controller yes``: yes/no, true/false."""
    words = {"yes": True, "true": True, "no": False, "false": False}
    if text.lower() not in words:
        raise ConfigError(f"{text!r}: expected yes or no")
    return words[text.lower()]


def actuators_option(text: str):
    """``--actuators none|robot|FILE.toml``: none, the robot parameter file's block, or a file's."""
    if text in ("none", "robot"):
        return None if text == "none" else "robot"
    data = read_toml(text, "actuator file")
    return data.get("actuators", data)
