"""Identification of the wire actuator from a recorded experiment (paper section 2, eqs. 1-2;
docs/plant-model.md). numpy and scipy only.

The record (``Recording``): per sample the time, the command u actually applied (normalized,
after the DAC), the motor position y_m (m), the output angle y (rad) and, when known, the
excitation r that was added at the actuator input of the stabilizing loop
(``excitation.ExcitedLaw``).

* ``frequency_response``: u -> y_m and u -> y_p = y / k_t with coherence. The loop is closed, so
  r is the instrument: G = S_ry / S_ru (joint input-output approach). H1 = S_uy / S_uu is what
  remains without r; it is unbiased only in open loop (see the function).
* ``fit_transfer_function``: eq. (2)'s structure fitted to that response
  (Sanathanan-Koerner iterations, then weighted nonlinear least squares), and M, L, k_a, k_j,
  d_j by ``PlantParameters.identified`` (k_f the free scale), standard errors from the Jacobian.
  On the nonlinear plant the response is only the best linear approximation: with the excitation
  riding on a sweep (``steady_mask``) the Coulomb frictions are constant forces and the motor
  side (M, k_a) comes out right, but the wire crosses its backlash at every cycle of the
  resonance, so k_j, d_j and L are biased (tens of per cent on the paper's plant).
* ``fit_two_mass``: the nonlinear 2-mass model itself (friction, backlash, tension-only wire)
  fitted in the time domain, linear in M, L, k_a, k_j, d_j, F_c, F_cL and k_j b/2; standard
  errors by a block bootstrap. It needs the positions as the plant publishes them.
* ``friction_and_backlash``: Coulomb friction and backlash from the slow triangle test.
* ``identify``: all of these on one excitation record and one triangle record; its plant is the
  two-mass fit with the triangle's friction and backlash.
"""

from dataclasses import dataclass
import math

import numpy as np
import scipy.optimize

from .dsp import DspConfig, dac_code, pwm_command
from .excitation import Chirp, Multisine, Prbs, Triangle
from .plant import PlantParameters
from .simulation import Trace
from .validation import ConfigError, non_negative, positive

FORCE_CONSTANT = 17.0       # N per unit command: k_f, the free scale (docs/plant-model.md)
RELATIVE_ERROR_FLOOR = 1e-3  # relative standard error below which a response point counts as exact
FIT_COHERENCE = 0.5         # points of the response with less coherence are left out of the fit
BOOTSTRAP_BLOCK = 0.1       # s: block length of the bootstrap (residuals are correlated over ms)
BOOTSTRAP_REPLICATES = 200
SATURATED = 1.0 - 1.0 / 2048  # |u| at or above this is the actuator's limit (the 12-bit DAC's last code)
SATURATED_SHARE = 0.5        # identify refuses a record saturated longer than this share of it


def _fail(reason: str):
    raise ConfigError(f"identification: {reason}")


@dataclass(frozen=True)
class Recording:
    """One experiment, one row per sample (the plant tick in the graph's bags).

    ``command`` is the command in effect from ``time + command_delay`` to the next sample's
    (the DSP's ADC + compute + DAC time, 10 us by default), so the record carries the zero-order
    hold exactly.
    """

    time: np.ndarray             # s, uniform
    command: np.ndarray          # applied u, normalized
    motor_position: np.ndarray   # y_m, m
    output_angle: np.ndarray     # y = k_t y_p, rad
    excitation: np.ndarray | None = None   # r, normalized command added at the actuator input
    command_delay: float = 10e-6           # s
    k_t: float = 200.0                     # rad/m, wire position to output angle (Table 1)

    def __post_init__(self):
        names = ["time", "command", "motor_position", "output_angle"]
        if self.excitation is not None:
            names.append("excitation")
        for name in names:
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
        length = len(self.time)
        for name in names:
            values = getattr(self, name)
            if values.shape != (length,):
                _fail(f"{name}: must be one value per sample like time ({length}) (got shape {values.shape})")
            if not np.all(np.isfinite(values)):
                _fail(f"{name}: must be finite (got {np.count_nonzero(~np.isfinite(values))} bad values)")
        if length < 16:
            _fail(f"record: need at least 16 samples (got {length})")
        steps = np.diff(self.time)
        if not np.all(np.abs(steps - steps[0]) <= 1e-6 * steps[0]) or steps[0] <= 0.0:
            _fail(f"time: samples must be evenly spaced and increasing (steps {steps.min():g} .. {steps.max():g} s)")
        non_negative("identification: command_delay", self.command_delay)
        if self.command_delay >= steps[0]:
            _fail(f"command_delay: must be shorter than the sample period {steps[0]:g} s "
                  f"(got {self.command_delay!r})")
        positive("identification: k_t", self.k_t)

    @classmethod
    def from_trace(cls, trace: Trace, excitation=None, dsp: DspConfig | None = None,
                   k_t: float = 200.0) -> "Recording":
        """From an offline run (``simulation.simulate``, the DSP sampling every tick): the
        controller's command through the DSP's DAC and PWM (what the plant applied), the plant's
        positions, the excitation of each sample."""
        dsp = dsp or DspConfig()
        zero = 1 << (dsp.dac_bits - 1)
        applied = np.array([pwm_command(dac_code(u, zero, 2 * zero - 1), zero) for u in trace.command])
        if excitation is not None:       # ExcitedLaw adds nothing after its last sample
            excitation = np.asarray(excitation, dtype=float)[:len(trace)]
            excitation = np.concatenate([excitation, np.zeros(len(trace) - len(excitation))])
        return cls(trace.time, applied, trace.motor_position, trace.load_angle, excitation,
                   dsp.output_delay, k_t)

    @property
    def sample_period(self) -> float:
        return float(self.time[1] - self.time[0])

    @property
    def duration(self) -> float:
        return len(self.time) * self.sample_period

    @property
    def load_position(self) -> np.ndarray:
        """y_p = y / k_t, m."""
        return self.output_angle / self.k_t


# -------------------------------------------------------------------------------------------
# Nonparametric: the frequency response

@dataclass(frozen=True)
class FrequencyResponse:
    """u -> y_m and u -> y_p (m per unit command) at ``frequency`` (Hz), continuous-time: the
    DAC's zero-order hold and the command delay are divided out. ``*_coherence`` is the coherence
    of each estimate (1: no noise or distortion uncorrelated with the instrument), ``*_variance``
    the variance of the complex estimate."""

    frequency: np.ndarray
    motor: np.ndarray
    output: np.ndarray
    motor_coherence: np.ndarray
    output_coherence: np.ndarray
    motor_variance: np.ndarray
    output_variance: np.ndarray
    averages: int
    estimator: str

    @property
    def omega(self) -> np.ndarray:
        return 2.0 * math.pi * self.frequency


def frequency_response(recording: Recording, band: tuple[float, float], segment: float,
                       window: str = "hann", skip: float = 0.0, lines=None, keep=None) -> FrequencyResponse:
    """Welch-averaged response over segments of ``segment`` s after ``skip`` s (only segments
    whose samples are all in ``keep``, a mask, when given).

    Closed loop, u = r - K y and y = G u + v (v: sensor quantization, friction, backlash, any
    output disturbance, all seen at the output): u = S r - K S v, y = G S r + S v. Averaged
    cross-spectra give H1 = S_uy / S_uu = (G Phi_r - K* Phi_v) / (Phi_r + |K|^2 Phi_v): unbiased
    only if nothing disturbs the loop (Phi_v = 0), pulled towards -1/K where v dominates. With the
    excitation r as instrument, S_ry / S_ru = G S Phi_r / (S Phi_r) = G for any v uncorrelated
    with r. So ``recording.excitation`` is used when present; without it the estimate is H1 and
    holds for an open-loop record only.

    window "hann" (50 % overlap) for any excitation, or "boxcar" (no overlap) with segments of
    whole periods of a periodic excitation (``lines``: its frequencies): then the averages are the
    periodic estimator, with no leakage. With boxcar a position's spectrum is that of its
    differences divided by (e^{jwT} - 1): the same where the position is periodic, and free of
    the leakage of its drift over the segment (the plant integrates). The coherence is that of
    the estimate: (1 - g^2)/g^2 = (1 - g_ry^2)/g_ry^2 + (1 - g_ru^2)/g_ru^2; the variance
    |G|^2 (1 - g^2) / (g^2 n) for n averages.
    """
    period = recording.sample_period
    size = round(positive("identification: segment", segment) / period)
    first = round(non_negative("identification: skip", skip) / period)
    if window not in ("hann", "boxcar"):
        _fail(f"window: must be hann or boxcar (got {window!r})")
    hop = size if window == "boxcar" else size // 2
    starts = np.arange(first, len(recording.time) - size + 1, hop)
    if keep is not None:
        kept = np.concatenate([[0], np.cumsum(np.asarray(keep, dtype=bool))])
        starts = starts[kept[starts + size] - kept[starts] == size]
    count = len(starts)
    if count < 2:
        _fail(f"record too short: {recording.duration:g} s holds {count} usable segment(s) of {segment:g} s "
              f"after the first {skip:g} s; need at least 2 (the lowest frequency asked sets the segment)")
    if lines is None:
        bins = np.fft.rfftfreq(size, period)
        selected = np.nonzero((bins >= band[0]) & (bins <= band[1]) & (bins > 0))[0]
    else:
        selected = np.rint(np.asarray(lines) * size * period).astype(int)
        if np.any(np.abs(selected - np.asarray(lines) * size * period) > 1e-6) or window != "boxcar":
            _fail(f"segment: {segment:g} s must hold a whole number of periods of every line, with window boxcar")
    if not selected.size:
        _fail(f"band: no frequency of {band[0]:g} .. {band[1]:g} Hz in segments of {segment:g} s")
    taper = np.hanning(size) if window == "hann" else np.ones(size)
    index = starts[:, None] + np.arange(size)
    turn = np.exp(2j * math.pi * selected / size)

    def spectra(signal, drifts=False):
        if drifts and window == "boxcar":
            following = signal[np.minimum(index + 1, len(signal) - 1)]
            if index[-1, -1] + 1 == len(signal):    # no sample after the last segment: periodic
                following[-1, -1] = signal[index[-1, 0]]
            steps = following - signal[index]
            return np.fft.rfft(steps, axis=1)[:, selected] / (turn - 1.0)
        segments = signal[index]
        return np.fft.rfft((segments - segments.mean(axis=1, keepdims=True)) * taper, axis=1)[:, selected]

    instrument = recording.excitation if recording.excitation is not None else recording.command
    I, U = spectra(instrument), spectra(recording.command)
    s_ii = np.mean(np.abs(I) ** 2, axis=0)
    s_uu = np.mean(np.abs(U) ** 2, axis=0)
    s_iu = np.mean(U * I.conj(), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g_iu = np.abs(s_iu) ** 2 / (s_ii * s_uu)
    frequency = selected / (size * period)
    omega = 2.0 * math.pi * frequency
    # the DAC's zero-order hold, its output delayed by command_delay
    hold = (np.exp(-1j * omega * recording.command_delay) * (1.0 - np.exp(-1j * omega * period))
            / (1j * omega * period))

    def channel(position):
        Y = spectra(position, drifts=True)
        s_yy = np.mean(np.abs(Y) ** 2, axis=0)
        s_iy = np.mean(Y * I.conj(), axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            g_iy = np.abs(s_iy) ** 2 / (s_ii * s_yy)
            odds = (1.0 - g_iy) / g_iy + (1.0 - g_iu) / g_iu      # (1 - g^2) / g^2
            response = s_iy / s_iu / hold
        odds = np.nan_to_num(odds, nan=np.inf, posinf=np.inf)
        coherence = 1.0 / (1.0 + odds)
        return response, coherence, np.abs(response) ** 2 * odds / count

    motor, motor_coherence, motor_variance = channel(recording.motor_position)
    output, output_coherence, output_variance = channel(recording.load_position)
    estimator = (("periodic" if window == "boxcar" else "Welch") + (", excitation as instrument: S_ry/S_ru"
                 if recording.excitation is not None else ", H1: S_uy/S_uu (open loop only)"))
    return FrequencyResponse(frequency, motor, output, motor_coherence, output_coherence,
                             motor_variance, output_variance, count, estimator)


def excitation_response(recording: Recording, signal, skip_periods: int = 1, keep=None) -> FrequencyResponse:
    """The response for the excitation that made the record: a multisine or a PRBS by whole
    periods (the periodic estimator at its lines), a chirp by Welch over a quarter of the sweep;
    ``keep`` as for ``frequency_response``."""
    period = recording.sample_period
    band = signal.band(period)
    if isinstance(signal, Multisine):
        return frequency_response(recording, band, signal.period, "boxcar", skip_periods * signal.period,
                                  signal.lines, keep)
    if isinstance(signal, Prbs):
        length = signal.clock_divider * (2 ** signal.order - 1) * period
        return frequency_response(recording, band, length, "boxcar", skip_periods * length, keep=keep)
    if isinstance(signal, Chirp):
        return frequency_response(recording, band, signal.duration / 4.0, "hann", keep=keep)
    _fail(f"excitation: expected a Chirp, Multisine or Prbs (got {type(signal).__name__})")


# -------------------------------------------------------------------------------------------
# Parametric, linear: eq. (2)'s structure

COEFFICIENTS = ("b1", "b0", "a2", "a1", "a0", "c2")
PHYSICAL = ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping")


def resonance(params: PlantParameters) -> float:
    """rad/s: sqrt(k_j (1/M + 1/L)) (docs/plant-model.md)."""
    return math.sqrt(params.wire_stiffness * (1.0 / params.motor_mass + 1.0 / params.load_mass))


@dataclass(frozen=True)
class TransferFunctionFit:
    """Eq. (2)'s structure fitted to a response: y_p/u = (b1 s + b0) / (s D(s)) and
    y_m/u = (c2 s^2 + b1 s + b0) / (s D(s)), D = s^3 + a2 s^2 + a1 s + a0 (eq. 1: c2 = k_f/M)."""

    coefficients: dict          # b1, b0, a2, a1, a0, c2
    covariance: np.ndarray      # of the coefficients, in COEFFICIENTS order
    points: int                 # response points fitted
    chi_square: float           # per degree of freedom: 1 if the residuals match the variances
    parameters: PlantParameters | None  # PlantParameters.identified((b1, b0), (1, a2, a1, a0, 0))
    standard_errors: dict       # of M, L, k_a, k_j, d_j and "resonance" (rad/s); {} without parameters
    problem: str = ""           # why there are no parameters: no 2-mass system has these coefficients


def _models(theta, s):
    """(output, motor) responses of the coefficients theta (COEFFICIENTS order) at s."""
    b1, b0, a2, a1, a0, c2 = theta
    den = s * (((s + a2) * s + a1) * s + a0)
    return (b1 * s + b0) / den, ((c2 * s + b1) * s + b0) / den


def _physical(theta, force_constant) -> np.ndarray:
    b1, b0, a2, a1, a0, _ = theta
    p = PlantParameters.identified((b1, b0), (1.0, a2, a1, a0, 0.0), force_constant)
    return np.array([*(getattr(p, name) for name in PHYSICAL), resonance(p)])


def fit_transfer_function(response: FrequencyResponse, force_constant: float = FORCE_CONSTANT,
                          min_coherence: float = FIT_COHERENCE, iterations: int = 20) -> TransferFunctionFit:
    """Fit eq. (2)'s structure to both channels of ``response`` where the coherence is at least
    ``min_coherence``, each point weighted by the inverse of its variance (from the coherence;
    relative standard error floored at RELATIVE_ERROR_FLOOR).

    Sanathanan-Koerner iterations (the equation error G s D - N, divided by the previous |s D|,
    linear in the coefficients) give the start; weighted nonlinear least squares on the output
    error (G - N/(s D)) / sigma then refine it. Standard errors: covariance (J^T J)^-1 chi^2 of
    that fit, propagated through ``PlantParameters.identified`` by its numerical Jacobian.
    """
    s_all = 1j * response.omega
    channels = []
    for values, variance, coherence in ((response.output, response.output_variance, response.output_coherence),
                                        (response.motor, response.motor_variance, response.motor_coherence)):
        keep = (coherence >= min_coherence) & np.isfinite(values)
        sigma = np.sqrt(np.maximum(variance[keep], (RELATIVE_ERROR_FLOOR * np.abs(values[keep])) ** 2))
        channels.append((s_all[keep], values[keep], sigma))
    points = sum(len(c[1]) for c in channels)
    if len(channels[0][1]) < 4 or points < 2 * len(COEFFICIENTS):
        _fail(f"too little coherent response to fit eq. (2): {len(channels[0][1])} output and "
              f"{len(channels[1][1])} motor points with coherence >= {min_coherence:g}")
    scale_frequency = float(np.sqrt(np.min(response.omega) * np.max(response.omega)))
    # the coefficients with s = w0 sigma (w0 = scale_frequency), better conditioned: G is unchanged
    units = scale_frequency ** np.array([3.0, 4.0, 1.0, 2.0, 3.0, 2.0])

    scaled_channels = [(s / scale_frequency, values, sigma) for s, values, sigma in channels]
    theta = np.ones(len(COEFFICIENTS))
    previous = [np.ones(len(c[1])) for c in scaled_channels]
    for _ in range(iterations):
        rows, rhs = [], []
        for number, (s, values, sigma) in enumerate(scaled_channels):
            weight = 1.0 / (sigma * previous[number])
            # G (s^4 + a2 s^3 + a1 s^2 + a0 s) - (b1 s + b0) - [motor] c2 s^2 = 0
            block = np.column_stack([-s, -np.ones_like(s), values * s ** 3, values * s ** 2, values * s,
                                     -s ** 2 if number else np.zeros_like(s)]) * weight[:, None]
            rows += [block.real, block.imag]
            target = -values * s ** 4 * weight
            rhs += [target.real, target.imag]
        matrix, target = np.vstack(rows), np.concatenate(rhs)
        norms = np.linalg.norm(matrix, axis=0)
        theta = np.linalg.lstsq(matrix / norms, target, rcond=None)[0] / norms
        previous = [np.abs(s * (((s + theta[2]) * s + theta[3]) * s + theta[4])) for s, _, _ in scaled_channels]
    if np.any(theta <= 0.0):
        theta = np.abs(theta) + 1e-6        # a start inside the positive orthant for the log fit

    def residuals(log_theta):
        values = np.exp(log_theta)
        out = []
        for number, (s, measured, sigma) in enumerate(scaled_channels):
            error = (_models(values, s)[number] - measured) / sigma
            out += [error.real, error.imag]
        return np.concatenate(out)

    start = np.log(theta)
    result = scipy.optimize.least_squares(residuals, start, bounds=(start - 25.0, start + 25.0), x_scale="jac")
    freedom = max(2 * points - len(COEFFICIENTS), 1)
    chi_square = float(2.0 * result.cost / freedom)
    theta = np.exp(result.x) * units
    log_covariance = np.linalg.pinv(result.jac.T @ result.jac) * chi_square
    covariance = log_covariance * np.outer(theta, theta)
    coefficients = dict(zip(COEFFICIENTS, map(float, theta)))
    try:
        parameters = PlantParameters.identified((theta[0], theta[1]), (1.0, theta[2], theta[3], theta[4], 0.0),
                                                force_constant)
        jacobian = np.empty((len(PHYSICAL) + 1, len(theta)))
        for i in range(len(theta)):
            step = np.zeros(len(theta))
            step[i] = 1e-6 * theta[i]
            jacobian[:, i] = (_physical(theta + step, force_constant)
                              - _physical(theta - step, force_constant)) / (2 * step[i])
    except ConfigError as error:
        return TransferFunctionFit(coefficients, covariance, points, chi_square, None, {}, str(error))
    errors = np.sqrt(np.diag(jacobian @ covariance @ jacobian.T))
    return TransferFunctionFit(coefficients, covariance, points, chi_square, parameters,
                               dict(zip((*PHYSICAL, "resonance"), map(float, errors))))


# -------------------------------------------------------------------------------------------
# Parametric, nonlinear: the 2-mass model with friction and backlash, in the time domain

TWO_MASS = ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping",
            "coulomb_friction", "load_coulomb_friction", "backlash")
REACH = 3   # samples each side of a row that must be in one mode (the stencils' reach, plus one)


def _hold_weights(period: float, delay: float) -> np.ndarray:
    """Weights of u_{k-3} .. u_{k+1} in the kernel K = 4/3 L_T - 1/3 L_2T (unit-area triangles
    of half-width T and 2T about t_k): the five-point second difference of a position is exactly
    K * acceleration, so K * (k_f u) is the force that matches it, u_j acting on
    [t_j + delay, t_j+1 + delay)."""
    def area(half_width, s):              # integral of the unit-area triangle up to s
        s = np.clip(s, -half_width, half_width)
        rising, falling = (s + half_width) ** 2, 2 * half_width ** 2 - (half_width - s) ** 2
        return np.where(s < 0, rising, falling) / (2 * half_width ** 2)
    edges = (np.arange(-3, 3) * period) + delay
    kernel = 4.0 / 3.0 * area(period, edges) - 1.0 / 3.0 * area(2 * period, edges)
    return np.diff(kernel)


def _first(y, k, period):
    return (-y[k + 2] + 8 * y[k + 1] - 8 * y[k - 1] + y[k - 2]) / (12 * period)


def _second(y, k, period):
    return (-y[k + 2] + 16 * y[k + 1] - 30 * y[k] + 16 * y[k - 1] - y[k - 2]) / (12 * period ** 2)


def _unchanged(labels, k, before, after):
    """True where labels[k - before .. k + after] are all equal."""
    changes = np.concatenate([[0], np.cumsum(labels[1:] != labels[:-1])])
    return changes[k + after] == changes[k - before]


@dataclass(frozen=True)
class TwoMassFit:
    """The nonlinear 2-mass model (docs/plant-model.md) fitted to a record."""

    parameters: PlantParameters
    standard_errors: dict     # TWO_MASS names and "resonance" (rad/s): the scatter of the data only,
                              # not the stencils' own error (about 0.04 % on d_j on exact positions)
    motor_rows: int           # equations used: motor sliding, wire in one mode
    load_rows: int            # load sliding, wire in one mode
    residual: tuple           # rms (N) of the motor and the load equations


class _TwoMassData:
    """Per-sample quantities of the time-domain fit that do not depend on the backlash."""

    def __init__(self, recording: Recording, force_constant: float):
        period = recording.sample_period
        y_m, y_p, u = recording.motor_position, recording.load_position, recording.command
        k = np.arange(REACH + 1, len(u) - REACH - 1)
        weights = _hold_weights(period, recording.command_delay)
        self.force = force_constant * sum(w * u[k + offset] for offset, w in zip(range(-3, 2), weights))
        self.motor_acceleration, self.motor_velocity = _second(y_m, k, period), _first(y_m, k, period)
        self.load_acceleration = _second(y_p, k, period)
        self.k, self.delta_all = k, y_m - y_p
        self.delta, self.stretch_rate = self.delta_all[k], _first(self.delta_all, k, period)
        self.rate_all = np.gradient(self.delta_all, period)   # for the clamp's sign only
        self.motor_sign, self.motor_sliding = self._sliding(y_m, k)
        self.load_sign, self.load_sliding = self._sliding(y_p, k)
        self.period = period

    @staticmethod
    def _sliding(position, k):
        """(sign of the velocity, sliding in one direction over the rows' whole reach); a mass
        that sticks does not move at all between samples (the plant holds it exactly)."""
        steps = np.sign(np.diff(position))
        return steps[k], (steps[k] != 0) & _unchanged(steps, k, REACH, REACH - 1)

    def rows(self, backlash: float, wire=None):
        """(motor rows, their right-hand side, load rows, sample index of each motor row, of each
        load row): the equations where the mass slides one way and the wire stays in one mode, in
        the columns of TWO_MASS with the backlash replaced by c = k_j b/2. wire = (k_j, d_j): also
        the tension-only clamp (a taut wire whose force would push is slack)."""
        half = 0.5 * backlash
        side = np.sign(self.delta_all)
        taut = np.abs(self.delta_all) > half
        if wire is not None:
            taut &= (wire[0] * (self.delta_all - side * half) + wire[1] * self.rate_all) * side > 0
        steady = _unchanged(np.where(taut, side, 0.0), self.k, REACH, REACH)
        taut, side = taut[self.k], side[self.k]

        def columns(at, inertia, friction, mass, sign):
            t = taut[at].astype(float)
            zero = np.zeros(len(at))
            wire_columns = [sign * self.delta[at] * t, sign * self.stretch_rate[at] * t]
            inertias = [inertia[at], zero] if mass == 0 else [zero, inertia[at]]
            frictions = [friction[at], zero] if mass == 0 else [zero, friction[at]]
            damping = self.motor_velocity[at] if mass == 0 else zero
            return np.column_stack([*inertias, damping, *wire_columns, *frictions, -sign * side[at] * t])

        motor_at = np.nonzero(self.motor_sliding & steady)[0]
        load_at = np.nonzero(self.load_sliding & steady)[0]
        motor = columns(motor_at, self.motor_acceleration, self.motor_sign, 0, 1.0)
        load = columns(load_at, self.load_acceleration, self.load_sign, 1, -1.0)
        return motor, self.force[motor_at], load, motor_at, load_at


def _solve(motor, force, load, backlash=None):
    """Least squares of the stacked equations (N each), by the normal equations of the
    column-scaled rows; with ``backlash`` fixed, c = k_j b/2 is folded into the stiffness column.
    Returns (theta of 8 with c last, mean squared residual), or (None, inf) if undetermined."""
    gram = motor.T @ motor + load.T @ load
    moment, total, count = motor.T @ force, float(force @ force), len(force) + len(load)
    if backlash is not None:       # k_j (delta - sign b/2): column 3 + b/2 column 7
        fold = np.eye(8)[:, :7]
        fold[7, 3] = 0.5 * backlash
        gram, moment = fold.T @ gram @ fold, fold.T @ moment
    scale = np.sqrt(np.diag(gram))
    if count < len(scale) or np.any(scale == 0.0):
        return None, np.inf
    try:
        theta = np.linalg.solve(gram / np.outer(scale, scale), moment / scale) / scale
    except np.linalg.LinAlgError:
        return None, np.inf
    cost = max(total - 2.0 * theta @ moment + theta @ gram @ theta, 0.0) / count
    if backlash is not None:
        theta = np.append(theta, 0.5 * backlash * theta[3])
    return theta, cost


def fit_two_mass(recording: Recording, force_constant: float = FORCE_CONSTANT, backlash_range: float = None,
                 grid: int = 25, seed: int = 0) -> TwoMassFit:
    """Fit the hybrid 2-mass model to the positions and the applied command, with k_f fixed.

    Per sample k (five-point stencils for the derivatives, the command weighted by the matching
    kernel: ``_hold_weights``), while the motor slides one way and the wire stays in one mode:
        M a_m + k_a v_m + F_c sign(v_m) + F_w = k_f u,
    while the load slides one way:
        L a_p + F_cL sign(v_p) - F_w = 0,
    F_w = k_j (delta - sign(delta) b/2) + d_j d(delta)/dt when taut (|delta| > b/2, pulling), 0
    when slack: linear in M, L, k_a, k_j, d_j, F_c, F_cL and c = k_j b/2 once the wire's mode is
    known. The backlash b is found by a grid over [0, backlash_range] (default twice the largest
    |y_m - y_p|) with b fixed, then by fixed-point iterations b = 2c/k_j with the clamp.

    The positions must be the plant's own at every sample (wire/joint_states in the graph): a
    stuck mass is recognized by a position that does not change at all, and the derivatives of
    quantized sensor readings (0.5 mm steps for the motor) carry no acceleration.
    Standard errors: bootstrap over blocks of BOOTSTRAP_BLOCK s of the equations, the wire modes
    held at the estimate.
    """
    data = _TwoMassData(recording, force_constant)
    limit = backlash_range if backlash_range is not None else 2.0 * float(np.max(np.abs(data.delta_all)))
    candidates = np.linspace(0.0, max(limit, 1e-9), grid)
    costs = [_solve(*data.rows(b)[:3], backlash=b)[1] for b in candidates]
    backlash = float(candidates[int(np.argmin(costs))])
    theta = _solve(*data.rows(backlash)[:3], backlash=backlash)[0]
    if theta is None:
        _too_little(data, backlash)
    for _ in range(20):
        theta, _ = _solve(*data.rows(backlash, wire=(theta[3], theta[4]))[:3])
        if theta is None or theta[3] <= 0.0:
            _too_little(data, backlash)
        previous, backlash = backlash, max(2.0 * theta[7] / theta[3], 0.0)
        if abs(backlash - previous) <= 1e-9:
            break
    motor, force, load, motor_at, load_at = data.rows(backlash, wire=(theta[3], theta[4]))
    if len(motor_at) < 100 or len(load_at) < 100:
        _too_little(data, backlash)
    residual = (float(np.sqrt(np.mean((force - motor @ theta) ** 2))), float(np.sqrt(np.mean((load @ theta) ** 2))))
    values = dict(zip(TWO_MASS, (*theta[:7], backlash)))
    if min(values[name] for name in TWO_MASS[:5]) <= 0.0:
        _fail("the two-mass fit gives a non-positive mass, damping or stiffness "
              f"({', '.join(f'{n}={values[n]:.4g}' for n in TWO_MASS[:5])}): the record does not excite the model")
    # a friction or backlash that the fit puts a hair below zero is zero
    parameters = PlantParameters(**{name: max(float(values[name]), 0.0) for name in TWO_MASS},
                                 force_constant=force_constant, load_pulley_radius=1.0 / recording.k_t)
    errors = _bootstrap(data, motor, force, load, motor_at, load_at, seed)
    return TwoMassFit(parameters, errors, len(motor_at), len(load_at), residual)


def _too_little(data, backlash):
    _fail(f"the record does not determine the two-mass model: {np.count_nonzero(data.motor_sliding)} samples "
          f"where the motor slides, {np.count_nonzero(data.load_sliding)} where the load slides "
          f"(backlash {backlash * 1e3:.3g} mm); it needs the plant's positions at every sample, "
          "not quantized sensor readings, and an excitation that moves both masses")


def _bootstrap(data, motor, force, load, motor_at, load_at, seed) -> dict:
    """Standard errors of TWO_MASS and the resonance: the normal equations of each block of
    BOOTSTRAP_BLOCK s, resampled with replacement."""
    block = max(1, round(BOOTSTRAP_BLOCK / data.period))
    blocks = int(data.k[-1] // block) + 1
    grams = np.zeros((blocks, 8, 8))
    moments = np.zeros((blocks, 8))
    for rows, rhs, at in ((motor, force, motor_at), (load, np.zeros(len(load)), load_at)):
        bounds = np.searchsorted(data.k[at] // block, np.arange(blocks + 1))   # rows come in time order
        for number, (first, last) in enumerate(zip(bounds[:-1], bounds[1:])):
            grams[number] += rows[first:last].T @ rows[first:last]
            moments[number] += rows[first:last].T @ rhs[first:last]
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, blocks, size=(BOOTSTRAP_REPLICATES, blocks))
    samples = []
    for draw in draws:
        gram, moment = grams[draw].sum(axis=0), moments[draw].sum(axis=0)
        scale = np.sqrt(np.maximum(np.diag(gram), 1e-300))
        try:
            theta = np.linalg.solve(gram / np.outer(scale, scale), moment / scale) / scale
        except np.linalg.LinAlgError:
            continue
        m, l, _, k_j = theta[:4]
        backlash = 2.0 * theta[7] / k_j
        omega = math.sqrt(k_j * (1.0 / m + 1.0 / l)) if min(m, l, k_j) > 0 else math.nan
        samples.append([*theta[:7], backlash, omega])
    spread = np.nanstd(np.array(samples), axis=0, ddof=1)
    return dict(zip((*TWO_MASS, "resonance"), map(float, spread)))


# -------------------------------------------------------------------------------------------
# Friction and backlash: the slow triangle

@dataclass(frozen=True)
class FrictionBacklash:
    """Coulomb friction on the motor and backlash of the wire from constant-speed sweeps."""

    coulomb_friction: float        # N
    coulomb_friction_error: float  # N, standard error over the sweeps
    backlash: float                # m
    backlash_error: float          # m
    speeds: np.ndarray             # m/s, motor speed of each sweep
    forces: np.ndarray             # N, mean actuator force k_f u of each sweep
    stretches: np.ndarray          # m, mean y_m - y_p of each sweep


def _sweeps(recording: Recording, triangle: Triangle) -> list[tuple[int, int]]:
    """(first, last) sample of each sweep of the motor from one turn to the next. The motor turns
    later than the reference: at the reference's turn its force falls below the friction, it
    sticks at its extremum until the loop error has changed sign. A sweep runs from leaving one
    extremum (in one half period of the triangle) to arriving at the next; an extremum at the end
    of the record is no turn."""
    half = 0.5 * triangle.period
    plateaus, start, rising = [], triangle.period / 4.0, True   # the reference rises first
    while start < recording.time[-1]:
        window = np.nonzero((recording.time >= start) & (recording.time < start + half))[0]
        position = recording.motor_position[window] * (1.0 if rising else -1.0)
        at = window[np.nonzero(position == position.max())[0]]
        if at[-1] < window[-1]:
            plateaus.append((int(at[0]), int(at[-1])))
        start, rising = start + half, not rising
    return [(leave, arrive) for (_, leave), (arrive, _) in zip(plateaus[:-1], plateaus[1:])]


def sweep_windows(recording: Recording, triangle: Triangle, settle: float = 0.2) -> list[np.ndarray]:
    """Sample indices of the steady part of each sweep (``_sweeps``): from ``settle`` of the
    triangle's half period after the motor turned (the wire crosses its backlash, the loop
    settles) to 5 % of it before the next turn. At least two, one each way."""
    half = 0.5 * triangle.period
    sweeps = _sweeps(recording, triangle)
    if len(sweeps) < 2:
        _fail(f"the record holds {len(sweeps)} sweep(s) between turns of the motor; need at "
              f"least 2, one each way: {triangle.period / 4 + 2 * half:g} s or more of this "
              f"{triangle.period:g} s triangle, plus the loop's lag at each turn")
    t, windows = recording.time, []
    for first, last in sweeps:
        window = np.arange(first, last + 1)
        window = window[(t[window] >= t[first] + settle * half) & (t[window] <= t[last] - 0.05 * half)]
        if len(window) < 2:
            _fail(f"the triangle's sweep from {t[first]:.3g} s to {t[last]:.3g} s is too short to settle")
        windows.append(window)
    return windows


def friction_and_backlash(recording: Recording, triangle: Triangle, motor_damping: float,
                          wire_stiffness: float, load_friction: float,
                          force_constant: float = FORCE_CONSTANT, settle: float = 0.2) -> FrictionBacklash:
    """From the steady part of each sweep of the motor (``sweep_windows``): the motor speed v
    (slope of y_m), the mean actuator force F = k_f u and the mean stretch y_m - y_p. At constant
    speed both masses slide and nothing accelerates, so (docs/plant-model.md)
        F = (F_c + F_cL) sign(v) + k_a v,     y_m - y_p = sign(v) (b/2 + F_cL / k_j)
    (the wire pulls the load against its bearing friction F_cL). Hence
        F_c = sign(v) F - k_a |v| - F_cL,  b = |stretch_up - stretch_down| - 2 F_cL / k_j,
    with k_a, k_j and F_cL from the dynamic fit. Standard errors: spread over sweeps / sqrt(n).
    """
    windows = sweep_windows(recording, triangle, settle)
    t = recording.time
    speeds = np.array([np.polyfit(t[w] - t[w].mean(), recording.motor_position[w], 1)[0] for w in windows])
    forces = np.array([force_constant * float(np.mean(recording.command[w])) for w in windows])
    stretches = np.array([float(np.mean(recording.motor_position[w] - recording.load_position[w])) for w in windows])
    friction = np.sign(speeds) * forces - motor_damping * np.abs(speeds) - load_friction
    gaps = np.abs(np.diff(stretches)) - 2.0 * load_friction / wire_stiffness

    def error(values):
        return float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan
    return FrictionBacklash(float(np.mean(friction)), error(friction), float(np.mean(gaps)), error(gaps),
                            speeds, forces, stretches)


# -------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Identification:
    """Everything ``identify`` estimated; ``plant`` is the identified plant: the two-mass fit, with
    Coulomb friction and backlash from the triangle test when there was one (``friction`` None:
    the two-mass fit's own)."""

    response: FrequencyResponse
    linear_fit: TransferFunctionFit
    two_mass: TwoMassFit
    friction: FrictionBacklash | None
    plant: PlantParameters


def steady_mask(recording: Recording, sweep: Triangle, settle: float = 0.1) -> np.ndarray:
    """Samples of the steady parts of the sweeps (``sweep_windows``): where both masses slide one
    way, so that the Coulomb frictions are constant forces and not distortions."""
    keep = np.zeros(len(recording.time), dtype=bool)
    for window in sweep_windows(recording, sweep, settle):
        keep[window] = True
    return keep


def _for_record(name: str, function, *args):
    """function(*args), its refusal naming the record it was about."""
    try:
        return function(*args)
    except ConfigError as error:
        _fail(f"{name}: {str(error).removeprefix('identification: ')}")


def identify(excitation_record: Recording, signal, triangle_record: Recording | None, triangle: Triangle | None,
             sweep: Triangle | None = None, force_constant: float = FORCE_CONSTANT) -> Identification:
    """The paper's identification: the response (over the steady parts of ``sweep`` when the
    excitation rode on one) and its eq. (2) fit, the two-mass fit, friction and backlash.
    Refused: an excitation record without its excitation (the closed loop needs it as the
    instrument) and a record whose command is at the actuator's limit in more than
    SATURATED_SHARE of the samples (the loop did not apply the excitation)."""
    if excitation_record.excitation is None:
        _fail("the excitation record has no excitation r: the closed-loop estimate needs it as its instrument")
    for name, record in (("excitation", excitation_record), ("triangle", triangle_record)):
        if record is None:
            continue
        share = float(np.mean(np.abs(record.command) >= SATURATED))
        if share > SATURATED_SHARE:
            _fail(f"the command is at the actuator's limit in {share:.0%} of the {name} record: the loop was "
                  "saturated; lower the excitation amplitude or the speed")
    keep = None if sweep is None else _for_record("the excitation record's sweep", steady_mask, excitation_record, sweep)
    response = excitation_response(excitation_record, signal, keep=keep)
    linear_fit = fit_transfer_function(response, force_constant)
    two_mass = fit_two_mass(excitation_record, force_constant)
    model = two_mass.parameters
    if triangle_record is None:
        return Identification(response, linear_fit, two_mass, None, model)
    friction = _for_record("the triangle record", friction_and_backlash, triangle_record, triangle, model.motor_damping,
                           model.wire_stiffness, model.load_coulomb_friction, force_constant)
    plant = model.replace(coulomb_friction=max(friction.coulomb_friction, 0.0),
                          backlash=max(friction.backlash, 0.0))
    return Identification(response, linear_fit, two_mass, friction, plant)
