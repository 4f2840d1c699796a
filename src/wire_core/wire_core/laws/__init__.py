"""Control laws and their YAML coefficient files.

A coefficient file::

    law: pd                 # a name in LAWS
    sample_period: 0.0002   # s, the period the coefficients were discretized for
    coefficients: {...}     # the law's schema (see each law's ``schema``)
    provenance: {...}       # optional: how the coefficients were obtained
"""

import importlib
import pkgutil

from ..validation import ConfigError, positive, read_yaml
from .base import LAWS, Coefficient, ControlLaw, Measurement

for _module in pkgutil.iter_modules(__path__):  # every module of this package may define laws
    importlib.import_module(f"{__name__}.{_module.name}")
FILE_KEYS = {"law", "sample_period", "coefficients", "provenance", "description"}


def build_law(document, source: str = "<memory>") -> ControlLaw:
    """A configured law from a parsed coefficient document; errors name the source and key."""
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
        if name not in LAWS:
            raise ConfigError(f"law: unknown law {name!r} (known: {', '.join(sorted(LAWS))})")
        if not isinstance(document["coefficients"], dict):
            raise ConfigError("coefficients: must be a mapping")
        period = positive("sample_period", document["sample_period"])
        return LAWS[name](document["coefficients"], period)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def load_law_file(path) -> ControlLaw:
    """Read and validate one coefficient file (yaml.safe_load: nothing is evaluated as code)."""
    return build_law(read_yaml(path), str(path))


__all__ = ["Coefficient", "ControlLaw", "LAWS", "Measurement", "build_law", "load_law_file"]
