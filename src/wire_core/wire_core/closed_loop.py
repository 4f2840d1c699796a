"""The offline closed loop compiled in one piece: plant, DSP emulation and one law, tick by tick.

The same kernels as the step-by-step loop (``simulation.simulate``, which mirrors the ROS graph):
``plant.plant_tick``, ``dsp.read_code`` (the sensors' imperfections, from the draws of
``DspConfig.run_draws``) / ``dac_code`` / ``pwm_command``, ``reference_value`` and the law's
``LawForm`` through ``law_output`` / ``law_advance``, with the excitation r_k of an identification
law added as ``excitation.ExcitedLaw`` adds it; so a run gives the same samples to the bit (tested),
without the interpreter between them. One law is active from rest for the whole run (no switching:
that is the controller's job in the graph and in ``simulate``).

``run_many`` runs a batch of plants (one parameter vector each) with the same law and reference,
the plants spread over the cores (numba ``prange``); it keeps the output angle and the command
and reference and command per tick, what the metrics need.
"""

from dataclasses import dataclass

import numpy as np
from .jit import njit, prange

from .dsp import DRAWS, DspConfig, dac_code, pwm_command, read_code
from .laws import ControlLaw
from .laws.base import NUMBER_TYPES, law_advance, law_output
from .plant import (MAX_EVENTS_PER_SUBSTEP, PlantParameters, actuator_force, plant_tick,
                    tick_intervals, tick_tables, wire_force)
from .reference import Reference, reference_value
from .simulation import Trace
from .validation import ConfigError, whole_multiple

COLUMNS = 9  # Trace's columns: time, positions (2), velocities (2), efforts (2), reference, command


@dataclass(frozen=True)
class LoopSetup:
    """Everything but the plant parameters, as the compiled loop takes it."""

    law: tuple        # LawForm arrays and scalars, in law_output / law_advance order
    excitation: np.ndarray | None   # r_k of the k-th sample (ExcitedLaw), in the law's precision
    dsp: tuple        # sample ticks, output delay, ADC channels and codes, imperfections, DAC codes
    sensors: DspConfig   # whose draws a run takes (DspConfig.run_draws)
    reference: tuple  # reference_value's arguments
    tick: float
    tick_ns: int
    substeps: int
    intervals: tuple  # plant.tick_intervals of a sample tick
    limit: float      # in the law's precision

    @classmethod
    def of(cls, law: ControlLaw, reference: Reference, dsp: DspConfig | None = None,
           tick: float = 200e-6, substeps: int = 1, limit: float = 1.0, precision: str = "double") -> "LoopSetup":
        """``precision``: the law's arithmetic (LawForm.kernel_arguments), "double" or the DSP's
        32-bit "float" (its measurements, state, command and limit rounded to float32; the plant
        and the DSP emulation stay in double)."""
        dsp = (dsp or DspConfig()).replace(sample_period=law.sample_period)
        if dsp.not_compiled:
            raise ConfigError(f"{dsp.not_compiled}; use simulation.simulate")
        f, excitation = law.loop_parts
        if excitation is not None and precision != "double":
            raise ConfigError(f"precision: law {law.name}'s excitation runs in double in the compiled loop; "
                              "its generated C runs in float (sil.GeneratedLaw, --sil)")
        dac_zero = 1 << (dsp.dac_bits - 1)
        arguments = f.kernel_arguments(precision)
        return cls(law=arguments, excitation=excitation, sensors=dsp,
                   dsp=(whole_multiple("sample_period", dsp.sample_period, tick), dsp.output_delay,
                        *dsp.adc_tables, dsp.imperfections, dac_zero, 2 * dac_zero - 1),
                   reference=reference.arguments, tick=float(tick), tick_ns=round(tick * 1e9),
                   substeps=substeps, intervals=tick_intervals(tick, substeps, dsp.output_delay),
                   limit=NUMBER_TYPES[precision](limit))

    def arguments(self, ticks: int) -> tuple:
        """The compiled loop's arguments for a run of ``ticks``: with r_k and the sensors' draws of
        each of its samples (r_k 0 after the excitation's end, as ExcitedLaw adds)."""
        samples = -(-ticks // self.dsp[0])
        excitation = np.zeros(samples, dtype=self.law[2].dtype)
        if self.excitation is not None:
            excitation[:min(samples, len(self.excitation))] = self.excitation[:samples]
        return (*self.law, excitation, self.excitation is not None, *self.dsp, self.sensors.run_draws(samples),
                *self.reference, self.tick, self.tick_ns, self.substeps, *self.intervals, self.limit,
                MAX_EVENTS_PER_SUBSTEP)


@njit(cache=True)
def _run(p, k_t, ticks, rows, A, B, C, D, F, G, S, T, eta, phi, hold, delta, excitation, excited,
         sample_ticks, delay, channels, codes, imperfections, dac_zero, dac_top, draws,
         shape, frequency, amplitude, offset, tick, tick_ns, substeps, h, early, late, limit, max_events):
    """The loop of ``simulation.simulate`` for one plant (p: PlantParameters.vector, k_t in
    rad/m). rows: (ticks, COLUMNS) for the whole Trace, or (ticks, 3) for (angle, reference,
    command) only; ``excited``: u = u_law + r_k (``excitation[k]``), the law's state advanced with
    the applied command less r_k (ExcitedLaw.track). Returns False on Zeno-like switching."""
    tables = tick_tables(p, h, early, late)   # a tick without a sample has no split: tables[0]
    x = (0.0, 0.0, 0.0, 0.0)
    state = np.zeros_like(C)     # the law's arrays in its precision (LoopSetup.of)
    advanced = np.empty_like(C)
    w = np.zeros_like(D)
    applied = 0.0            # the PWM command the plant applies now
    reference = command = 0.0
    next_sample = sample = 0
    drift_state = np.full(2, np.nan)             # Dsp.drift_state
    counts = np.zeros(DRAWS + 2, dtype=np.int64)   # Dsp.counts' indexes of the sensors' next draws
    full = rows.shape[1] == COLUMNS
    for k in range(ticks):
        time = k * tick_ns * 1e-9
        if k >= next_sample:
            motor = (read_code(x[0], 0, imperfections, drift_state, draws, counts, channels, codes)
                     - codes[0]) * channels[1]
            angle = (read_code(x[2] * k_t, 1, imperfections, drift_state, draws, counts, channels, codes)
                     - codes[2]) * channels[3]
            reference = reference_value(shape, frequency, amplitude, offset, time)
            w[0], w[1], w[2] = reference, motor, angle
            u = law_output(C, D, S, T, eta, phi, state, w)
            r = excitation[sample]
            clipped = min(max(u + r if excited else u, -limit), limit)    # in the law's precision
            law_advance(A, B, F, G, hold, delta, state, w, u, clipped - r if excited else clipped, advanced)
            command = clipped
            sample += 1
            state, advanced = advanced, state
            new = pwm_command(dac_code(command, dac_zero, dac_top), dac_zero)
            next_sample += sample_ticks
            tick_delay = delay
        else:
            new = applied
            tick_delay = 0.0
        if full:
            rows[k, 0] = time
            rows[k, 1], rows[k, 2] = x[0], x[2] * k_t
            rows[k, 3], rows[k, 4] = x[1], x[3] * k_t
            rows[k, 5], rows[k, 6] = actuator_force(applied, p), wire_force(x, p) / k_t
            rows[k, 7], rows[k, 8] = reference, command
        else:
            rows[k, 0], rows[k, 1], rows[k, 2] = x[2] * k_t, reference, command
        x, ok = plant_tick(x, actuator_force(new, p), actuator_force(applied, p), tick_delay, tick,
                           substeps, p, tables, max_events)
        if not ok:
            return False
        applied = new
    return True


@njit(cache=True, parallel=True)
def _run_many(vectors, ticks, out, A, B, C, D, F, G, S, T, eta, phi, hold, delta, excitation, excited,
              sample_ticks, delay, channels, codes, imperfections, dac_zero, dac_top, draws,
              shape, frequency, amplitude, offset, tick, tick_ns, substeps, h, early, late, limit, max_events):
    """_run for each row of vectors (PlantParameters.vector, then the pulley radius r)."""
    ok = np.zeros(vectors.shape[0], dtype=np.bool_)
    for i in prange(vectors.shape[0]):
        v = vectors[i]
        p = (v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9])
        ok[i] = _run(p, 1.0 / v[10], ticks, out[i], A, B, C, D, F, G, S, T, eta, phi, hold, delta, excitation,
                     excited, sample_ticks, delay, channels, codes, imperfections, dac_zero, dac_top, draws,
                     shape, frequency, amplitude, offset, tick, tick_ns, substeps, h, early, late, limit, max_events)
    return ok


def run(setup: LoopSetup, params: PlantParameters, ticks: int) -> Trace:
    """One closed-loop run from rest: the Trace of ``simulation.simulate``."""
    rows = np.empty((ticks, COLUMNS))
    if not _run(params.vector, params.k_t, ticks, rows, *setup.arguments(ticks)):
        raise RuntimeError("plant: Zeno-like switching (too many mode changes in one sub-step)")
    return Trace(*rows.T)


def run_many(setup: LoopSetup, params: list[PlantParameters], ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """A batch of runs over the cores: (angle, reference, command) per tick, shape
    (len(params), ticks, 3), and per run whether the plant integrated (False: Zeno-like
    switching; the rest of that run is zeros)."""
    vectors = np.array([(*p.vector, p.load_pulley_radius) for p in params])
    out = np.zeros((len(params), ticks, 3))
    return out, _run_many(vectors, ticks, out, *setup.arguments(ticks))
