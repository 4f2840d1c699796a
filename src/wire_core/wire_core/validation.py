"""The one validation layer: every value a user gives (a command-line option, an API argument, a
node parameter, a coefficient or parameter file, a plug-in's LawForm) is checked by these rules,
which refuse it in one line naming the value and the reason, ``NAME: REASON (got VALUE)``.

The command line uses the same rules as argparse types (``argument``), so that a bad option is
refused before any work with the very reason the Python API and the nodes give.
"""

import math
import numbers
import os
from pathlib import Path
import re

import yaml

TICK = 200e-6            # s: the plant's tick, the paper's 200 us sample time
MAX_DURATION = 3600.0    # s of simulated time a run may last (18 M ticks; the trace of an offline run is ~1.3 GB)
MAX_RATE = 1e6           # a replay's speed factor
MAX_SEED = 2 ** 32 - 1   # numpy's seeds are unsigned 32-bit words
MIN_BAG_SIZE = 256 * 1024  # bytes: a split bag's smallest file size (one chunk of the bag writer; rosbag2 has a minimum too)
MAX_SAMPLE_PERIOD = 0.01  # s: a law sampled slower would not see the wire's ~540 rad/s resonance (Nyquist)
PRECISIONS = ("double", "float")               # a law's arithmetic: C's double, or the DSP's 32-bit float
REALIZATIONS = ("designed", "schur", "delta")  # a LawForm's state bases (laws.base.realize)


def one_line(text: str) -> str:
    """A message as one line: a newline or another control character (of a name given with one, a
    path say) written as its escape."""
    return "".join(character if character.isprintable() else repr(character)[1:-1] for character in text)


class ConfigError(ValueError):
    """A configuration value is out of range; the message names the field and the reason, in one
    line whatever the names hold. ``reason`` is the message without the name (what an argparse
    type reports)."""

    def __init__(self, message: str, reason: str | None = None):
        super().__init__(one_line(str(message)))
        self.reason = one_line(reason) if reason is not None else self.args[0]


def refusal(name: str, reason: str) -> ConfigError:
    """The error ``NAME: REASON``."""
    return ConfigError(f"{name}: {reason}", reason)


def is_number(value) -> bool:
    """A real number, not a bool and not a string that reads as one ("1.5" in a YAML file is a
    quoting mistake, ``true`` is no number)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def finite(name: str, value) -> float:
    """Return value as float, or raise ConfigError if it is not a finite number."""
    if not is_number(value):
        raise refusal(name, f"must be a number (got {value!r})")
    try:
        number = float(value)
    except (OverflowError, ValueError):
        raise refusal(name, f"must be finite (got {value!r})") from None
    if not math.isfinite(number):
        raise refusal(name, f"must be finite (got {value!r})")
    return number


def positive(name: str, value) -> float:
    """Return value as float, or raise ConfigError unless it is finite and > 0."""
    number = finite(name, value)
    if number <= 0.0:
        raise refusal(name, f"must be > 0 (got {value!r})")
    return number


def non_negative(name: str, value) -> float:
    """Return value as float, or raise ConfigError unless it is finite and >= 0."""
    number = finite(name, value)
    if number < 0.0:
        raise refusal(name, f"must be >= 0 (got {value!r})")
    return number


def within(name: str, value, low: float, high: float) -> float:
    """Return value as float, or raise ConfigError unless it is finite and in [low, high]."""
    number = finite(name, value)
    if not low <= number <= high:
        raise refusal(name, f"must be in [{low:g}, {high:g}] (got {value!r})")
    return number


def one_of(name: str, value, choices) -> str:
    """Return value, or raise ConfigError unless it is one of choices."""
    if not isinstance(value, str) or value not in choices:
        raise refusal(name, f"must be one of {', '.join(sorted(choices))} (got {value!r})")
    return value


def whole_multiple(name: str, period: float, tick: float) -> int:
    """Return period / tick as an int, or raise ConfigError unless it is a whole number >= 1."""
    ratio = positive(name, period) / positive("tick", tick)
    if not math.isfinite(ratio):
        raise refusal(name, f"must be a whole multiple of the {tick:g} s plant tick (got {period!r})")
    count = round(ratio)
    if count < 1 or abs(ratio - count) > 1e-9 * max(1.0, ratio):
        raise refusal(name, f"must be a whole multiple of the {tick:g} s plant tick (got {period!r})")
    return count


def sample_period(name: str, value, tick: float = TICK) -> float:
    """A law's sample period (s): a whole multiple of the plant tick (the DSP samples on ticks), at
    most MAX_SAMPLE_PERIOD."""
    period = finite(name, value)
    if period > MAX_SAMPLE_PERIOD:
        raise refusal(name, f"must be at most {MAX_SAMPLE_PERIOD:g} s: sampled slower, the law cannot see the "
                            f"wire's resonance (got {value!r})")
    whole_multiple(name, period, tick)
    return period


def numeric_array(name: str, value, shape: tuple | None = None):
    """A numpy float array of numbers (nested lists of numbers; no strings, no booleans, no None),
    finite, of ``shape`` when given."""
    import numpy as np

    def check(item) -> None:
        if isinstance(item, (list, tuple)):
            for element in item:
                check(element)
        elif isinstance(item, np.ndarray):
            if item.dtype.kind not in "iuf":
                raise refusal(name, f"must be numeric (got {value!r:.80})")
        elif not is_number(item):
            raise refusal(name, f"must be numeric (got {value!r:.80})")
    check(value)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise refusal(name, f"must be numeric, a regular array (got {value!r:.80})") from None
    if shape is not None and array.shape != tuple(shape):
        raise refusal(name, f"must have shape {tuple(shape)} (got {array.shape})")
    if not np.all(np.isfinite(array)):
        raise refusal(name, f"must be finite (got {value!r:.80})")
    return array


def duration(name: str, value, until_stopped: bool = False, tick: float = TICK,
             maximum: float = MAX_DURATION) -> float:
    """A run's simulated duration (s): finite, at least one tick and at most ``maximum`` (an
    offline run keeps its whole trace in memory); with ``until_stopped``, 0 is allowed too (a
    graph run until Ctrl-C). A run lasts round(duration / tick) ticks."""
    number = finite(name, value)
    if until_stopped and number == 0.0:
        return 0.0
    if not tick <= number <= maximum:
        zero = ", or 0 to run until stopped" if until_stopped else ""
        raise refusal(name, f"must be in [{tick:g}, {maximum:g}] s: at least one {tick:g} s tick{zero} "
                            f"(got {value!r})")
    return number


def whole_number(name: str, value, low: int, high: int | None = None) -> int:
    """Return value, or raise ConfigError unless it is a whole number (no bool, no float) in
    [low, high] (high None: at least low)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise refusal(name, f"must be a whole number{f' >= {low}' if high is None else ''} (got {value!r})")
    if high is None and value < low:
        raise refusal(name, f"must be a whole number >= {low} (got {value!r})")
    if high is not None and not low <= value <= high:
        raise refusal(name, f"must be in {low}..{high} (got {value!r})")
    return int(value)


def seed(name: str, value) -> int:
    """A random seed: a whole number in 0..2**32 - 1 (numpy's)."""
    return whole_number(name, value, 0, MAX_SEED)


def bag_size(name: str, value) -> int:
    """A split bag's file size (bytes, ``--max-bag-size`` as rosbag2 has it): 0 (one file, no
    splitting) or a whole number >= MIN_BAG_SIZE (the writer splits between chunks of that size)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or (value != 0 and value < MIN_BAG_SIZE):
        raise refusal(name, f"must be 0 (no splitting) or a whole number of bytes >= {MIN_BAG_SIZE} (got {value!r})")
    return int(value)


def bag_duration(name: str, value) -> int:
    """A split bag's file duration (whole seconds of simulated time, ``--max-bag-duration`` as
    rosbag2 has it): 0 (no splitting) or 1..MAX_DURATION."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not (value == 0 or 1 <= value <= MAX_DURATION):
        raise refusal(name, f"must be 0 (no splitting) or a whole number of seconds in 1..{MAX_DURATION:g} "
                            f"(got {value!r})")
    return int(value)


def rate(name: str, value) -> float:
    """A speed factor: finite, from 1 / MAX_RATE to MAX_RATE."""
    number = positive(name, value)
    if not 1.0 / MAX_RATE <= number <= MAX_RATE:
        raise refusal(name, f"must be from {1.0 / MAX_RATE:g} to {MAX_RATE:g} (got {value!r})")
    return number


def instance(name: str, value, kinds, words: str):
    """Return value, or raise ConfigError unless it is an instance of ``kinds`` (``words`` says
    what is expected, e.g. "a Reference (wire_sim.reference())")."""
    if not isinstance(value, kinds):
        raise refusal(name, f"must be {words} (got {type(value).__name__} {value!r:.60})")
    return value


def argument(rule, parse=float, **options):
    """An argparse ``type``: the text parsed by ``parse`` (float, int), then checked by
    ``rule(name, value, **options)``; its refusal is argparse's one line, ``argument --NAME:
    REASON``, with the reason the API and the nodes give."""
    import argparse

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            kind = "a whole number" if parse is int else "a number"
            raise argparse.ArgumentTypeError(f"must be {kind} (got {text!r})") from None
        try:
            checked = rule("value", value, **options)
        except ConfigError as error:
            raise argparse.ArgumentTypeError(error.reason) from None
        return checked
    convert.__name__ = getattr(rule, "__name__", "value")   # argparse names the type in some messages
    return convert


class NumberLoader(yaml.SafeLoader):
    """yaml.safe_load's loader that also reads 2e-4 as a number, as YAML 1.2 and ROS 2 parameter
    files do (PyYAML's YAML 1.1 rule needs a dot: 2.0e-4)."""


NumberLoader.add_implicit_resolver("tag:yaml.org,2002:float",
                                   re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                                   list("-+0123456789"))


class NumberDumper(yaml.SafeDumper):
    """yaml.safe_dump's dumper that quotes a string NumberLoader (and ROS 2's YAML 1.2 parser)
    would read as a number: the text "1e-3" stays a string in a file the nodes read."""


NumberDumper.add_implicit_resolver("tag:yaml.org,2002:float",
                                   re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                                   list("-+0123456789"))


class YamlValueError(yaml.YAMLError):
    """A YAML document that parses but is no value: a recursive anchor (a list or mapping that
    holds itself), or a tag of a scalar type on text of another (``!!float abc``)."""


def load_yaml(text: str):
    """A YAML document, loaded safely (nothing is evaluated as code), 2e-4 read as a number;
    YamlValueError (a yaml.YAMLError) for a document that is no value."""
    try:
        document = yaml.load(text, Loader=NumberLoader)
    except (ValueError, TypeError, AttributeError, KeyError, OverflowError) as error:
        raise YamlValueError(f"a tagged value that is not of its tag's type ({type(error).__name__}: {error})") from None
    _refuse_recursion(document, set())
    return document


def _refuse_recursion(value, holders: set) -> None:
    """YamlValueError if a list or mapping holds itself (``&a [*a]``): every reader would recurse
    without end."""
    if not isinstance(value, (list, dict)):
        return
    if id(value) in holders:
        raise YamlValueError("a recursive anchor (a list or mapping that holds itself)")
    holders.add(id(value))
    for item in (value.values() if isinstance(value, dict) else value):
        _refuse_recursion(item, holders)
    holders.discard(id(value))


def filesystem_path(name: str, value) -> Path:
    """A file system path: a str or os.PathLike, not empty, without a NUL byte."""
    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise refusal(name, f"must be a path (got {type(value).__name__} {value!r:.60})")
    text = os.fspath(value)
    if not isinstance(text, str) or not text:
        raise refusal(name, f"must be a path, not empty (got {value!r:.60})")
    if "\x00" in text:
        raise refusal(name, f"a path cannot hold a NUL byte (got {text!r:.60})")
    return Path(text)


def read_text(file) -> str:
    """The text of a file, as UTF-8; a path that is no readable text file raises ConfigError
    naming it: missing, a folder, unreadable, or not UTF-8 text (a binary file)."""
    path = filesystem_path("path", file)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a file") from None
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror or error})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a text file (byte 0x{data[error.start]:02x} at offset {error.start} "
                          "is not UTF-8)") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: not a text file (it holds a NUL byte at offset {text.index(chr(0))})")
    return text


def read_yaml(path):
    """The document of a YAML file, loaded safely (nothing is evaluated as code); a file that
    cannot be read or parsed raises ConfigError naming the file (and the line of the mistake)."""
    text = read_text(path)
    path = Path(path)
    try:
        return load_yaml(text)
    except YamlValueError as error:
        raise ConfigError(f"{path}: malformed YAML: {error}") from None
    except yaml.YAMLError as error:
        line = mistake_line(text, error)
        raise ConfigError(f"{path}: malformed YAML{f' at line {line}' if line else ''}") from None
    except RecursionError:
        raise ConfigError(f"{path}: malformed YAML (nested too deeply)") from None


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
