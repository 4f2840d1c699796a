"""The paper's experiment offline: a law on the nonlinear plant, and its loop on the linear plant.

``offline_run`` closes the loop exactly as the ROS graph does (``simulation.simulate``, compiled
in one piece by ``closed_loop.run``) with the DSP sampling at the law's own period. ``linear_loop`` analyses the same loop with backlash,
friction, saturation and quantization removed: the plant of eq. (1) discretized exactly for the
DSP's timing (zero-order hold at the law's period, the new output taking effect ``delay`` after
each sample), closed by the law's ``linear_model``.
"""

import copy
from dataclasses import dataclass
import math

import control
import numpy as np
import scipy.linalg

from . import closed_loop
from .closed_loop import LoopSetup
from .controller import Controller
from .dsp import Dsp, DspConfig
from .laws import ControlLaw
from .margins import loop_margins, state_space_function
from .plant import PlantParameters, WirePlant
from .reference import Reference
from .simulation import Trace, simulate
from .validation import PRECISIONS, ConfigError, one_of

TICK = 200e-6
HIGH_FREQUENCY = 100.0   # Hz: command power above this is the paper's "noisy sound"
DIVERGED = 20.0          # rad: an output beyond this means the loop is unstable on the plant


def offline_run(law: ControlLaw, reference: Reference, duration: float,
                params: PlantParameters | None = None, dsp: DspConfig | None = None,
                tick: float = TICK, precision: str = "double") -> Trace:
    """The closed loop on the nonlinear plant for ``duration`` s, the DSP sampling at the law's period:
    compiled in one piece, the law in ``precision`` (double, or the DSP's 32-bit float), or step by
    step (``simulation.simulate``, the loop the graph mirrors: the same samples, about 90x slower) for
    a law with a Python update (no LawForm, or its generated C: ``sil.GeneratedLaw``) or a DSP the
    compiled loop does not emulate (``DspConfig.not_compiled``: faults)."""
    params, ticks = params or PlantParameters.identified(), round(duration / tick)
    if not law.loop_compiled or (dsp is not None and dsp.not_compiled):
        # a copy runs: the caller's law keeps its state (an adaptive gain...)
        if one_of("precision", precision, PRECISIONS) != "double":
            runs = (f"law {law.name} has a Python update, which runs" if not law.loop_compiled
                    else f"this DSP ({dsp.not_compiled}) runs step by step,")
            raise ConfigError(f"precision: {runs} in double; its generated C runs in float (sil.GeneratedLaw, --sil)")
        dsp = (dsp or DspConfig()).replace(sample_period=law.sample_period)
        return simulate(WirePlant(params, tick=tick), Dsp(dsp, tick), Controller(copy.deepcopy(law), reference), ticks)
    return closed_loop.run(LoopSetup.of(law, reference, dsp, tick, precision=precision), params, ticks)


def diverged(trace: Trace) -> bool:
    return bool(not np.all(np.isfinite(trace.load_angle)) or np.max(np.abs(trace.load_angle)) > DIVERGED)


def high_frequency_command_rms(trace: Trace, cutoff: float = HIGH_FREQUENCY) -> float:
    """RMS of the command's spectral content above ``cutoff`` Hz (normalized command units).

    Parseval on the one-sided spectrum of the command sampled every tick:
    P = (2 / N^2) sum_{f > cutoff} |U(f)|^2.
    """
    command = trace.command - np.mean(trace.command)
    spectrum = np.fft.rfft(command)
    frequencies = np.fft.rfftfreq(len(command), d=float(trace.time[1] - trace.time[0]) if len(command) > 1 else TICK)
    power = 2.0 * np.sum(np.abs(spectrum[frequencies > cutoff]) ** 2) / len(command) ** 2
    return math.sqrt(power)


@dataclass(frozen=True)
class LoopAnalysis:
    """The discrete loop on the linear plant, broken at the actuator input."""

    pole_radius: float          # largest |z| of the closed loop
    gain_margin_db: float       # the upper margin, else the lower one (< 0); inf when the phase never crosses -180 deg
    phase_margin_deg: float     # inf when |L| never crosses 1
    crossover: float            # rad/s, gain crossover (nan when |L| never crosses 1)

    @property
    def stable(self) -> bool:
        return self.pole_radius < 1.0


def discrete_plant(params: PlantParameters, period: float, delay: float):
    """Plant of eq. (1) sampled at ``period`` with the output changing ``delay`` after each sample.

    x+ = Phi x + G0 u_k + G1 u_{k-1} with G0 = int_0^{T-d} e^{As} ds B and
    G1 = e^{A(T-d)} int_0^d e^{As} ds B; augmented with the state u_{k-1}.
    Outputs: motor position y_m (m) and output angle y = k_t y_p (rad).
    """
    A, B, _, _ = params.linear_state_space()
    n = A.shape[0]

    def hold(duration):  # (e^{A t}, int_0^t e^{As} ds B) from one matrix exponential
        block = np.zeros((n + 1, n + 1))
        block[:n, :n], block[:n, n:] = A * duration, B * duration
        exponential = scipy.linalg.expm(block)
        return exponential[:n, :n], exponential[:n, n:]

    late, integral_late = hold(period - delay)
    early, integral_early = hold(delay)
    phi = late @ early
    g0, g1 = integral_late, late @ integral_early
    a = np.block([[phi, g1], [np.zeros((1, n)), np.zeros((1, 1))]])
    b = np.vstack([g0, np.ones((1, 1))])
    c = np.zeros((2, n + 1))
    c[0, 0], c[1, 2] = 1.0, params.k_t
    return a, b, c


def linear_loop(law: ControlLaw, params: PlantParameters | None = None,
                dsp: DspConfig | None = None) -> LoopAnalysis:
    """Closed-loop poles and margins of ``law`` on the linear plant (loop broken at u)."""
    params = params or PlantParameters.identified()
    dsp = (dsp or DspConfig()).replace(sample_period=law.sample_period)
    period = law.sample_period
    pa, pb, pc = discrete_plant(params, period, dsp.output_delay)
    ka, kb, kc, kd = (np.atleast_2d(m) for m in law.linear_model())
    kb_y, kd_y = kb[:, 1:3], kd[:, 1:3]  # the law's response to the measurements (r = 0)
    # closed loop, state (x_plant, x_law): u = kc x_law + kd_y pc x_plant
    top = np.hstack([pa + pb @ kd_y @ pc, pb @ kc])
    bottom = np.hstack([kb_y @ pc, ka])
    pole_radius = float(np.max(np.abs(np.linalg.eigvals(np.vstack([top, bottom])))))
    plant = control.ss(pa, pb, pc, np.zeros((2, 1)), period)
    feedback = control.ss(ka, kb_y, kc, kd_y, period) if ka.size else control.ss([], [], [], kd_y, period)
    loop = state_space_function(*control.ssdata(-feedback * plant))   # negative feedback: L / (1 + L)
    found = loop_margins(lambda w: loop(np.exp(1j * w * period)), 1e-2, math.pi / period, nyquist=True)
    gain_margin = next((m for m in (found["gain_margin_db"], found["lower_gain_margin_db"]) if m is not None), math.inf)
    return LoopAnalysis(pole_radius, gain_margin,
                        math.inf if found["phase_margin_deg"] is None else found["phase_margin_deg"],
                        math.nan if found["crossover_rad_s"] is None else found["crossover_rad_s"])
