"""The identification experiment's law (paper section 2; docs/identification.md): a low-bandwidth
stabilizing law with an excitation added at the actuator input (``excitation.ExcitedLaw``).

Its coefficient file::

    law: identify
    sample_period: 0.0002
    coefficients:
      stabilizer: {law: pd, coefficients: {kp: 1.0, ...}}   # any law, at the same sample period
      excitation: {shape: multisine, f0: 2.0, ...}          # chirp, multisine or prbs and its fields
      start: 0.1                                            # s of the stabilizer alone first

The excitation r_k of the k-th sample since the law started is deterministic: ``excitation``
gives it for a recorded run from this file and the law's first tick.
"""

import copy
from dataclasses import fields

from .. import excitation as signals   # imports .laws: its names are read at call time
from ..validation import ConfigError, non_negative
from .base import ControlLaw, Measurement

SHAPES = ("chirp", "multisine", "prbs")
KEYS = ("stabilizer", "excitation", "start")


def excitation_signal(document):
    """The signal of an ``excitation`` mapping ({shape: NAME, FIELD: value, ...}); errors name
    ``excitation.FIELD``."""
    if not isinstance(document, dict):
        raise ConfigError(f"excitation: must be a mapping with a shape ({', '.join(SHAPES)}) and its fields")
    shape = document.get("shape")
    if shape not in SHAPES:
        raise ConfigError(f"excitation.shape: must be one of {', '.join(SHAPES)} (got {shape!r})")
    signal = getattr(signals, shape.capitalize())
    names = [f.name for f in fields(signal)]
    unknown = sorted(set(document) - {"shape", *names})
    if unknown:
        raise ConfigError(f"excitation.{unknown[0]}: unknown field of a {shape} (expected {', '.join(names)})")
    return signal(**{key: value for key, value in document.items() if key != "shape"})


class IdentifyLaw(ControlLaw):
    """u_k = stabilizer(reference, measurement)_k + r_k, r = 0 for the first ``start`` s and
    after the excitation's last sample. Its linear model is the stabilizer's: r is an input
    from outside the loop."""

    name = "identify"

    def __init__(self, coefficients, sample_period: float):
        from . import build_law    # the package is importing this module
        self.sample_period = float(sample_period)
        unknown = sorted(set(coefficients) - set(KEYS))
        if unknown:
            raise ConfigError(f"coefficients.{unknown[0]}: unknown coefficient for law identify "
                              f"(expected {', '.join(KEYS)})")
        for key in KEYS[:2]:
            if key not in coefficients:
                raise ConfigError(f"coefficients.{key}: missing for law identify")
        stabilizer = coefficients["stabilizer"]
        if not isinstance(stabilizer, dict) or stabilizer.get("law") == self.name:
            raise ConfigError("coefficients.stabilizer: must be a mapping {law: NAME, coefficients: {...}} "
                              "of another law")
        self.stabilizer = build_law({"sample_period": self.sample_period, **stabilizer}, "coefficients.stabilizer")
        if self.stabilizer.sample_period != self.sample_period:
            raise ConfigError(f"coefficients.stabilizer.sample_period: must be the law's {self.sample_period:g} s")
        self.start = non_negative("coefficients.start", coefficients.get("start", 0.0))
        try:
            self.signal = excitation_signal(coefficients["excitation"])
            self.table = signals.ExcitationTable.of(self.signal, self.start, self.sample_period)
        except ConfigError as error:
            raise ConfigError(f"coefficients.{error}") from None
        self.excitation = self.table.samples()
        self.coefficients = dict(coefficients)
        self._excited = signals.ExcitedLaw(self.stabilizer, self.excitation)

    def reset(self, measurement: Measurement, reference: float, command: float) -> None:
        self._excited.reset(measurement, reference, command)

    def update(self, measurement: Measurement, reference: float) -> float:
        return self._excited.update(measurement, reference)

    def track(self, applied: float) -> None:
        self._excited.track(applied)

    def linear_model(self):
        return self.stabilizer.linear_model()

    @property
    def loop_compiled(self) -> bool:
        return self.stabilizer.compiled

    @property
    def loop_parts(self) -> tuple:
        """The stabilizer's LawForm and r_k: the compiled offline loop adds r_k as ExcitedLaw does."""
        return self.stabilizer.compiled_form, self.excitation

    def generated_parts(self):
        """The stabilizer's LawForm and the excitation table (the C adds r_k as ExcitedLaw does)."""
        return self.stabilizer.generated_parts()[0], self.table

    def realized(self, realization: str) -> "IdentifyLaw":
        """The law with its stabilizer in another realization (ControlLaw.realized)."""
        law = copy.copy(self)
        law.stabilizer = self.stabilizer.realized(realization)
        law._excited = signals.ExcitedLaw(law.stabilizer, self.excitation)
        return law
