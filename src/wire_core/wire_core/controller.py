"""The controller core: runs the active law on its samples, saturates, feeds back the applied command."""

from dataclasses import dataclass

from .laws import ControlLaw, Measurement
from .reference import Reference


@dataclass(frozen=True)
class ControllerOutput:
    command: float      # applied command, in [-limit, limit]
    reference: float    # rad
    saturated: bool


class Controller:
    """Life cycle per law: activated with ``reset`` at its first sample, then ``update`` each sample."""

    def __init__(self, law: ControlLaw, reference: Reference, limit: float = 1.0):
        self.law = law
        self.reference = reference
        self.limit = limit
        self.last_command = 0.0
        self.samples = 0
        self._active = False

    def sample(self, time: float, measurement: Measurement) -> ControllerOutput:
        """One sample at ``time`` (s): u = sat(law(r(t), measurement)); the law learns the saturated u."""
        target = self.reference(time)
        if not self._active:
            self.law.reset(measurement, target, self.last_command)
            self._active = True
        raw = self.law.update(measurement, target)
        command = min(max(raw, -self.limit), self.limit)
        self.law.track(command)
        self.last_command = command
        self.samples += 1
        return ControllerOutput(command, target, command != raw)
