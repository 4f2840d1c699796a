"""ROS parameters from the core's configuration dataclasses, validated by the core itself."""

from dataclasses import fields, is_dataclass, replace
import sys

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException

from wire_core.validation import ConfigError


def declare_config(node, defaults, prefix: str = "", ranges: dict | None = None):
    """Declare one parameter per field of ``defaults`` (nested dataclasses as ``prefix.field``)
    and return a new instance built from their values; the dataclass validates it.

    ``ranges`` maps parameter names to (low, high): a FloatingPointRange in the descriptor,
    which the parameter services enforce on every later set. A field with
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
        try:
            value = node.declare_parameter(name, default, descriptor).value
        except InvalidParameterValueException:
            low, high = ranges[name]
            given = node._parameter_overrides[name].value
            raise ConfigError(f"{name}: must be in [{low:g}, {high:g}] (got {given!r})") from None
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


def _coerce(name, value, default):
    """Accept an int for a float parameter; refuse any other change of type."""
    if isinstance(default, bool) or isinstance(value, bool):
        if type(value) is not type(default):
            raise ConfigError(f"{name}: must be a boolean (got {value!r})")
        return value
    if isinstance(default, float) and isinstance(value, int):
        return float(value)
    if isinstance(default, (int, float)) and not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: must be a number (got {value!r})")
    if isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"{name}: must be a string (got {value!r})")
    return value


def refuse(node_name: str, error: Exception) -> None:
    """Print the one-line reason a node cannot start and exit with status 2."""
    print(f"{node_name}: {error}", file=sys.stderr, flush=True)
    sys.exit(2)
