"""Parametric, nonlinear, on the plant's exact positions: the 2-mass model with friction and
backlash fitted in the time domain, linear in its parameters once the wire's mode is known."""

import math

import numpy as np

from ..plant import PlantParameters
from .record import FORCE_CONSTANT, Recording, _fail
from .results import TWO_MASS, TwoMassFit

__all__ = ["fit_two_mass"]

BOOTSTRAP_BLOCK = 0.1       # s: block length of the bootstrap (residuals are correlated over ms)
BOOTSTRAP_REPLICATES = 200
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
    if recording.readings:
        _fail("the two-mass fit needs the plant's exact positions at every sample, and this record holds the DSP's "
              "readings: fit them by output error (output_error.fit_output_error)")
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

