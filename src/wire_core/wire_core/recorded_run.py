"""A recorded run re-run offline through a law: the recording's reference replayed sample by sample,
and the plant's parameters and faults changed at the ticks at which the run changed them.

The loop is ``simulation.Loop`` (the graph's order of events, so the recorded law re-run on a
recording gives its samples to the bit); ``ChangingPlant`` does what the plant node does with a
run-time parameter change between two ticks: the change applies from the next integration.
"""

from dataclasses import fields

import numpy as np

from .controller import Controller
from .dsp import Dsp, DspConfig
from .faults import PlantFaults
from .laws import ControlLaw
from .plant import PlantParameters, WirePlant
from .simulation import Loop, Trace


class RecordedReference:
    """The reference a recorded controller computed, one value per plant tick (held between its
    samples), standing in for ``Reference``: called at a sample time it gives the recorded value of
    that tick. Its stretches of equal values are the plateaus the metrics measure steps on
    (``metrics.TrackingMetrics``), none when a wave without plateaus was in use (``sine``: a sine
    or a triangle); ``frequency`` is the last one in use (the metrics' tail of the last period).
    A long run is given a stretch at a time: ``extend`` adds the values of the next ticks,
    ``forget`` drops those before a tick."""

    def __init__(self, values, tick: float, frequency: float, sine: bool = False):
        self.values = np.asarray(values, dtype=float)
        self.tick = float(tick)
        self.tick_ns = round(tick * 1e9)
        self.frequency = float(frequency)
        self.sine = sine
        self.first = 0   # the tick of values[0]

    def __call__(self, t: float) -> float:
        k = min(max(round(t * 1e9 / self.tick_ns) - self.first, 0), len(self.values) - 1)
        return float(self.values[k])

    def extend(self, values) -> None:
        self.values = np.concatenate([self.values, np.asarray(values, dtype=float)])

    def forget(self, tick: int) -> None:
        drop = min(max(tick - self.first, 0), len(self.values))
        self.values, self.first = self.values[drop:], self.first + drop


class ChangingPlant(WirePlant):
    """A WirePlant whose parameters and faults are replaced at given ticks: ``changes`` maps a tick
    to the (PlantParameters, PlantFaults) in effect from that tick's integration on."""

    def __init__(self, params: PlantParameters, changes: dict, tick: float, faults: PlantFaults):
        super().__init__(params, tick=tick, faults=faults)
        self.changes = changes   # the caller's: a run read as it goes adds the changes of ticks to come

    def step(self, command: float, previous_command: float | None = None, delay: float = 0.0):
        change = self.changes.get(self.ticks)
        if change is not None:
            self.params, self.faults = change
        return super().step(command, previous_command, delay)


STRETCH = 50_000   # ticks run at a time by ``rerun`` (10 s simulated): what it holds beyond its result


class Rerun:
    """``law`` alone from rest on a recorded run's reference, with the recorded plant, DSP and
    changes ({tick: (PlantParameters, PlantFaults)}), a stretch of ticks at a time: ``advance(values)``
    runs the ticks of the recorded reference's next ``values`` and returns their Trace, so a run
    read from its bag a batch at a time is re-run in memory bounded by the batch. ``changes`` is
    the caller's: it may add those of the ticks still to run."""

    def __init__(self, law: ControlLaw, tick: float, params: PlantParameters, faults: PlantFaults,
                 dsp: DspConfig, changes: dict):
        self.reference = RecordedReference([], tick, 1.0)
        self.changes = changes
        self.loop = Loop(ChangingPlant(params, changes, tick, faults), Dsp(dsp, tick),
                         Controller(law, self.reference))

    def advance(self, values) -> Trace:
        self.reference.forget(self.loop.ticks)
        self.reference.extend(values)
        return self.loop.run(len(values))


def rerun(law: ControlLaw, reference: RecordedReference, ticks: int, params: PlantParameters,
          faults: PlantFaults, dsp: DspConfig, changes: dict) -> Trace:
    """``law`` alone from rest on the whole recorded reference (``Rerun``, STRETCH ticks at a time,
    into the Trace's arrays allocated once)."""
    run = Rerun(law, reference.tick, params, faults, dsp, dict(changes))
    names = [spec.name for spec in fields(Trace)]
    columns = np.empty((len(names), ticks))
    for start in range(0, ticks, STRETCH):
        values = reference.values[start:min(start + STRETCH, ticks)]
        values = np.concatenate([values, np.full(min(STRETCH, ticks - start) - len(values), reference.values[-1])])
        part = run.advance(values)
        columns[:, start:start + len(part)] = [getattr(part, name) for name in names]
    return Trace(*columns)
