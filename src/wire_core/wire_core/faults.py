"""Faults to inject, as parameters (docs/faults.md).

At the DSP (``DspConfig.faults``, the bridge's ``faults.*`` parameters):
  - a position sensor that sticks (holds the value it read at ``sensor_start``), turns noisy
    (adds N(0, noise^2) to every sample from ``sensor_start``) or drops out (reads 0 from then on);
  - command messages lost with probability ``command_loss`` (as on a best-effort link): a lost
    sample's DAC keeps its previous code.
At the plant (``WirePlant(faults=...)``, the plant's ``faults.*`` parameters), during
[start, start + duration) (duration 0: to the end of the run):
  - extra wire slack: ``extra_backlash`` m added to the backlash;
  - a friction spike: ``friction_spike`` N added to the motor's Coulomb friction.
Random faults draw from generators seeded by ``seed``: a run is repeatable.
"""

from dataclasses import dataclass

from .validation import ConfigError, non_negative, one_of, seed

SENSOR_FAULTS = ("none", "stuck", "noise", "dropout")
CHANNELS = ("motor", "load")


@dataclass(frozen=True)
class DspFaults:
    sensor: str = "none"         # none | stuck | noise | dropout
    channel: str = "load"        # motor (m) | load (rad)
    sensor_start: float = 0.0    # s
    noise: float = 0.0           # standard deviation of the noise, in the channel's unit
    command_loss: float = 0.0    # probability that a sample's command is lost
    seed: int = 0

    def __post_init__(self):
        one_of("faults.sensor", self.sensor, SENSOR_FAULTS)
        one_of("faults.channel", self.channel, CHANNELS)
        non_negative("faults.sensor_start", self.sensor_start)
        non_negative("faults.noise", self.noise)
        if not 0.0 <= non_negative("faults.command_loss", self.command_loss) <= 1.0:
            raise ConfigError(f"faults.command_loss: must be in [0, 1] (got {self.command_loss!r})")
        seed("faults.seed", self.seed)

    @property
    def active(self) -> bool:
        return self.sensor != "none" or self.command_loss > 0.0


@dataclass(frozen=True)
class PlantFaults:
    extra_backlash: float = 0.0   # m added to the backlash (wire slack)
    friction_spike: float = 0.0   # N added to the motor's Coulomb friction
    start: float = 0.0            # s
    duration: float = 0.0         # s; 0 = to the end of the run

    def __post_init__(self):
        for name in ("extra_backlash", "friction_spike", "start", "duration"):
            non_negative(f"faults.{name}", getattr(self, name))

    @property
    def active(self) -> bool:
        return self.extra_backlash > 0.0 or self.friction_spike > 0.0

    def on_at(self, time: float) -> bool:
        """Whether the fault acts at ``time`` (s)."""
        return self.active and time >= self.start and (self.duration == 0.0 or time < self.start + self.duration)

    def applied(self, params):
        """The plant parameters while the fault acts."""
        return params.replace(backlash=params.backlash + self.extra_backlash,
                              coulomb_friction=params.coulomb_friction + self.friction_spike)
