"""The one interface every control law implements, and the coefficient schema checks.

Life cycle, as in ros2_control: a law is *configured* from a coefficient file
(construction validates every coefficient), *activated* by ``reset`` from the current
measurement and the last applied command (bumpless), then *updated* once per sample.
"""

from dataclasses import dataclass
from typing import ClassVar, Mapping

import numpy as np

from ..validation import ConfigError


@dataclass(frozen=True)
class Measurement:
    """What the DSP hands the law at a sample: motor position (m), output angle (rad)."""

    motor_position: float
    load_angle: float


@dataclass(frozen=True)
class Coefficient:
    """Schema of one coefficient: its shape (() for a scalar) and an optional lower bound."""

    shape: tuple = ()
    minimum: float | None = None
    strict: bool = False  # True: value must be > minimum, False: >= minimum
    doc: str = ""

    def check(self, name: str, value) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}: must be numeric (got {value!r})") from None
        if array.shape != tuple(self.shape):
            raise ConfigError(f"{name}: must have shape {tuple(self.shape)} (got {array.shape})")
        if not np.all(np.isfinite(array)):
            raise ConfigError(f"{name}: must be finite (got {value!r})")
        if self.minimum is not None:
            bad = array <= self.minimum if self.strict else array < self.minimum
            if np.any(bad):
                relation = ">" if self.strict else ">="
                raise ConfigError(f"{name}: must be {relation} {self.minimum:g} (got {value!r})")
        return array


LAWS: dict = {}  # law name -> class; filled by ControlLaw subclasses that set ``name``


class ControlLaw:
    """Base of every law: a discrete system run at ``sample_period``.

    A subclass that sets ``name`` registers itself in LAWS, so a new law is one new module.
    """

    name: ClassVar[str]
    schema: ClassVar[Mapping[str, Coefficient]]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__:
            LAWS[cls.name] = cls

    def __init__(self, coefficients: Mapping, sample_period: float):
        self.sample_period = float(sample_period)
        unknown = sorted(set(coefficients) - set(self.schema))
        if unknown:
            raise ConfigError(f"coefficients.{unknown[0]}: unknown coefficient for law {self.name} "
                              f"(expected {', '.join(self.schema)})")
        missing = [key for key in self.schema if key not in coefficients]
        if missing:
            raise ConfigError(f"coefficients.{missing[0]}: missing for law {self.name}")
        self.coefficients = {key: spec.check(f"coefficients.{key}", coefficients[key])
                             for key, spec in self.schema.items()}
        self.configure(**{key: (float(v) if v.ndim == 0 else v) for key, v in self.coefficients.items()})

    def configure(self, **coefficients) -> None:
        """Build the law's discrete-time realization from validated coefficients."""
        raise NotImplementedError

    def reset(self, measurement: Measurement, reference: float, command: float) -> None:
        """Set the internal state so that the next update continues from ``command`` (bumpless)."""
        raise NotImplementedError

    def update(self, measurement: Measurement, reference: float) -> float:
        """One sample: the command before saturation."""
        raise NotImplementedError

    def linear_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the law in its linear region, discrete at ``sample_period``:
        x+ = A x + B [r, y_m, y],  u = C x + D [r, y_m, y] (reference rad, motor position m, angle rad)."""
        raise NotImplementedError

    def track(self, applied: float) -> None:
        """Anti-windup hook: the command actually applied after saturation. Default: nothing to do."""
