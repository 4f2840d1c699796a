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
    that tick. ``plateaus`` are its constant stretches (what the metrics measure steps on), none
    when a wave without plateaus was in use (``sine``: a sine or a triangle); ``frequency`` is the
    last one in use (the metrics' tail of the last period)."""

    def __init__(self, values, tick: float, frequency: float, sine: bool = False):
        self.values = np.asarray(values, dtype=float)
        self.tick = float(tick)
        self.tick_ns = round(tick * 1e9)
        self.frequency = float(frequency)
        self.sine = sine

    def __call__(self, t: float) -> float:
        k = min(max(round(t * 1e9 / self.tick_ns), 0), len(self.values) - 1)
        return float(self.values[k])

    def plateaus(self, duration: float) -> list[tuple[float, float, float]]:
        """(start, end, level) of each stretch of equal values, times as the recorded stamps give them."""
        if self.sine or not len(self.values):
            return []
        edges = [0, *(np.flatnonzero(np.diff(self.values)) + 1)]
        ends = [*edges[1:], None]
        return [(k * self.tick_ns * 1e-9, duration if end is None else end * self.tick_ns * 1e-9,
                 float(self.values[k])) for k, end in zip(edges, ends)]


class ChangingPlant(WirePlant):
    """A WirePlant whose parameters and faults are replaced at given ticks: ``changes`` maps a tick
    to the (PlantParameters, PlantFaults) in effect from that tick's integration on."""

    def __init__(self, params: PlantParameters, changes: dict, tick: float, faults: PlantFaults):
        super().__init__(params, tick=tick, faults=faults)
        self.changes = dict(changes)

    def step(self, command: float, previous_command: float | None = None, delay: float = 0.0):
        change = self.changes.get(self.ticks)
        if change is not None:
            self.params, self.faults = change
        return super().step(command, previous_command, delay)


STRETCH = 50_000   # ticks run at a time by ``rerun`` (10 s simulated): what it holds beyond its result


def rerun(law: ControlLaw, reference: RecordedReference, ticks: int, params: PlantParameters,
          faults: PlantFaults, dsp: DspConfig, changes: dict, progress=None) -> Trace:
    """``law`` alone from rest on the recorded reference, with the recorded plant, DSP and changes;
    run STRETCH ticks at a time into the Trace's arrays, allocated once; ``progress(done, ticks)``
    after each stretch."""
    plant = ChangingPlant(params, changes, reference.tick, faults)
    loop = Loop(plant, Dsp(dsp, reference.tick), Controller(law, reference))
    names = [spec.name for spec in fields(Trace)]
    columns = np.empty((len(names), ticks))
    for start in range(0, ticks, STRETCH):
        part = loop.run(min(STRETCH, ticks - start))
        columns[:, start:start + len(part)] = [getattr(part, name) for name in names]
        if progress:
            progress(start + len(part), ticks)
    return Trace(*columns)
