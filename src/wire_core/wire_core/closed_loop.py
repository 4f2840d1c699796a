"""The offline closed loop compiled in one piece: plant, DSP emulation and one law, tick by tick.

The same kernels as the step-by-step loop (``simulation.simulate``, which mirrors the ROS graph):
``plant.plant_tick``, ``dsp.adc_counts`` / ``dac_code`` / ``pwm_command``, ``reference_value``
and the law's ``LawForm`` through ``law_output`` / ``law_advance``; so a run gives the same
samples to the bit (tested), without the interpreter between them. One law is active from rest
for the whole run (no switching: that is the controller's job in the graph and in ``simulate``).

``run_many`` runs a batch of plants (one parameter vector each) with the same law and reference,
the plants spread over the cores (numba ``prange``); it keeps the output angle and the command
and reference and command per tick, what the metrics need.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .dsp import DspConfig, adc_counts, dac_code, pwm_command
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
    dsp: tuple        # sample ticks, output delay, ADC channels, DAC codes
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
        f = law.compiled_form
        channels = []
        for channel in (dsp.motor_sensor, dsp.load_sensor):
            channels += [channel.resolution, channel.lsb, channel.zero_code, channel.top_code]
        dac_zero = 1 << (dsp.dac_bits - 1)
        arguments = f.kernel_arguments(precision)
        return cls(law=arguments,
                   dsp=(whole_multiple("sample_period", dsp.sample_period, tick), dsp.output_delay,
                        *channels, dac_zero, 2 * dac_zero - 1),
                   reference=reference.arguments, tick=float(tick), tick_ns=round(tick * 1e9),
                   substeps=substeps, intervals=tick_intervals(tick, substeps, dsp.output_delay),
                   limit=NUMBER_TYPES[precision](limit))

    def arguments(self) -> tuple:
        return (*self.law, *self.dsp, *self.reference, self.tick, self.tick_ns, self.substeps,
                *self.intervals, self.limit, MAX_EVENTS_PER_SUBSTEP)


@njit(cache=True)
def _run(p, k_t, ticks, rows, A, B, C, D, F, G, S, T, eta, phi, hold, delta,
         sample_ticks, delay, m_res, m_lsb, m_zero, m_top, l_res, l_lsb, l_zero, l_top, dac_zero, dac_top,
         shape, frequency, amplitude, offset, tick, tick_ns, substeps, h, early, late, limit, max_events):
    """The loop of ``simulation.simulate`` for one plant (p: PlantParameters.vector, k_t in
    rad/m). rows: (ticks, COLUMNS) for the whole Trace, or (ticks, 3) for (angle, reference,
    command) only. Returns False on Zeno-like switching."""
    tables = tick_tables(p, h, early, late)   # a tick without a sample has no split: tables[0]
    x = (0.0, 0.0, 0.0, 0.0)
    state = np.zeros_like(C)     # the law's arrays in its precision (LoopSetup.of)
    advanced = np.empty_like(C)
    w = np.zeros_like(D)
    applied = 0.0            # the PWM command the plant applies now
    reference = command = 0.0
    next_sample = 0
    full = rows.shape[1] == COLUMNS
    for k in range(ticks):
        time = k * tick_ns * 1e-9
        if k >= next_sample:
            motor = (adc_counts(x[0], m_res, m_lsb, m_zero, m_top) - m_zero) * m_lsb
            angle = (adc_counts(x[2] * k_t, l_res, l_lsb, l_zero, l_top) - l_zero) * l_lsb
            reference = reference_value(shape, frequency, amplitude, offset, time)
            w[0], w[1], w[2] = reference, motor, angle
            u = law_output(C, D, S, T, eta, phi, state, w)
            clipped = min(max(u, -limit), limit)    # in the law's precision
            law_advance(A, B, F, G, hold, delta, state, w, u, clipped, advanced)
            command = clipped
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
def _run_many(vectors, ticks, out, A, B, C, D, F, G, S, T, eta, phi, hold, delta,
              sample_ticks, delay, m_res, m_lsb, m_zero, m_top, l_res, l_lsb, l_zero, l_top, dac_zero,
              dac_top, shape, frequency, amplitude, offset, tick, tick_ns, substeps, h, early, late,
              limit, max_events):
    """_run for each row of vectors (PlantParameters.vector, then the pulley radius r)."""
    ok = np.zeros(vectors.shape[0], dtype=np.bool_)
    for i in prange(vectors.shape[0]):
        v = vectors[i]
        p = (v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9])
        ok[i] = _run(p, 1.0 / v[10], ticks, out[i], A, B, C, D, F, G, S, T, eta, phi, hold, delta,
                     sample_ticks, delay, m_res, m_lsb, m_zero, m_top, l_res, l_lsb, l_zero, l_top,
                     dac_zero, dac_top, shape, frequency, amplitude, offset, tick, tick_ns, substeps,
                     h, early, late, limit, max_events)
    return ok


def run(setup: LoopSetup, params: PlantParameters, ticks: int) -> Trace:
    """One closed-loop run from rest: the Trace of ``simulation.simulate``."""
    rows = np.empty((ticks, COLUMNS))
    if not _run(params.vector, params.k_t, ticks, rows, *setup.arguments()):
        raise RuntimeError("plant: Zeno-like switching (too many mode changes in one sub-step)")
    return Trace(*rows.T)


def run_many(setup: LoopSetup, params: list[PlantParameters], ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """A batch of runs over the cores: (angle, reference, command) per tick, shape
    (len(params), ticks, 3), and per run whether the plant integrated (False: Zeno-like
    switching; the rest of that run is zeros)."""
    vectors = np.array([(*p.vector, p.load_pulley_radius) for p in params])
    out = np.zeros((len(params), ticks, 3))
    return out, _run_many(vectors, ticks, out, *setup.arguments())
