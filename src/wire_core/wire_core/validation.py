"""Checks shared by every configuration object: one line naming the field and the reason."""

import math
from pathlib import Path
import re

import yaml


class ConfigError(ValueError):
    """A configuration value is out of range; the message names the field and the reason."""


def finite(name: str, value) -> float:
    """Return value as float, or raise ConfigError if it is not a finite number (a string that
    reads as one is not: "1.5" in a YAML file is a quoting mistake)."""
    if isinstance(value, (bool, str)):
        raise ConfigError(f"{name}: must be a number (got {value!r})")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be a number (got {value!r})") from None
    if not math.isfinite(number):
        raise ConfigError(f"{name}: must be finite (got {value!r})")
    return number


def positive(name: str, value) -> float:
    """Return value as float, or raise ConfigError unless it is finite and > 0."""
    number = finite(name, value)
    if number <= 0.0:
        raise ConfigError(f"{name}: must be > 0 (got {value!r})")
    return number


def non_negative(name: str, value) -> float:
    """Return value as float, or raise ConfigError unless it is finite and >= 0."""
    number = finite(name, value)
    if number < 0.0:
        raise ConfigError(f"{name}: must be >= 0 (got {value!r})")
    return number


def within(name: str, value, low: float, high: float) -> float:
    """Return value as float, or raise ConfigError unless it is finite and in [low, high]."""
    number = finite(name, value)
    if not low <= number <= high:
        raise ConfigError(f"{name}: must be in [{low:g}, {high:g}] (got {value!r})")
    return number


def one_of(name: str, value, choices) -> str:
    """Return value, or raise ConfigError unless it is one of choices."""
    if value not in choices:
        raise ConfigError(f"{name}: must be one of {', '.join(sorted(choices))} (got {value!r})")
    return value


def whole_multiple(name: str, period: float, tick: float) -> int:
    """Return period / tick as an int, or raise ConfigError unless it is a whole number >= 1."""
    ratio = positive(name, period) / positive("tick", tick)
    count = round(ratio)
    if count < 1 or abs(ratio - count) > 1e-9 * max(1.0, ratio):
        raise ConfigError(f"{name}: must be a whole multiple of the {tick:g} s plant tick (got {period!r})")
    return count


class NumberLoader(yaml.SafeLoader):
    """yaml.safe_load's loader that also reads 2e-4 as a number, as YAML 1.2 and ROS 2 parameter
    files do (PyYAML's YAML 1.1 rule needs a dot: 2.0e-4)."""


NumberLoader.add_implicit_resolver("tag:yaml.org,2002:float",
                                   re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                                   list("-+0123456789"))


def load_yaml(text: str):
    """A YAML document, loaded safely (nothing is evaluated as code), 2e-4 read as a number."""
    return yaml.load(text, Loader=NumberLoader)


def read_yaml(path):
    """The document of a YAML file, loaded safely (nothing is evaluated as code); a file that
    cannot be read or parsed raises ConfigError naming the file (and the line)."""
    path = Path(path)
    try:
        return load_yaml(path.read_text())
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        raise ConfigError(f"{path}: malformed YAML{f' at line {mark.line + 1}' if mark else ''}") from None
