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
    cannot be read or parsed raises ConfigError naming the file (and the line of the mistake)."""
    path = Path(path)
    try:
        text = path.read_text()
        return load_yaml(text)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except yaml.YAMLError as error:
        line = mistake_line(text, error)
        raise ConfigError(f"{path}: malformed YAML{f' at line {line}' if line else ''}") from None


def mistake_line(text: str, error: yaml.YAMLError) -> int | None:
    """The line (from 1) of the mistake PyYAML reports, which is often not its problem_mark: that
    is where the parser noticed, frequently the next line.

    - An unclosed quote or bracket, or a key without its colon: the context_mark, where the
      quoted scalar, the flow collection or the key began.
    - A mapping where none may start ("mapping values are not allowed here", "expected <block
      end>, but found '<block mapping start>'") after a scalar that begins its line: that
      scalar's line, a key without its colon. After a value running on over lines: its second
      line, indented too deep, which continues the value.
    - Anything else (a tab, a bad indentation, an unknown tag): the problem_mark.
    """
    problem, context = getattr(error, "problem_mark", None), getattr(error, "context_mark", None)
    if context is not None and (error.context == "while scanning a simple key"
                                or error.context.startswith("while parsing a flow")
                                or error.problem == "found unexpected end of stream"):
        return context.line + 1
    if problem is None:
        return None
    misplaced_value = error.problem == "mapping values are not allowed here"
    if misplaced_value or error.problem == "expected <block end>, but found '<block mapping start>'":
        scalar = _scalar_before(text, problem.index)
        if scalar is not None and scalar.line < problem.line:
            if not text.splitlines()[scalar.line][:scalar.column].strip(" -"):
                return scalar.line + 1
            if misplaced_value:
                return scalar.line + 2
    return problem.line + 1


def _scalar_before(text: str, index: int):
    """The start mark of the last scalar token that begins before ``index`` (None if none)."""
    last = None
    try:
        for token in yaml.scan(text, Loader=NumberLoader):
            if token.start_mark.index >= index:
                break
            if isinstance(token, yaml.ScalarToken):
                last = token.start_mark
    except yaml.YAMLError:
        pass
    return last
