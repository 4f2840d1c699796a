"""The controller core: hosts the laws, switches between them on sample boundaries, saturates.

Life cycle of a law, as in ros2_control: *configured* (built and validated from its coefficient
file), *activated* at a sample boundary by ``reset`` from the current measurement, reference and
the last applied command, then *updated* once per sample. A switch requested between samples
(``request``, or a scheduled switch) takes effect at the next sample.

Bumpless transfer: the new law is reset from the last command (the first law of a run starts
from its configured rest state); whatever step remains between
the last command and the new law's first output (a law without state to absorb it, such as PD)
is carried as an offset that decays as exp(-t / bumpless_time_constant).
"""

from dataclasses import dataclass
import math
import time as wall

from .laws import ControlLaw, Measurement
from .reference import Reference
from .validation import ConfigError, non_negative


@dataclass(frozen=True)
class ControllerOutput:
    command: float        # applied command, in [-limit, limit]
    reference: float      # rad
    saturated: bool
    law: str              # name of the law that produced the command
    sample_period: float  # s until the next sample (the active law's period)
    compute_time: float   # s of wall time the law's update took (not part of the simulation)


def parse_schedule(text: str) -> list[tuple[float, str]]:
    """'1.0:hinf,2.0:smc' -> [(1.0, 'hinf'), (2.0, 'smc')], sorted by time."""
    schedule = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        when, _, name = item.partition(":")
        try:
            moment = non_negative("switch", float(when))
        except ValueError:
            raise ConfigError(f"switch: expected TIME:LAW items separated by commas (got {item!r})") from None
        if not name:
            raise ConfigError(f"switch: expected TIME:LAW items separated by commas (got {item!r})")
        schedule.append((moment, name))
    return sorted(schedule, key=lambda entry: entry[0])


class Controller:
    def __init__(self, laws: ControlLaw | dict, reference: Reference, active: str | None = None,
                 schedule: list[tuple[float, str]] = (), limit: float = 1.0,
                 bumpless_time_constant: float = 0.02):
        self.laws = dict(laws) if isinstance(laws, dict) else {laws.name: laws}
        self.active = active or next(iter(self.laws))
        for name in [self.active] + [name for _, name in schedule]:
            self._known(name)
        self.reference = reference
        self.schedule = list(schedule)
        self.limit = limit
        self.bumpless_time_constant = bumpless_time_constant
        self.last_command = 0.0
        self.samples = 0
        self._pending = self.active   # activated at the first sample
        self._offset = 0.0
        self._offset_decay = 0.0
        self._resumed = False

    @property
    def law(self) -> ControlLaw:
        return self.laws[self.active]

    def _known(self, name: str) -> None:
        if name not in self.laws:
            raise ConfigError(f"law: unknown law {name!r} (loaded: {', '.join(sorted(self.laws))})")

    def request(self, name: str) -> None:
        """Switch to ``name`` at the next sample; raises ConfigError (and changes nothing) if unknown."""
        self._known(name)
        self._pending = name

    def resume(self, command: float) -> None:
        """Join a loop that is already running with ``command`` in effect (a controller restarted
        after a fault): the first sample activates the law bumplessly from it, as after a switch,
        instead of from rest."""
        self.last_command = float(command)
        self._pending = self.active
        self._resumed = True

    def replace(self, law: ControlLaw, name: str | None = None) -> None:
        """Install a reloaded law under ``name``; if it is the active one it is re-activated at the next sample."""
        name = name or law.name
        self.laws[name] = law
        if name == self.active:
            self._pending = name

    def sample(self, time: float, measurement: Measurement) -> ControllerOutput:
        """One sample at ``time`` (s): u = sat(law(r(t), measurement) + bumpless offset)."""
        while self.schedule and self.schedule[0][0] <= time:
            self._pending = self.schedule.pop(0)[1]
        target = self.reference(time)
        started = wall.perf_counter()
        switched = self._pending is not None
        continuing = self.samples > 0 or self._resumed   # else: the first law starts from its rest state
        if switched:
            self.active, self._pending = self._pending, None
            if continuing:
                self.law.reset(measurement, target, self.last_command)
        raw = self.law.update(measurement, target)
        compute_time = wall.perf_counter() - started
        if switched:
            bumpless = continuing and self.bumpless_time_constant > 0
            self._offset = self.last_command - raw if bumpless else 0.0
            self._offset_decay = math.exp(-self.law.sample_period / self.bumpless_time_constant) if bumpless else 0.0
        else:
            self._offset *= self._offset_decay
        wanted = raw + self._offset
        command = min(max(wanted, -self.limit), self.limit)
        self.law.track(command - self._offset)
        self.last_command = command
        self.samples += 1
        return ControllerOutput(command, target, command != wanted, self.active, self.law.sample_period,
                                compute_time)
