"""The controller core: hosts the laws, switches between them on sample boundaries, saturates.

Life cycle of a law, as in ros2_control: *configured* (built and validated from its coefficient
file), *activated* at a sample boundary by ``reset`` from the current measurement, reference and
the last applied command, then *updated* once per sample. A switch requested between samples
(``request``, or a scheduled switch) takes effect at the next sample.

Bumpless transfer: the new law is reset from the last command (the first law of a run starts
from its configured rest state); whatever step remains between
the last command and the new law's first output (a law without state to absorb it, such as PD)
is carried as an offset that decays as exp(-t / bumpless_time_constant).

A law that fails at a sample (its reset or update raises, or its command is not a finite number:
a plug-in's bug, a diverging estimate) is marked failed with a one-line reason
(``ControllerOutput.failure``) and the same sample is taken by the last law that ran well,
activated bumplessly; with none, the command is 0 (the actuator's safe state) until a switch to
a good law. A failed law is refused by ``request`` until ``replace`` installs it again.
"""

from dataclasses import dataclass
import math
import time as wall

import numpy as np

from .laws import ControlLaw, Measurement
from .reference import Reference
from .validation import MAX_DURATION, TICK, ConfigError, within


@dataclass(frozen=True)
class ControllerOutput:
    command: float        # applied command, in [-limit, limit]
    reference: float      # rad
    saturated: bool
    law: str              # name of the law that produced the command
    sample_period: float  # s until the next sample (the active law's period)
    compute_time: float   # s of wall time the law's update took (not part of the simulation)
    failure: str = ""     # one line when a law failed at this sample (``Controller`` docstring)


def parse_schedule(text: str) -> list[tuple[float, str]]:
    """'1.0:hinf,2.0:smc' -> [(1.0, 'hinf'), (2.0, 'smc')], sorted by time. Two switches on the
    same 200 us tick are refused: the first would never run."""
    if not isinstance(text, str):
        raise ConfigError(f"switch: expected TIME:LAW items separated by commas (got {text!r})")
    schedule = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        when, _, name = item.partition(":")
        try:
            number = float(when)
        except ValueError:
            raise ConfigError(f"switch: expected TIME:LAW items separated by commas (got {item!r})") from None
        moment = within(f"switch: {item}: the time", number, 0.0, MAX_DURATION)   # nan, inf, -1 in its words
        if not name:
            raise ConfigError(f"switch: expected TIME:LAW items separated by commas (got {item!r})")
        schedule.append((moment, name))
    schedule.sort(key=lambda entry: entry[0])
    for (first, law), (second, other) in zip(schedule, schedule[1:]):
        if round(first / TICK) == round(second / TICK):
            raise ConfigError(f"switch: {first:g}:{law} and {second:g}:{other} fall on the same sample: "
                              f"{law} would never run")
    return schedule


class Controller:
    """Its scalar state is in two arrays that compiled code shares (``wire_core.node_ticks``):
    ``io`` = (bumpless offset, its decay per sample, last command, time of the next scheduled
    switch, limit, reference frequency, amplitude, offset) and ``counts`` = (samples, stamp of the
    last sample in ns, reference shape)."""

    def __init__(self, laws: ControlLaw | dict, reference: Reference, active: str | None = None,
                 schedule: list[tuple[float, str]] = (), limit: float = 1.0,
                 bumpless_time_constant: float = 0.02):
        self.laws = dict(laws) if isinstance(laws, dict) else {laws.name: laws}
        self.active = active or next(iter(self.laws))
        for name in [self.active] + [name for _, name in schedule]:
            self._known(name)
        self.io = np.zeros(8)
        self.counts = np.array([0, -1, 0], dtype=np.int64)
        self.reference = reference
        self.schedule = list(schedule)
        self.io[3] = self.schedule[0][0] if self.schedule else math.inf
        self.limit = limit
        self.bumpless_time_constant = bumpless_time_constant
        self._pending = self.active   # activated at the first sample
        self._resumed = False
        self.failed: dict[str, str] = {}    # law name -> why it failed
        self._good: list[str] = []          # laws that completed a sample, the most recent last
        self._steady = None                 # the compiled sample's law arguments (``steady``), once known

    def _scalar(index, doc):
        def get(self):
            return float(self.io[index])

        def set_(self, value):
            self.io[index] = value
        return property(get, set_, doc=doc)

    _offset = _scalar(0, "The bumpless offset added to the law's output.")
    _offset_decay = _scalar(1, "Its factor per sample, exp(-sample_period / bumpless_time_constant).")
    last_command = _scalar(2, "The last command sent.")
    limit = _scalar(4, "The command's saturation, +-limit.")
    del _scalar

    @property
    def samples(self) -> int:
        return int(self.counts[0])

    @samples.setter
    def samples(self, value: int) -> None:
        self.counts[0] = value

    @property
    def reference(self) -> Reference:
        return self._reference

    @reference.setter
    def reference(self, reference) -> None:
        """A ``Reference`` (compiled as ``reference_value``), or any callable of t (a recorded one:
        then every sample is interpreted, shape -1)."""
        self._reference = reference
        arguments = reference.arguments if isinstance(reference, Reference) else (-1, 0.0, 0.0, 0.0)
        shape, self.io[5], self.io[6], self.io[7] = arguments
        self.counts[2] = shape

    def steady(self):
        """The law arguments of ``node_ticks.controller_tick`` when the next sample may be taken by
        it (a LawForm law active since an earlier sample, no switch pending), else None. The
        scheduled switches' time is checked by the kernel (``io``)."""
        if self._steady is None:
            law = self.laws[self.active]
            ready = (self._pending is None and self.counts[0] > 0 and self.counts[2] >= 0
                     and self.active not in self.failed and self._good[-1:] == [self.active] and law.compiled
                     and law.x is not law._previous)
            if ready:
                f = law.form
                self._steady = (law._stored_A, f.B, f.C, f.D, f.F, f.G, f.S, f.T, f.eta, f.phi, f.hold_when_saturated,
                                f.delta_operator, law.x, law._previous, law._w, law.sample_period)
            else:
                self._steady = False
        return self._steady or None

    @property
    def law(self) -> ControlLaw:
        return self.laws[self.active]

    def _known(self, name: str) -> None:
        if name not in self.laws:
            raise ConfigError(f"law: unknown law {name!r} (loaded: {', '.join(sorted(self.laws))})")

    def request(self, name: str) -> None:
        """Switch to ``name`` at the next sample; raises ConfigError (and changes nothing) if
        unknown or failed."""
        self._known(name)
        self.refuse_failed(name)
        self._pending = name
        self._steady = None

    def refuse_failed(self, name: str) -> None:
        """ConfigError naming why, if ``name`` failed in this run (until ``replace`` installs it again)."""
        if name in self.failed:
            raise ConfigError(f"law: {self.failed[name]} (reload its file to use it again)")

    def resume(self, command: float) -> None:
        """Join a loop that is already running with ``command`` in effect (a controller restarted
        after a fault): the first sample activates the law bumplessly from it, as after a switch,
        instead of from rest."""
        self.last_command = float(command)
        self._pending = self.active
        self._resumed = True
        self._steady = None

    def replace(self, law: ControlLaw, name: str | None = None) -> None:
        """Install a reloaded law under ``name``; if it is the active one it is re-activated at the next sample."""
        name = name or law.name
        self.laws[name] = law
        self.failed.pop(name, None)
        if name == self.active:
            self._pending = name
        self._steady = None

    def sample(self, time: float, measurement: Measurement) -> ControllerOutput:
        """One sample at ``time`` (s): u = sat(law(r(t), measurement) + bumpless offset)."""
        news = []                                        # failures found at this sample
        self._steady = None
        while self.schedule and self.schedule[0][0] <= time:
            name = self.schedule.pop(0)[1]
            self.io[3] = self.schedule[0][0] if self.schedule else math.inf
            if name in self.failed:
                news.append(f"the switch to law {name} at t = {time:.4f} s is skipped: {self.failed[name]}")
            else:
                self._pending = name
        target = self.reference(time)
        started = wall.perf_counter()
        switched = self._pending is not None
        continuing = self.samples > 0 or self._resumed   # else: the first law starts from its rest state
        if switched:
            self.active, self._pending = self._pending, None
        raw = self._update(measurement, target, switched and continuing, news)
        fallback = self._fallback()
        if raw is None and fallback is not None:
            reported = bool(news)                           # a failure found now (not one said before)
            self.active, switched = fallback, True         # the last good law takes this sample
            raw = self._update(measurement, target, continuing, news)
            if raw is not None and reported:
                news.append(f"back to law {self.active} at t = {time:.4f} s")
        if raw is None:
            if news:
                news.append(f"command 0 (safe state) from t = {time:.4f} s until a switch to a good law")
            self._offset, self.last_command = 0.0, 0.0
            self.samples += 1
            return ControllerOutput(0.0, target, False, self.active, self.law.sample_period,
                                    wall.perf_counter() - started, "; ".join(news))
        compute_time = wall.perf_counter() - started
        if switched:
            bumpless = continuing and self.bumpless_time_constant > 0
            self._offset = self.last_command - raw if bumpless else 0.0
            self._offset_decay = math.exp(-self.law.sample_period / self.bumpless_time_constant) if bumpless else 0.0
        else:
            self._offset *= self._offset_decay
        wanted = raw + self._offset
        command = min(max(wanted, -self.limit), self.limit)
        try:
            self.law.track(command - self._offset)
        except Exception as error:                       # its state is suspect: the next sample falls back
            news.append(self._fail(f"track raised {type(error).__name__}: {error}"))
            fallback = self._fallback()
            news.append(f"law {fallback} takes over at the next sample" if fallback else
                        "command 0 (safe state) from the next sample until a switch to a good law")
            self._pending = self.active
        else:
            if not self._good or self._good[-1] != self.active:
                self._good = [name for name in self._good if name != self.active] + [self.active]
        self.last_command = command
        self.samples += 1
        return ControllerOutput(command, target, command != wanted, self.active, self.law.sample_period,
                                compute_time, "; ".join(news))

    def _fallback(self) -> str | None:
        """The last law that ran well, other than the active one, and not failed since."""
        return next((name for name in reversed(self._good) if name != self.active and name not in self.failed), None)

    def _fail(self, reason: str) -> str:
        self.failed[self.active] = message = f"law {self.active} failed: {reason}"
        return message

    def _update(self, measurement: Measurement, target: float, activate: bool, news: list) -> float | None:
        """The active law's reset (when ``activate``) and update; None, with the law marked failed
        and the reason added to ``news``, when either raises or the command is not finite (a failed
        law is not run again)."""
        if self.active in self.failed:
            return None
        try:
            if activate:
                self.law.reset(measurement, target, self.last_command)
            raw = float(self.law.update(measurement, target))
        except Exception as error:
            news.append(self._fail(f"{'reset or update' if activate else 'update'} raised "
                                   f"{type(error).__name__}: {error}"))
            return None
        if not math.isfinite(raw):
            news.append(self._fail(f"update returned {raw!r}, not a finite command"))
            return None
        return raw
