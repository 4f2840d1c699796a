"""ROS parameters from the core's configuration dataclasses, validated by the core itself, and
refused in the project's words (``NAME: reason (got VALUE)``) at start-up and at run time alike."""

import array
from dataclasses import fields, is_dataclass, replace
import os
from pathlib import Path
import sys

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from wire_core.validation import ConfigError, within


def config_dir() -> Path:
    """The project's config/ folder: $WIRE_SIM_CONFIG (set by setup.bash), else ./config."""
    return Path(os.environ.get("WIRE_SIM_CONFIG", "config")).resolve()


def config_path(value: str) -> Path:
    """A path parameter's folder or file: as given when absolute, else inside the project's config
    folder (``controllers`` is config_dir()/controllers from any working directory, as the shipped
    parameter file means it; ROS itself resolves nothing)."""
    return config_dir() / value


def declare_config(node, defaults, prefix: str = "", ranges: dict | None = None):
    """Declare one parameter per field of ``defaults`` (nested dataclasses as ``prefix.field``)
    and return a new instance built from their values; the dataclass validates it.

    ``ranges`` maps parameter names to (low, high): a FloatingPointRange in the descriptor,
    checked at start-up and on every later set (OneLineRefusals, in the core's words). A field with
    ``metadata={"parameter": False}`` is not exposed.
    """
    ranges = ranges or {}
    changes = {}
    for spec in fields(defaults):
        if not spec.metadata.get("parameter", True):
            continue
        name, default = prefix + spec.name, getattr(defaults, spec.name)
        if is_dataclass(default):
            changes[spec.name] = declare_config(node, default, name + ".", ranges)
            continue
        descriptor = ParameterDescriptor(description=spec.metadata.get("doc", ""), dynamic_typing=True)
        if name in ranges:
            low, high = ranges[name]
            descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
        value = node.declare_parameter(name, default, descriptor).value
        changes[spec.name] = _coerce(name, value, default)
    try:
        return replace(defaults, **changes)
    except ConfigError as error:
        message = str(error)
        raise ConfigError(message if message.startswith(prefix) else prefix + message) from None


def config_with(config, changes: dict, prefix: str = ""):
    """A copy of ``config`` with parameters ``{name: value}`` applied (nested names ``a.b``); validated."""
    direct, nested = {}, {}
    for name, value in changes.items():
        head, _, rest = name.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[head] = _coerce(prefix + head, value, getattr(config, head))
    for head, inner in nested.items():
        direct[head] = config_with(getattr(config, head), inner, f"{prefix}{head}.")
    try:
        return replace(config, **direct)
    except ConfigError as error:
        message = str(error)
        raise ConfigError(message if message.startswith(prefix) else prefix + message) from None


def shown(value) -> str:
    """A parameter's value as its file gave it: rclpy holds a list of numbers as an array.array."""
    return repr(value.tolist() if isinstance(value, array.array) else value)


def _coerce(name, value, default):
    """Accept an int for a float parameter; refuse any other change of type."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: must be true or false (got {shown(value)})")
        return value
    if isinstance(value, bool):
        raise ConfigError(f"{name}: must be a {'number' if isinstance(default, (int, float)) else 'string'} "
                          f"(got {shown(value)})")
    if isinstance(default, float) and isinstance(value, int):
        return float(value)
    if isinstance(default, (int, float)) and not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: must be a number (got {shown(value)})")
    if isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"{name}: must be a string (got {shown(value)})")
    return value


TYPE_WORDS = {Parameter.Type.BOOL: "true or false", Parameter.Type.INTEGER: "a whole number",
              Parameter.Type.DOUBLE: "a floating-point number", Parameter.Type.STRING: "a string"}


def check_type(parameter: Parameter, expected: Parameter.Type) -> None:
    """Raise ConfigError unless a statically typed parameter gets a value of its type (ROS's
    rule: 5 is no floating-point number, 5.0 is)."""
    if parameter.type_ != expected:
        words = TYPE_WORDS.get(expected, f"of type {expected.name.lower()}")
        raise ConfigError(f"{parameter.name}: must be {words} (got {shown(parameter.value)})")


def check_range(parameter: Parameter, descriptor: ParameterDescriptor) -> None:
    """Raise ConfigError, in validation.within's words (the core's), if a number is outside the
    descriptor's FloatingPointRange (an int counts as the float it stands for)."""
    if descriptor.floating_point_range and parameter.type_ in (Parameter.Type.INTEGER, Parameter.Type.DOUBLE):
        span = descriptor.floating_point_range[0]
        within(parameter.name, float(parameter.value), span.from_value, span.to_value)


class OneLineRefusals:
    """For a node class (listed before it: a LockstepNode, the recorder): every refusal of a
    parameter, at start-up and at run time, in the project's words, ``NAME: reason (got VALUE)``.

    rclpy checks a few things before the node's own callbacks see a value, and words them its
    way: an undeclared name ("Invalid access to undeclared parameter(s): []"), a value outside
    the descriptor's range ("Parameter NAME out of range Min: ..."), a value of another type for
    a statically typed parameter (a traceback at start-up, "Wrong parameter type ..." at run
    time). They are checked here first, with the messages start-up gives: ``NAME: unknown
    parameter``, ``NAME: fixed at start-up``, ``NAME: must be in [LOW, HIGH] (got
    VALUE)``, ``NAME: must be a string (got 5)``. The descriptors keep their ranges (tools read
    them). Both parameter services, set_parameters and set_parameters_atomically, call
    ``set_parameters_atomically``; every node's declaration calls ``declare_parameter``. A
    parameter outside RUN_TIME is fixed at start-up (``fixed_refusal``), and one given to the node
    that it does not declare is refused (``refuse_unknown_overrides``)."""

    RUN_TIME: tuple = ()   # parameter names, or prefixes ending in "." (e.g. "faults.")

    def fixed_refusal(self, parameters) -> SetParametersResult | None:
        """The refusal of a change to a parameter outside RUN_TIME (None: every one may change)."""
        for parameter in parameters:
            name = parameter.name
            if name != "use_sim_time" and not any(name == allowed or (allowed.endswith(".") and name.startswith(allowed))
                                                  for allowed in self.RUN_TIME):
                return SetParametersResult(successful=False, reason=f"{name}: fixed at start-up")
        return None

    def refuse_unknown_overrides(self) -> None:
        """A parameter given to this node that it does not declare is a mistake: refuse it."""
        unknown = sorted(set(self._parameter_overrides) - set(self._parameters))
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown parameter")

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        given = None if ignore_override else self._parameter_overrides.get(name)
        if given is not None:   # a ConfigError here stops the node with one line (runtime.run)
            if descriptor is None or not descriptor.dynamic_typing:
                check_type(given, Parameter.Type.from_parameter_value(value))
            if descriptor is not None:
                check_range(given, descriptor)
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def set_parameters_atomically(self, parameter_list) -> SetParametersResult:
        unknown = [parameter.name for parameter in parameter_list if not self.has_parameter(parameter.name)]
        if unknown:
            return SetParametersResult(successful=False, reason=f"{unknown[0]}: unknown parameter")
        refusal = self.fixed_refusal(parameter_list)
        if refusal:
            return refusal
        try:
            for parameter in parameter_list:
                descriptor = self.describe_parameter(parameter.name)
                if not descriptor.dynamic_typing:
                    check_type(parameter, Parameter.Type(descriptor.type))
                check_range(parameter, descriptor)
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return super().set_parameters_atomically(parameter_list)


def refuse(node_name: str, error: Exception) -> None:
    """Print the one-line reason a node cannot start and exit with status 2."""
    print(f"{node_name}: {error}", file=sys.stderr, flush=True)
    sys.exit(2)
