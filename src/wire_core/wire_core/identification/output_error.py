"""Parametric, nonlinear, on the DSP's readings: the hybrid 2-mass model fitted by output error.

What hardware records is the applied command u (/dsp/pwm, exact) and the sensors' readings
(/dsp/adc: 0.5 mm motor steps, 1.5 mrad output steps, noise). The compiled plant
(``plant.simulate_vectors``), run from rest under a record's applied command, gives the positions
yhat(theta) of a parameter set theta, many sets per call over the cores. The fit minimizes

    V(theta) = sum_records sum_k sum_ch ((y_ch,k - c_ch - yhat_ch,k(theta)) / sigma_ch)^2,

ch the motor and the output channel, c_ch the sensors' zeros (each record's mean residual: solved
in closed form), sigma_ch the readings' noise (quantization and sensor noise: estimated from the
readings, then from the residuals). This is output error with the recorded command as input:
the loop's feedback of the noise into u does not bias it, since yhat_k depends on u before k
only and the reading's error at k is new then. At the true theta the replay is the plant's own
trajectory, so the residuals are the readings' errors alone.

The plant integrates: a slightly wrong friction makes the replay drift (0.3 rad of output in
2.5 s for 1 % of F_c). That drift is information (F_c comes out to 1e-4) but makes V a narrow,
curved valley far from the minimum. Hence the stages:

1. ``starting_guesses``: a rigid-body fit of the low-passed readings, (M + L) a + k_a v +
   (F_c + F_cL) sign(v) = k_f u on the steady parts of the sweep, the stretch's jump between
   sweeps for b, then a grid of resonances, mass splits and wire dampings (and any candidates
   given: the eq. (2)-structure fit's plant) scored by the high-passed V on the first seconds.
2. Levenberg-Marquardt on the high-passed residuals (HIGH_PASS Hz: the drift left out), then
3. on V itself (its first steps damped, FINAL_DAMPING: V starts far above its minimum there, with
   the drift the high-passed stage left, and undamped Gauss-Newton steps that remove the drift
   throw the wire's parameters into a side valley), in z = log(M, k_a, F_c, L, k_j/L, d_j/L, F_cL/L, b): the load's own dynamics
   (k_j/L, d_j/L, F_cL/L: its response to a stretch) and the mass L that scales its reaction on
   the motor, which the records determine last; in these coordinates that sloppy direction is one
   axis, which Levenberg-Marquardt's diagonal scaling then follows.

4. When that fit is not determined (a mass or the stiffness with a standard error above SLOPPY,
   the sign of a side valley along the mass split, where the cost is several thousand above the
   true plant's) or is refused, the grid's other finalists are screened by successive halving:
   each descends SCREEN_STEPS high-passed steps, the lower half of them SCREEN_STEPS more, and so
   on until one is left (13 short descents for 7 finalists); that one's high-passed descent, if it
   ends lower than the first start's, is fitted as in 3, and of the two fits the lower V wins.
5. When every fit so far is refused as a misfit (residuals above MISFIT times the readings'
   noise), the sensors may drift (low-frequency noise, which a constant zero cannot follow): the
   lowest high-passed descent is fitted again with each sensor's zero a piecewise-linear function
   of time (knots DRIFT_KNOTS s apart, fitted by least squares with theta like the constants).
   The drift below about 1 / (2 DRIFT_KNOTS) Hz is then left out of V, and with it some of what
   the replay's own drift tells of the friction: the standard errors say how much.

Finite-difference Jacobians (steps of 1e-4 in z, relative: the replay is smooth in theta at that
scale although friction and backlash switch modes). Stopping: the Gauss-Newton step left is
within TOLERANCE of the minimum in the metric of the standard errors. Standard errors: the block
sandwich A^-1 (sum_b g_b g_b^T) A^-1, A = J^T J, g_b = J_b^T r_b over blocks of SANDWICH_BLOCK s
(residuals of quantized readings are correlated in time where the signal moves slowly), beside
the naive (J^T J)^-1 s^2.
"""

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.signal

from .. import plant as kernel
from ..plant import RANGES, PlantParameters, simulate_vectors
from ..validation import ConfigError
from .record import FORCE_CONSTANT, Recording, _fail
from .results import TWO_MASS, OutputErrorFit, ReplayedRecord, resonance

__all__ = ["starting_guesses", "fit_output_error", "noise_floor", "OUTPUT_ERROR_ITERATIONS"]

STEP = 1e-4                   # finite-difference step in z (natural-log units: relative)
TOLERANCE = 1e-2              # stop when the Gauss-Newton decrease left is below this (0.1 standard error)
START_TOLERANCE = 1.0         # the high-passed stage only needs to come within a standard error of its minimum
OUTPUT_ERROR_ITERATIONS = 60  # Levenberg-Marquardt iterations per stage (the final one's refused after them)
START_DAMPING = 1e-3          # Levenberg-Marquardt's first damping (the high-passed stages)
FINAL_DAMPING = 100.0         # the final stage's: its first steps close to gradient steps
SLOPPY = 0.05                 # a larger relative standard error of M, L or k_j: not determined, try other starts
SCREEN_STEPS = 3              # high-passed steps of each other finalist per round of the screening (halving)
DRIFT_KNOTS = 1.0             # s: the knots of the sensors' drifting zeros (stage 5)
MAX_LOG_STEP = 1.0            # a step changes no parameter by more than a factor e
HIGH_PASS = 8.0               # Hz: the starting stages' residual filter (2nd-order Butterworth)
GRID_SECONDS = 2.0            # s of the first record that score the starting grid
FINALISTS = 8                 # the grid's best, scored again on the whole first record (noisy sensors)
LOW_PASS = 20.0               # Hz: the rigid-body fit's filter (well below any wire resonance)
SANDWICH_BLOCK = 0.1          # s
RESONANCE_MARGIN = 1.5       # the excitation's band must reach this many times the resonance
RESONANCE_SPREAD = 0.02      # a resonance with a larger relative standard error is not determined
MISFIT = 2.0                  # residual rms above this many times the readings' noise: the model does not fit (a
                              # fit at the truth has 1.0 to 1.1; drift, not in the model, is fitted at 2.5 to 3)
LOAD_SHARES = (0.01, 0.02, 0.04, 0.08, 0.16, 0.32)   # L / (M + L) on the grid
DAMPING_RATIOS = (0.05, 0.2, 0.5)                    # of the wire mode, on the grid
RESONANCES = 14                                      # on the grid, log-spaced over the excitation's band
# where TWO_MASS sit in PlantParameters.vector, the compiled kernels' parameters
VECTOR_COLUMNS = [kernel.M, kernel.L, kernel.K_A, kernel.K_J, kernel.D_J, kernel.F_C, kernel.F_CL, kernel.B]


def _physical(z: np.ndarray) -> np.ndarray:
    """(M, L, k_a, k_j, d_j, F_c, F_cL, b) (TWO_MASS order) of z = log(M, k_a, F_c, L, k_j/L, d_j/L, F_cL/L, b)."""
    M, k_a, F_c, L, stiffness, damping, friction, b = np.exp(z)
    return np.array([M, L, k_a, stiffness * L, damping * L, F_c, friction * L, b])


def _coordinates(theta) -> np.ndarray:
    M, L, k_a, k_j, d_j, F_c, F_cL, b = theta
    return np.log([M, k_a, F_c, L, k_j / L, d_j / L, F_cL / L, b])


def _with_resonance(z: np.ndarray) -> np.ndarray:
    """TWO_MASS values of z and their resonance sqrt(k_j (1/M + 1/L)) (``results.resonance`` of
    the plant; on the bare values, so that a difference quotient may step past RANGES)."""
    M, L, k_a, k_j, *rest = theta = _physical(z)
    return np.append(theta, math.sqrt(k_j * (1.0 / M + 1.0 / L)))


def noise_floor(readings: np.ndarray, step: float) -> float:
    """rms of a channel's reading errors from its third differences (20 sigma^2 for white errors; a
    smooth signal adds (w T)^3 of itself), at least step / sqrt(12) (the quantization alone)."""
    third = np.diff(readings, 3)
    return max(math.sqrt(float(np.mean(third ** 2)) / 20.0), step / math.sqrt(12.0))


class _Replay:
    """The records, their applied commands and readings, replayed for many parameter sets at once."""

    def __init__(self, records: list[Recording], base: PlantParameters):
        self.records, self.base = records, base
        self.readings = [np.column_stack([r.motor_position, r.output_angle]) for r in records]
        self.simulations = 0
        self.iterations = 0           # Levenberg-Marquardt iterations (Jacobians) on these records

    def vectors(self, thetas) -> tuple[np.ndarray, np.ndarray]:
        """PlantParameters.vector rows of TWO_MASS values over the base plant, and which are in RANGES."""
        base = np.array(self.base.vector)
        rows = np.repeat(base[None, :], len(thetas), axis=0)
        rows[:, VECTOR_COLUMNS] = thetas
        inside = np.ones(len(thetas), dtype=bool)
        for column, name in zip(range(len(TWO_MASS)), TWO_MASS):
            low, high = RANGES[name]
            inside &= (thetas[:, column] >= low) & (thetas[:, column] <= high)
        return rows, inside & np.all(np.isfinite(thetas), axis=1)

    def positions(self, thetas, record: int, samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(yhat (n, samples, 2): y_m and y at each sample, from rest; ok (n,))."""
        recording = self.records[record]
        samples = samples or len(recording.time)
        rows, ok = self.vectors(np.atleast_2d(thetas))
        out = np.zeros((len(rows), samples, 2))
        if ok.any():
            states, fine = simulate_vectors(rows[ok], recording.command[:samples - 1], recording.sample_period,
                                            recording.command_delay)
            out[ok, 1:, 0], out[ok, 1:, 1] = states[:, :, 0], states[:, :, 2] * recording.k_t
            ok[np.nonzero(ok)[0][~fine]] = False
            self.simulations += int(np.count_nonzero(ok))
        return out, ok


class _Cost:
    """Normalized residuals of parameter sets z: the readings less the replay, less the sensors'
    zeros (``high_pass`` None: constants, or with ``drifting`` piecewise-linear functions of time,
    knots DRIFT_KNOTS s apart, all fitted by least squares) or high-passed (``high_pass`` Hz), over
    ``sigma`` per channel."""

    def __init__(self, replay: _Replay, sigma: np.ndarray, high_pass: float | None = None,
                 samples: int | None = None, drifting: bool = False):
        self.replay, self.sigma, self.samples = replay, np.asarray(sigma, dtype=float), samples
        self.filter = None
        if high_pass is not None:
            period = replay.records[0].sample_period
            self.filter = scipy.signal.butter(2, 2.0 * high_pass * period, "high")
        self.bases = [_drift_basis(len(readings[:samples]), record.sample_period) if drifting else None
                      for readings, record in zip(replay.readings, replay.records)]

    def zeros(self, error: np.ndarray, record: int) -> np.ndarray:
        """The sensors' zeros that fit ``error`` (n, samples, 2) best: its mean, or its projection on
        the record's drift basis."""
        basis = self.bases[record]
        if basis is None:
            return error.mean(axis=1, keepdims=True)
        return np.einsum("sm,nmc->nsc", basis, np.einsum("sm,nsc->nmc", basis, error))

    def residuals(self, zs) -> np.ndarray:
        """(n, N): every record's residuals, channels interleaved per sample; inf where the plant
        could not be run (out of RANGES, Zeno-like switching)."""
        thetas = np.array([_physical(z) for z in zs])
        parts, valid = [], np.ones(len(zs), dtype=bool)
        for number, readings in enumerate(self.replay.readings):
            samples = self.samples or len(readings)
            yhat, ok = self.replay.positions(thetas, number, samples)
            error = readings[None, :samples] - yhat
            if self.filter is None:
                error -= self.zeros(error, number)
            else:
                error = scipy.signal.lfilter(*self.filter, error, axis=1)
            parts.append((error / self.sigma).reshape(len(zs), -1))
            valid &= ok
        residuals = np.concatenate(parts, axis=1)
        residuals[~valid] = np.inf
        return residuals


def _drift_basis(samples: int, period: float) -> np.ndarray:
    """An orthonormal basis (samples, knots) of the piecewise-linear functions with knots every
    DRIFT_KNOTS s over a record (evenly: the nearest count; the constants among them)."""
    time = np.arange(samples) * period
    knots = np.linspace(0.0, time[-1], max(2, round(time[-1] / DRIFT_KNOTS) + 1))
    hats = np.array([np.interp(time, knots, unit) for unit in np.eye(len(knots))]).T
    return np.linalg.qr(hats)[0]


def _levenberg_marquardt(cost: _Cost, z: np.ndarray, tolerance: float, max_iterations: int, stage: str,
                         refuse: bool = True, damping: float = START_DAMPING):
    """Levenberg-Marquardt on the normalized residuals: the Jacobian by forward differences (one
    batch of len(z) replays), two damped steps tried per batch, (A + lambda diag A) dz = -J^T r,
    lambda from ``damping`` on.
    Returns (z, residuals, jacobian at z, iterations); after max_iterations refuses, or with
    ``refuse`` False (a starting stage) returns where it got."""
    residuals = cost.residuals([z])[0]
    if not np.all(np.isfinite(residuals)):
        _fail(f"the output-error fit's {stage} starts at a plant the simulator cannot run ({_describe(z)})")
    value = float(residuals @ residuals)
    for iteration in range(max_iterations + 1):
        cost.replay.iterations += 1
        shifted = cost.residuals([z + STEP * unit for unit in np.eye(len(z))])
        jacobian = ((shifted - residuals) / STEP).T
        if not np.all(np.isfinite(jacobian)):
            _fail(f"the output-error fit's {stage} reached a plant the simulator cannot run ({_describe(z)})")
        gradient, normal = jacobian.T @ residuals, jacobian.T @ jacobian
        newton = np.linalg.lstsq(normal, -gradient, rcond=None)[0]
        left = float(-gradient @ newton)       # the decrease a Gauss-Newton step would bring
        if left < tolerance:
            return z, residuals, jacobian, iteration
        if iteration == max_iterations:
            if not refuse:
                return z, residuals, jacobian, iteration
            break
        scale = np.diag(np.diag(normal))
        while True:
            trials = (damping / 10.0, damping)
            steps = [np.clip(np.linalg.solve(normal + trial * scale, -gradient), -MAX_LOG_STEP, MAX_LOG_STEP)
                     for trial in trials]
            tried = cost.residuals([z + step for step in steps])
            values = np.sum(tried ** 2, axis=1)
            best = int(np.argmin(values))
            if values[best] < value:
                z, residuals, value = z + steps[best], tried[best], float(values[best])
                damping = trials[best] / 3.0 if best == 0 else trials[best]
                break
            damping *= 10.0
            if damping > 1e8:          # no step decreases V: the minimum, as far as the differences tell
                return z, residuals, jacobian, iteration
    _fail(f"the output-error fit did not converge in {max_iterations} iterations ({stage}): the Gauss-Newton step "
          f"left would still lower the cost by {left:.3g} (in units of the readings' noise; converged is below "
          f"{tolerance:g}); the record may not excite the plant enough, or it is not this 2-mass model "
          f"(docs/identification.md)")


def _describe(z) -> str:
    return ", ".join(f"{name} {value:.4g}" for name, value in zip(TWO_MASS, _physical(z)))


def _rigid_body(record: Recording, force_constant: float) -> tuple[float, float, float, float]:
    """(M + L, k_a, F_c + F_cL, stretch jump) from the readings low-passed at LOW_PASS Hz: below the
    wire's resonance both masses move as one, (M + L) a + k_a v + (F_c + F_cL) sign(v) = k_f u, by
    least squares where the output moves at more than half its median speed (the steady parts of
    the sweep); the jump of y_m - y_p between the two directions is b (+ 2 F_cL / k_j)."""
    period = record.sample_period
    b, a = scipy.signal.butter(4, 2.0 * LOW_PASS * period)
    smooth = [scipy.signal.filtfilt(b, a, signal) for signal in (record.command, record.motor_position,
                                                                 record.load_position)]
    velocity = np.gradient(smooth[2], period)
    acceleration = np.gradient(velocity, period)
    moving = np.abs(velocity) > 0.5 * np.median(np.abs(velocity))
    edge = round(0.1 / period)
    moving[:edge] = moving[-edge:] = False
    direction = np.sign(velocity[moving])
    if np.count_nonzero(direction > 0) < edge or np.count_nonzero(direction < 0) < edge:
        _fail("the record does not move the output both ways at a steady speed: the output-error fit's start "
              "needs a sweep (a triangle reference, docs/identification.md)")
    rows = np.column_stack([acceleration[moving], velocity[moving], direction])
    mass, damping, friction = np.linalg.lstsq(rows, force_constant * smooth[0][moving], rcond=None)[0]
    stretch = (smooth[1] - smooth[2])[moving]
    jump = float(np.mean(stretch[direction > 0]) - np.mean(stretch[direction < 0]))
    return float(mass), float(damping), float(friction), jump


def starting_guesses(records: list[Recording], band: tuple[float, float], base: PlantParameters,
                     candidates=(), sigma=None) -> list[np.ndarray]:
    """TWO_MASS values to start the fit from, best first, derived from the records: the rigid-body fit gives
    M + L, k_a, F_c + F_cL (2 % of it on the load) and b; a grid of RESONANCES resonances over
    [4 f0, f1] of the excitation's band (Hz), LOAD_SHARES and DAMPING_RATIOS sets M, L, k_j, d_j;
    the grid and ``candidates`` ({TWO_MASS name: value}, the rest from the rigid-body fit) are
    scored by the high-passed cost of the first GRID_SECONDS of the first record, and its FINALISTS
    best by that cost over the whole first record (on noisy readings 2 s may rank a wrong resonance
    first): the finalists in the order of that cost."""
    record = records[0]
    total, k_a, friction, jump = _rigid_body(record, base.force_constant)
    if total <= 0.0 or k_a <= 0.0 or friction <= 0.0:
        _fail(f"the rigid-body fit of the readings gives no physical start (M + L {total:.3g} kg, k_a {k_a:.3g} N s/m, "
              f"friction {friction:.3g} N): the record does not move the plant enough")
    frictions = dict(coulomb_friction=0.98 * friction, load_coulomb_friction=0.02 * friction, backlash=max(jump, 1e-6))
    grid = []
    for omega, share, ratio in itertools.product(np.geomspace(2 * math.pi * 4 * band[0], 2 * math.pi * band[1],
                                                              RESONANCES), LOAD_SHARES, DAMPING_RATIOS):
        M, L = total * (1.0 - share), total * share
        reduced = M * L / total
        stiffness = omega ** 2 * reduced
        grid.append((M, L, k_a, stiffness, 2.0 * ratio * math.sqrt(stiffness * reduced), *frictions.values()))
    grid += [tuple({**frictions, **candidate}[name] for name in TWO_MASS) for candidate in candidates]
    replay = _Replay(records[:1], base)
    samples = min(len(record.time), round(GRID_SECONDS / record.sample_period))
    sigma = sigma if sigma is not None else _noise_floors(records[0])
    cost = _Cost(replay, sigma, HIGH_PASS, samples)
    scores = np.sum(cost.residuals([_coordinates(theta) for theta in grid]) ** 2, axis=1)
    finalists = [grid[index] for index in np.argsort(scores)[:FINALISTS]]
    whole = np.sum(_Cost(replay, sigma, HIGH_PASS).residuals([_coordinates(theta) for theta in finalists]) ** 2, axis=1)
    return [np.array(finalists[index]) for index in np.argsort(whole)]


def _noise_floors(record: Recording) -> np.ndarray:
    steps = record.sensor_steps or (0.0, 0.0)
    return np.array([noise_floor(record.motor_position, steps[0] or 1e-12),
                     noise_floor(record.output_angle, steps[1] or 1e-12)])


def fit_output_error(records: list[Recording], band: tuple[float, float], force_constant: float = FORCE_CONSTANT,
                     candidates=(), max_iterations: int = OUTPUT_ERROR_ITERATIONS,
                     base: PlantParameters | None = None) -> OutputErrorFit:
    """Fit TWO_MASS (k_f fixed) to the readings of ``records`` (the excitation record first; its
    excitation's ``band`` in Hz) by output error, from ``starting_guesses``; see the module.
    ``base`` gives the fields not fitted (k_f, F_max, r; default eq. (2)'s with ``force_constant``)."""
    base = (base or PlantParameters.identified(force_constant=force_constant)).replace(force_constant=force_constant)
    records = list(records)
    floors = [_noise_floors(record) for record in records]
    sigma = np.mean(floors, axis=0)
    starts = starting_guesses(records, band, base, candidates, sigma)
    replay = _Replay(records, base)
    high_passed = _Cost(replay, sigma, HIGH_PASS)

    def attempt(start, descent, drifting: bool = False) -> _Attempt:
        return _attempt(replay, records, floors, sigma, band, start, descent, max_iterations, drifting)

    def descend(z, iterations: int = max_iterations):
        return _levenberg_marquardt(high_passed, z, START_TOLERANCE, iterations, "high-passed stage", refuse=False)

    def screened(others) -> tuple:
        """(start, z) of the start among ``others`` whose high-passed descent gets lowest, by
        successive halving: each descends SCREEN_STEPS steps, the lower half (rounded up)
        SCREEN_STEPS more from there, and so on until one is left."""
        field = [(start, _coordinates(start)) for start in others]
        while len(field) > 1:
            descents = sorted(((start, descend(z, min(SCREEN_STEPS, max_iterations))) for start, z in field),
                              key=lambda pair: _value(pair[1]))
            field = [(start, descent[0]) for start, descent in descents[:(len(descents) + 1) // 2]]
        return field[0]

    attempts = [attempt(starts[0], descend(_coordinates(starts[0])))]
    if (attempts[0].fit is None or not _determined(attempts[0].fit)) and len(starts) > 1:
        start, z = screened(starts[1:])
        descent = descend(z)
        if _value(descent) < _value(attempts[0].descent):
            attempts.append(attempt(start, descent))
    if all(isinstance(tried.error, Misfit) for tried in attempts):
        lowest = min(attempts, key=lambda tried: _value(tried.descent))
        attempts.append(attempt(lowest.start, lowest.descent, drifting=True))
    fits = [tried for tried in attempts if tried.fit is not None]
    if not fits:
        raise attempts[0].error
    return _counted(min(fits, key=lambda tried: tried.value).fit, replay)


def _value(descent) -> float:
    """V of a high-passed descent's residuals."""
    return float(descent[1] @ descent[1])


def _counted(fit: OutputErrorFit, replay: _Replay) -> OutputErrorFit:
    """``fit`` with the iterations and plant runs of every stage and attempt."""
    return replace(fit, iterations=replay.iterations, simulations=replay.simulations)


class Misfit(ConfigError):
    """A fit refused because its residuals are above MISFIT times the readings' noise."""


def _determined(fit: OutputErrorFit) -> bool:
    """The masses and the stiffness within SLOPPY standard errors (relative): see the module, stage 4."""
    return all(fit.standard_errors[name] <= SLOPPY * getattr(fit.parameters, name)
               for name in ("motor_mass", "load_mass", "wire_stiffness"))


@dataclass(frozen=True)
class _Attempt:
    """The final stage from one start: its high-passed ``descent`` (z, residuals, jacobian,
    iterations), and the fit with its V over sigma (comparable between attempts), or the error that
    refused it."""

    start: np.ndarray
    descent: tuple
    fit: OutputErrorFit | None
    value: float
    error: ConfigError | None


def _attempt(replay: _Replay, records: list[Recording], floors, sigma: np.ndarray, band, start: np.ndarray,
             descent, max_iterations: int, drifting: bool = False) -> _Attempt:
    """The final stage from a high-passed ``descent`` of ``start``, or the ConfigError that refused it."""
    try:
        fit, value = _final_stage(replay, records, floors, sigma, band, start, descent, max_iterations, drifting)
    except ConfigError as error:
        return _Attempt(start, descent, None, math.inf, error)
    return _Attempt(start, descent, fit, value, None)


def _final_stage(replay: _Replay, records: list[Recording], floors, sigma: np.ndarray, band, start: np.ndarray,
                 descent, max_iterations: int, drifting: bool = False) -> tuple[OutputErrorFit, float]:
    """Stage 3 of the module from the high-passed stage's (z, residuals, _, iterations), its checks,
    and the standard errors."""
    z, residuals, _, _ = descent
    _refuse_unexcited(band, resonance(replay.base.replace(**dict(zip(TWO_MASS, _physical(z))))), "")
    settled = residuals.reshape(-1, 2)[round(1.0 / (HIGH_PASS * records[0].sample_period)):]
    noise = sigma * np.sqrt(np.mean(settled ** 2, axis=0))      # the readings' noise, from the residuals
    cost = _Cost(replay, noise, drifting=drifting)
    z, residuals, jacobian, _ = _levenberg_marquardt(cost, z, TOLERANCE, max_iterations, "final stage",
                                                     damping=FINAL_DAMPING)
    naive, sandwich = _covariances(jacobian, residuals, records)
    derivative = np.array([(_with_resonance(z + 1e-6 * unit) - _with_resonance(z - 1e-6 * unit)) / 2e-6
                           for unit in np.eye(len(z))]).T
    names = (*TWO_MASS, "resonance")
    errors = [dict(zip(names, map(float, np.sqrt(np.diag(derivative @ c @ derivative.T))))) for c in (sandwich, naive)]
    theta = _physical(z)
    parameters = replay.base.replace(**dict(zip(TWO_MASS, map(float, theta))))
    replayed = []
    for number, record in enumerate(records):
        yhat = replay.positions(theta[None, :], number)[0][0]
        error = replay.readings[number] - yhat
        zeros = cost.zeros(error[None], number)[0]
        replayed.append(ReplayedRecord(yhat, error.mean(axis=0), np.sqrt(np.mean((error - zeros) ** 2, axis=0)),
                                       floors[number], np.broadcast_to(zeros, error.shape).copy() if drifting else None))
    fit = OutputErrorFit(parameters, errors[0], errors[1], replay.base.replace(**dict(zip(TWO_MASS, map(float, start)))),
                         0, 0, tuple(replayed))     # the counts: ``_counted``
    misfit = max(record.residual_rms[1] / record.noise_floor[1] for record in replayed)
    if misfit > MISFIT:
        _fail(f"the identified model does not explain the readings: the output's residual is {misfit:.3g} times the "
              "readings' own noise (a plant that changed during the run, a sensor fault, sensors that drift more "
              "than about a step in a second, or no 2-mass plant)", Misfit)
    peak, spread = resonance(parameters), errors[0]["resonance"]
    _refuse_unexcited(band, peak, f" (+- {spread:.2g} rad/s)")
    if spread > RESONANCE_SPREAD * peak:
        _fail(f"the record does not determine the resonance: {peak:.0f} +- {spread:.2g} rad/s (more than "
              f"{RESONANCE_SPREAD:.0%}); excite it longer or harder (docs/identification.md)")
    value = float(np.sum((residuals.reshape(-1, 2) * (noise / sigma)) ** 2))
    return fit, value


def _refuse_unexcited(band: tuple[float, float], peak: float, spread: str) -> None:
    """Refuse a record whose excitation (``band``, Hz) does not reach RESONANCE_MARGIN times the
    resonance ``peak`` (rad/s) the fit finds: checked after the high-passed stage already, whose
    resonance is close, and again at the end."""
    if 2.0 * math.pi * band[1] < RESONANCE_MARGIN * peak:
        _fail(f"the record does not excite the resonance: its excitation reaches {band[1]:g} Hz "
              f"({2 * math.pi * band[1]:.0f} rad/s), less than {RESONANCE_MARGIN:g} times the resonance the fit "
              f"finds from transients alone ({peak:.0f} rad/s{spread}); excite beyond it (the shipped multisine "
              "reaches 300 Hz: docs/identification.md)")


def _covariances(jacobian, residuals, records) -> tuple[np.ndarray, np.ndarray]:
    """(naive (J^T J)^-1 s^2, block sandwich) of z; blocks of SANDWICH_BLOCK s in each record, the
    sandwich scaled by G/(G - 1) for G blocks."""
    inverse = np.linalg.inv(jacobian.T @ jacobian)
    count, size = len(residuals), len(jacobian[0])
    offsets = 2 * len(records)                    # the sensors' zeros fitted with theta
    naive = inverse * float(residuals @ residuals) / (count - size - offsets)
    labels, first, label = np.empty(count, dtype=int), 0, 0
    for record in records:
        samples = 2 * len(record.time)
        block = 2 * max(1, round(SANDWICH_BLOCK / record.sample_period))
        labels[first:first + samples] = label + np.arange(samples) // block
        label, first = int(labels[first + samples - 1]) + 1, first + samples
    scores = np.array([np.bincount(labels, weights=jacobian[:, j] * residuals, minlength=label)
                       for j in range(size)]).T
    sandwich = inverse @ (scores.T @ scores) @ inverse * label / (label - 1)
    return naive, sandwich
