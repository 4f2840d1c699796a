"""Control laws and their YAML coefficient files.

A coefficient file::

    law: pd                 # a built-in law (a module of this package) or a plug-in law
    sample_period: 0.0002   # s, the period the coefficients were discretized for
    coefficients: {...}     # the law's schema (see each law's ``schema``)
    provenance: {...}       # optional: how the coefficients were obtained

A plug-in law is a ControlLaw subclass of another installed package, declared as an entry
point of the group ``wire_sim.laws`` (``NAME = "module:Class"``, docs/plugins.md), as
ros2_control finds controllers through pluginlib. Entry points are listed, not imported, until
a file names one: a broken plug-in fails then, in one line naming its package and law, and
never stops the other laws from loading.
"""

import hashlib
import importlib
from importlib.metadata import entry_points
from collections.abc import Mapping
import math
import numbers
from pathlib import Path
import pkgutil
import sys

from ..validation import ConfigError, read_yaml, sample_period
from .base import LAWS, Coefficient, ControlLaw, Measurement

for _module in pkgutil.iter_modules(__path__):  # every module of this package may define laws
    importlib.import_module(f"{__name__}.{_module.name}")
BUILT_IN = dict(LAWS)   # a plug-in never replaces one of these
FILE_KEYS = {"law", "sample_period", "coefficients", "provenance", "description"}
PLUGIN_GROUP = "wire_sim.laws"


def plugin_entry_points(name: str | None = None) -> list:
    """The installed entry points of plug-in laws (all, or those named ``name``), not imported;
    one with a built-in law's name is never used."""
    return [point for point in entry_points(group=PLUGIN_GROUP)
            if point.name not in BUILT_IN and (name is None or point.name == name)]


def known_laws() -> list[str]:
    """Names a coefficient file's ``law:`` may give: the built-in laws and the installed plug-ins."""
    return sorted(set(BUILT_IN) | {point.name for point in plugin_entry_points()})


def _one_line(error: BaseException) -> str:
    return f"{type(error).__name__}: {' '.join(str(error).split())}"


class PluginLaw:
    """The plug-in law ``name``, checked: its entry point loads a ControlLaw subclass of that
    name with a schema of Coefficients; ``build`` configures it and runs it through a trial
    sample, any failure a ConfigError naming the package, the entry point and the law."""

    def __init__(self, name: str, reload_code: bool = False):
        """``reload_code``: import the plug-in's module afresh (``reload`` of a file at run time:
        the law runs the package's code as it is now, not as it was at start-up)."""
        points = plugin_entry_points(name) if isinstance(name, str) else []
        if not points:
            raise ConfigError(f"law: unknown law {name!r} (known: {', '.join(known_laws())})")
        origins = [f"package {p.dist.name if p.dist else '?'}, entry point {p.name} = {p.value}" for p in points]
        if len(points) > 1:
            raise ConfigError(f"law: plug-in law {name!r} is declared more than once ({'; '.join(origins)})")
        self.origin = f"plug-in law {name!r} ({origins[0]})"
        try:
            if reload_code and points[0].module in sys.modules:
                importlib.reload(sys.modules[points[0].module])
            self.law_class = points[0].load()
        except Exception as error:   # whatever the package's import raises
            raise self.error(f"does not import: {_one_line(error)}") from None
        if not (isinstance(self.law_class, type) and issubclass(self.law_class, ControlLaw)):
            raise self.error(f"{points[0].value} is not a ControlLaw subclass")
        if self.law_class.__dict__.get("name") != name:
            raise self.error(f"the class's name is {getattr(self.law_class, 'name', None)!r}, not the entry point's")
        schema = getattr(self.law_class, "schema", None)
        if not (isinstance(schema, Mapping) and all(isinstance(c, Coefficient) for c in schema.values())):
            raise self.error("has no schema (a mapping of coefficient name to Coefficient)")

    def error(self, reason: str) -> ConfigError:
        return ConfigError(f"law: {self.origin}: {reason}")

    def build(self, coefficients: Mapping, period: float) -> ControlLaw:
        """A configured law, after a trial on a second instance: a sample from rest, then a
        reset (as at a switch) and another sample, each output a finite number."""
        law = self._stage("configure", lambda: self.law_class(coefficients, period))
        trial = self._stage("configure", lambda: self.law_class(coefficients, period))
        rest = Measurement(0.0, 0.0)
        for activate in (False, True):
            if activate:
                self._stage("reset", lambda: trial.reset(rest, 0.0, 0.0))
            output = self._stage("update", lambda: trial.update(rest, 0.0))
            if not isinstance(output, numbers.Real) or not math.isfinite(output):
                raise self.error(f"update returned {output!r} on a trial sample (must be a finite number)")
            self._stage("track", lambda: trial.track(min(max(float(output), -1.0), 1.0)))
        return law

    def _stage(self, method: str, call):
        try:
            return call()
        except ConfigError:   # a coefficient the schema refused: the file's error, not the package's
            raise
        except Exception as error:
            raise self.error(f"{method} raised {_one_line(error)}") from None


def build_law(document, source: str = "<memory>", reload_code: bool = False) -> ControlLaw:
    """A configured law from a parsed coefficient document; errors name the source and key.
    ``reload_code``: a plug-in law's module is imported afresh (PluginLaw)."""
    try:
        if not isinstance(document, dict):
            raise ConfigError("top level: must be a mapping with keys law, sample_period, coefficients")
        unknown = sorted(set(document) - FILE_KEYS)
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown key (expected {', '.join(sorted(FILE_KEYS))})")
        for key in ("law", "sample_period", "coefficients"):
            if key not in document:
                raise ConfigError(f"{key}: missing")
        name = document["law"]
        plugin = None if isinstance(name, str) and name in BUILT_IN else PluginLaw(name, reload_code)
        if not isinstance(document["coefficients"], dict):
            raise ConfigError("coefficients: must be a mapping")
        period = sample_period("sample_period", document["sample_period"])
        if plugin:
            return plugin.build(document["coefficients"], period)
        return BUILT_IN[name](document["coefficients"], period)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def load_law_file(path, reload_code: bool = False) -> ControlLaw:
    """Read and validate one coefficient file (yaml.safe_load: nothing is evaluated as code);
    ``reload_code``: a plug-in law's module is imported afresh. The law's ``source`` is the file
    and the sha256 of its bytes."""
    law = build_law(read_yaml(path), str(path), reload_code)
    law.source = (Path(path), hashlib.sha256(Path(path).read_bytes()).hexdigest())
    return law


__all__ = ["Coefficient", "ControlLaw", "LAWS", "Measurement", "PLUGIN_GROUP", "build_law", "known_laws",
           "load_law_file"]
