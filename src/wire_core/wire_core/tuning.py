"""Automatic tuning of the observer-based law and LQG design of the sliding-mode law (pure core).

Observer (paper 5.2: "every value is set at the point where the highest gain is obtained and the
stability is kept"): an exhaustive grid over the Q-filter order and cutoff and the PD gains. Every
candidate is closed around the linear nominal plant (eq. 1, ZOH at the law's period; the DSP's
output delay and the sensor quantization left out) and kept if the discrete loop is stable with
margins; the kept ones are ranked by the loop gain at the square wave's fundamental, and the best
are confirmed in that order by short nonlinear offline runs until one passes.

Sliding mode (paper 3.2, 5.2): hyperplane by LQ design on the regular form, steady-state Kalman
filter from the two quantized positions, reaching law with a boundary layer, at 1 ms.

Both produce a coefficient document whose ``provenance`` records the design inputs, the search
and the result; ``render`` turns it into deterministic text (no timestamps, repr floats, fixed
key order), so a rerun gives a byte-identical file.
"""

from dataclasses import dataclass
import itertools
import math

import numpy as np
import scipy.linalg
import scipy.signal
import yaml

from .experiment import offline_run
from .laws import build_law
from .margins import loop_margins
from .metrics import tracking_metrics
from .plant import PAPER_DENOMINATOR, PAPER_NUMERATOR, PlantParameters
from .reference import Reference

TICK = 200e-6                       # plant tick of the offline runs (s)
FUNDAMENTAL = 2.0 * math.pi * 0.5   # rad/s, the 0.5 Hz square wave's fundamental
LOAD_LSB = 0.0015                   # rad, output-angle sensor resolution
MOTOR_LSB = 0.5e-3                  # m, motor-position sensor resolution
STEP_HORIZON = 1.0                  # s, small-signal step response window (one plateau)


# ---------------------------------------------------------------------------------------------
# Linear analysis of any law against the nominal plant
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class NominalPlant:
    """Eq. (1) ZOH-discretized at ``period``; measurements [y_m (m), y (rad)]."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    period: float

    @classmethod
    def of(cls, params: PlantParameters, period: float) -> "NominalPlant":
        key = (params, float(period))
        if key not in _PLANTS:
            a, b, _, _ = params.linear_state_space()
            c = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, params.k_t, 0.0]])
            ad, bd, _, _, _ = scipy.signal.cont2discrete((a, b, c, np.zeros((2, 1))), period, method="zoh")
            _PLANTS[key] = cls(ad, bd, c, float(period))
        return _PLANTS[key]


_PLANTS: dict = {}


def closed_loop(law, plant: NominalPlant):
    """(A, B_r, B_noise, C_u, D_noise) of law + plant: states [plant x, law x]; inputs the
    reference and noise added to the two measurements; output u."""
    a, b, c, d = law.linear_model()
    b_r, b_m, d_r, d_m = b[:, :1], b[:, 1:], d[:, :1], d[:, 1:]
    A = np.block([[plant.a + plant.b @ d_m @ plant.c, plant.b @ c], [b_m @ plant.c, a]])
    B_r = np.vstack([plant.b @ d_r, b_r])
    B_noise = np.vstack([plant.b @ d_m, b_m])
    C_u = np.hstack([d_m @ plant.c, c])
    return A, B_r, B_noise, C_u, d_m


class LoopGain:
    """L(e^{j omega T}) = -K P, the loop broken at the plant input (u), evaluated through a complex
    Schur form of the open loop (back substitution, vectorized over frequency)."""

    def __init__(self, law, plant: NominalPlant):
        a, b, c, d = law.linear_model()
        b_m, d_m = b[:, 1:], d[:, 1:]
        n, m = plant.a.shape[0], a.shape[0]
        A = np.block([[plant.a, np.zeros((n, m))], [b_m @ plant.c, a]])
        B = np.vstack([plant.b, np.zeros((m, 1))])
        C = -np.hstack([d_m @ plant.c, c])
        self._t, u = scipy.linalg.schur(A, output="complex")
        self._b = (u.conj().T @ B)[:, 0]
        self._c = (C @ u)[0]
        self.period = plant.period

    def __call__(self, omega) -> np.ndarray:
        z = np.exp(1j * np.atleast_1d(np.asarray(omega, dtype=float)) * self.period)
        t, size = self._t, self._t.shape[0]
        x = np.zeros((size, z.size), dtype=complex)
        for i in range(size - 1, -1, -1):
            x[i] = (self._b[i] + (t[i, i + 1:, None] * x[i + 1:]).sum(axis=0)) / (z - t[i, i])
        return self._c @ x


def margins(law, plant: NominalPlant, points: int = 1200) -> dict:
    """Gain margins up and down (dB), phase margin (deg), crossover, gain at the fundamental, of
    L(e^{jwT}) from 0.1 rad/s to the Nyquist frequency (``margins.loop_margins``).

    The closed loop with the controller scaled by k loses stability where k L(e^{jwT}) = -1, so
    the gain margins are read off the crossings of the negative real axis: up = the smallest
    -1/L > 1, down = the largest -1/L < 1 (inf when there is none).
    """
    loop = LoopGain(law, plant)
    found = loop_margins(loop, 0.1, math.pi / plant.period, points, nyquist=True)
    up, lower, phase = found["gain_margin_db"], found["lower_gain_margin_db"], found["phase_margin_deg"]
    return {"gain_margin_up_db": math.inf if up is None else up,
            "gain_margin_down_db": math.inf if lower is None else -lower,
            "phase_margin_deg": 180.0 if phase is None else phase,
            "crossover_rad_s": found["crossover_rad_s"],
            "gain_at_fundamental_db": 20.0 * math.log10(abs(loop(FUNDAMENTAL)[0]))}


def command_noise(law, plant: NominalPlant) -> float:
    """RMS of u caused by the sensor quantization, modelled as white noise of variance
    resolution^2 / 12 on each measurement, through the closed loop (discrete H2 norm)."""
    A, _, B_noise, C_u, D_noise = closed_loop(law, plant)
    variance = 0.0
    for column, lsb in ((0, MOTOR_LSB), (1, LOAD_LSB)):
        b = B_noise[:, column:column + 1]
        gramian = scipy.linalg.solve_discrete_lyapunov(A, b @ b.T, method="bilinear")
        variance += lsb ** 2 / 12.0 * float((C_u @ gramian @ C_u.T)[0, 0] + D_noise[0, column] ** 2)
    return math.sqrt(variance)


def step_response(law, plant: NominalPlant, horizon: float = STEP_HORIZON) -> np.ndarray:
    """Output angle y after a unit reference step, linear loop, one value per sample from k = 0.

    x_k = sum_{i<k} A^i b is built by doubling: x_{m+j} = A^m x_j + x_m.
    """
    A, B_r, _, _, _ = closed_loop(law, plant)
    count = round(horizon / plant.period)
    states = np.zeros((A.shape[0], 1))            # x_0 = 0
    states = np.hstack([states, B_r])             # x_1 = b
    while states.shape[1] < count:
        m = states.shape[1] - 1
        power_m = np.linalg.matrix_power(A, m)
        states = np.hstack([states, power_m @ states[:, 1:] + states[:, -1:]])
    pick = np.zeros(A.shape[0])
    pick[:plant.c.shape[1]] = plant.c[1]
    return pick @ states[:, :count]


def analyse(law, params: PlantParameters, limits: dict | None = None) -> dict:
    """Pole radius, margins, command noise and small-signal step overshoot of a law on the
    nominal plant at its own period. With ``limits`` the analysis stops at the first failed one
    and ``feasible`` says whether all held."""
    plant = NominalPlant.of(params, law.sample_period)
    A = closed_loop(law, plant)[0]
    radius = float(np.max(np.abs(np.linalg.eigvals(A))))
    report = {"pole_radius": radius, "stable": radius < 1.0, "feasible": False}
    if not report["stable"]:
        return report
    report.update(margins(law, plant))
    if limits and (min(report["gain_margin_up_db"], report["gain_margin_down_db"]) < limits["gain_margin_db"]
                   or report["phase_margin_deg"] < limits["phase_margin_deg"]):
        return report
    report["command_noise_rms"] = command_noise(law, plant)
    if limits and report["command_noise_rms"] > limits["command_noise_rms"]:
        return report
    step = step_response(law, plant)
    overshoot = float(np.max(step)) - 1.0
    report["step_overshoot_percent"] = 100.0 * overshoot if overshoot > 1e-9 else 0.0
    report["step_final_value"] = float(step[-1])
    report["feasible"] = bool(limits) and report["step_overshoot_percent"] <= limits["step_overshoot_percent"]
    return report


# ---------------------------------------------------------------------------------------------
# Offline nonlinear runs
# ---------------------------------------------------------------------------------------------

def square_wave_run(document: dict, params: PlantParameters, duration: float, reference=None):
    """(trace, metrics) of a coefficient document on the nonlinear plant, 0.5 Hz square wave,
    the DSP sampling at the law's own period."""
    reference = reference or Reference()
    trace = offline_run(build_law(document), reference, duration, params, tick=TICK)
    return trace, tracking_metrics(trace.time, trace.reference, trace.load_angle, reference)


def bounded(trace, reference: Reference, limit: float) -> bool:
    """|y - r| stays below ``limit`` rad over the last half of every plateau."""
    duration = len(trace) * TICK
    for start, end, level in reference.plateaus(duration):
        late = (trace.time >= 0.5 * (start + end)) & (trace.time < end)
        if late.any() and (not np.all(np.isfinite(trace.load_angle[late]))
                           or np.max(np.abs(trace.load_angle[late] - level)) > limit):
            return False
    return True


# ---------------------------------------------------------------------------------------------
# Observer-based law: grid search
# ---------------------------------------------------------------------------------------------

OBSERVER_PERIOD = 200e-6            # s (paper 5.2)
OBSERVER_GRID = {
    "filter_order": (2.0, 3.0),
    "filter_cutoff": (20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0),   # rad/s
    "kp": (0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0),                              # 1/rad
    "kd": (0.005, 0.01, 0.02, 0.03, 0.04),                                  # s/rad
}
OBSERVER_FIXED = {"derivative_time_constant": 0.003}   # s, as the PD law
OBSERVER_LIMITS = {
    "gain_margin_db": 6.0,             # both ways: stable for any controller gain scale in [1/2, 2]
    "phase_margin_deg": 30.0,
    "command_noise_rms": 0.01,         # u RMS from the sensor quantization (paper: noise sensitivity)
    "step_overshoot_percent": 20.0,    # small-signal step, linear loop
}
OBSERVER_CONFIRMATION = {
    "duration": 2.0,                   # s of the 0.5 Hz square wave: one up and one down step
    "max_candidates": 8,               # confirmation runs at most, best ranked first
    # friction alone (backlash removed): the steady-state error must be within 2 LSB of 0.0015 rad
    "friction_only_steady_state_error": 2 * LOAD_LSB,
    # full plant: bounded. The load is free inside the 0.3 mm gap (+-0.03 rad at the output) and
    # the observer's integral action hunts it; late in every plateau |y - r| must stay < 0.1 rad
    "full_plant_late_error": 0.1,
}


def observer_document(params: PlantParameters, coefficients: dict, provenance=None) -> dict:
    values = dict(OBSERVER_FIXED, nominal_mass=params.motor_mass + params.load_mass,
                  force_constant=params.force_constant, angle_per_metre=params.k_t)
    values.update(coefficients)
    document = {"law": "observer", "sample_period": OBSERVER_PERIOD, "coefficients": values}
    if provenance is not None:
        document["provenance"] = provenance
    return document


def screen_observer(params: PlantParameters, grid=OBSERVER_GRID, limits=OBSERVER_LIMITS, progress=None):
    """Every grid point analysed on the nominal plant: [(index, coefficients, report)] in grid order."""
    names = list(grid)
    points = list(itertools.product(*(grid[name] for name in names)))
    results = []
    for index, values in enumerate(points):
        coefficients = dict(zip(names, values))
        law = build_law(observer_document(params, coefficients))
        results.append((index, coefficients, analyse(law, params, limits)))
        if progress:
            progress("linear screen", index + 1, len(points))
    return results


def rank(results) -> list:
    """Feasible candidates, highest gain at the fundamental first (0.01 dB resolution; ties in
    grid order)."""
    kept = [entry for entry in results if entry[2]["feasible"]]
    return sorted(kept, key=lambda entry: (-round(entry[2]["gain_at_fundamental_db"], 2), entry[0]))


def confirm_observer(params: PlantParameters, coefficients: dict, confirmation=OBSERVER_CONFIRMATION) -> dict:
    """Short nonlinear runs of one candidate: friction alone (backlash removed), then the full plant."""
    document = observer_document(params, coefficients)
    duration, reference = confirmation["duration"], Reference()
    _, friction = square_wave_run(document, params.replace(backlash=0.0), duration)
    result = {"friction_only_steady_state_error": friction["steady_state_error"]}
    result["passed"] = friction["steady_state_error"] <= confirmation["friction_only_steady_state_error"]
    if result["passed"]:
        trace, full = square_wave_run(document, params, duration, reference)
        result.update(full_plant_steady_state_error=full["steady_state_error"],
                      full_plant_overshoot_percent=full["overshoot_percent"],
                      full_plant_rms_error=full["rms_error"])
        result["passed"] = bounded(trace, reference, confirmation["full_plant_late_error"])
    return result


def tune_observer(params: PlantParameters | None = None, progress=None) -> dict:
    """The observer coefficient document: screen the grid, rank, confirm in order."""
    params = params or PlantParameters.identified()
    results = screen_observer(params, progress=progress)
    ranking = rank(results)
    confirmations, winner = [], None
    for place, (index, coefficients, report) in enumerate(ranking[:OBSERVER_CONFIRMATION["max_candidates"]]):
        if progress:
            progress("nonlinear confirmation", place + 1, min(len(ranking), OBSERVER_CONFIRMATION["max_candidates"]))
        outcome = confirm_observer(params, coefficients)
        confirmations.append({"rank": place + 1, "coefficients": coefficients, **rounded(outcome)})
        if outcome["passed"]:
            winner = (place + 1, coefficients, report)
            break
    if winner is None:
        raise RuntimeError(f"observer tuning: none of the best {len(confirmations)} candidates passed the "
                           "nonlinear confirmation")
    place, coefficients, report = winner
    provenance = {
        "method": "wire_core.tuning.tune_observer: exhaustive grid, linear screen, nonlinear confirmation",
        "plant": plant_provenance(params),
        "nominal_model": "P_M = k_f k_t / (M_n s^2), M_n = M + L (output-angle coordinate)",
        "linear_check": (f"eq. (1) ZOH at {OBSERVER_PERIOD!r} s with the law's linear_model(); "
                         "output delay and sensor quantization ignored"),
        "grid": {name: list(values) for name, values in OBSERVER_GRID.items()},
        "fixed": dict(OBSERVER_FIXED),
        "objective": f"maximize |L| at {FUNDAMENTAL:.6g} rad/s (0.5 Hz), loop broken at the plant input",
        "constraints": dict(OBSERVER_LIMITS),
        "candidates": len(results),
        "stable": sum(entry[2]["stable"] for entry in results),
        "feasible": len(ranking),
        "confirmation_criteria": dict(OBSERVER_CONFIRMATION),
        "confirmations": confirmations,
        "chosen": {"rank": place, **rounded(report_summary(report))},
    }
    return tidy(observer_document(params, coefficients, provenance))


# ---------------------------------------------------------------------------------------------
# Sliding-mode law: LQG design
# ---------------------------------------------------------------------------------------------

SMC_DESIGN = {
    "sample_period": 1e-3,          # s (paper 5.2: the motor potentiometer's resolution is low)
    # LQ weights on the error state in output-angle units k_t (e_m, v_m, e_p, v_p) (rad, rad/s):
    # the output angle, and the motor speed as the price of the virtual input
    "state_weights": (0.0, 5.0e-4, 1.0, 0.0),
    "process_noise_rms": 0.1,       # command units, white, held over the period (enters as B w)
    "switching_gain": 0.5,          # eta, command units (8.5 N against 6 N of Coulomb friction)
    "reaching_pole": 0.5,           # s+ = reaching_pole * s inside the boundary layer
}
SMC_CONFIRMATION = {"duration": 2.0, "late_error": 0.3}   # bounded: |y - r| < 0.3 rad late in a plateau


def regular_form(b: np.ndarray) -> np.ndarray:
    """Orthogonal T with T b = (0, ..., 0, beta): Householder QR of b, first row moved last."""
    q, _ = scipy.linalg.qr(b.reshape(-1, 1))
    return np.roll(q.T, -1, axis=0)


def smc_design(params: PlantParameters, design=SMC_DESIGN) -> tuple[dict, dict]:
    """(coefficients, summary) of the sliding-mode law."""
    import control

    period = design["sample_period"]
    plant = NominalPlant.of(params, period)
    a, b, c = plant.a, plant.b, plant.c
    k_t = params.k_t
    rest = np.array([1.0 / k_t, 0.0, 1.0 / k_t, 0.0])
    # hyperplane: LQ on the regular form of the model in output-angle units (x_s = k_t x: rad,
    # rad/s), z = T x_s, with z2 (the coordinate u drives) as the virtual input of z1
    t = regular_form(k_t * b[:, 0])
    a_z = t @ a @ t.T                                     # A is unchanged by the uniform scaling
    q_z = t @ np.diag(design["state_weights"]) @ t.T
    q_z = 0.5 * (q_z + q_z.T)                             # symmetric to the last bit
    n = a.shape[0] - 1
    k1, _, _ = control.dlqr(a_z[:n, :n], a_z[:n, n:], q_z[:n, :n], q_z[n:, n:], q_z[:n, n:])
    k1 = np.asarray(k1)
    raw = k_t * (np.hstack([k1[0], [1.0]]) @ t)           # s = z2 + K1 z1, back in SI state units
    hyperplane = raw / float(raw @ rest)                  # s in rad: S x_r = 1
    sliding_poles = np.linalg.eigvals(a_z[:n, :n] - a_z[:n, n:] @ k1)
    # steady-state Kalman filter from the two quantized positions
    measurement_noise = np.diag([MOTOR_LSB ** 2 / 12.0, LOAD_LSB ** 2 / 12.0])
    process_noise = design["process_noise_rms"] ** 2 * (b @ b.T)
    prior = scipy.linalg.solve_discrete_are(a.T, c.T, process_noise, measurement_noise)
    gain = prior @ c.T @ np.linalg.inv(c @ prior @ c.T + measurement_noise)
    sb = float(hyperplane @ b[:, 0])
    eta = float(design["switching_gain"])
    phi = sb * eta / (1.0 - design["reaching_pole"])
    coefficients = {
        "design_period": float(period),
        "model_a": a, "model_b": b[:, 0], "model_c": c,
        "kalman_gain": gain, "hyperplane": hyperplane, "reference_state": rest,
        "switching_gain": eta, "boundary_layer": phi,
    }
    summary = {"sliding_poles": sliding_poles,
               "estimator_poles": np.linalg.eigvals(a @ (np.eye(a.shape[0]) - gain @ c)),
               "hyperplane_times_b": sb}
    return coefficients, summary


def tune_smc(params: PlantParameters | None = None, progress=None) -> dict:
    """The sliding-mode coefficient document: LQG design, linear check, one nonlinear run."""
    params = params or PlantParameters.identified()
    coefficients, summary = smc_design(params)
    document = {"law": "smc", "sample_period": SMC_DESIGN["sample_period"], "coefficients": coefficients}
    if progress:
        progress("linear check", 1, 2)
    report = analyse(build_law(document), params)
    if not report["stable"]:
        raise RuntimeError(f"smc design: the nominal closed loop is unstable (pole radius {report['pole_radius']})")
    if progress:
        progress("nonlinear confirmation", 2, 2)
    reference = Reference()
    trace, metrics = square_wave_run(document, params, SMC_CONFIRMATION["duration"], reference)
    if not bounded(trace, reference, SMC_CONFIRMATION["late_error"]):
        raise RuntimeError("smc design: the nonlinear square-wave run is not bounded")
    period = SMC_DESIGN["sample_period"]
    document["provenance"] = {
        "method": "wire_core.tuning.tune_smc: LQ hyperplane on the regular form, steady-state Kalman filter",
        "plant": plant_provenance(params),
        "design": {key: (list(value) if isinstance(value, tuple) else value) for key, value in SMC_DESIGN.items()},
        "measurement_noise_variance": [MOTOR_LSB ** 2 / 12.0, LOAD_LSB ** 2 / 12.0],
        "hyperplane_times_b": rounded(summary["hyperplane_times_b"]),
        "sliding_poles_rad_s": rounded(continuous_poles(summary["sliding_poles"], period)),
        "estimator_poles_rad_s": rounded(continuous_poles(summary["estimator_poles"], period)),
        "linear_check": rounded(report_summary(report)),
        "confirmation": {"duration": SMC_CONFIRMATION["duration"], "late_error_limit": SMC_CONFIRMATION["late_error"],
                         **rounded({key: metrics[key] for key in ("steady_state_error", "overshoot_percent",
                                                                   "rms_error")})},
    }
    return tidy(document)


# ---------------------------------------------------------------------------------------------
# Documents and files
# ---------------------------------------------------------------------------------------------

TUNERS = {"observer": tune_observer, "smc": tune_smc}
PROVENANCE_DIGITS = 6   # significant digits of computed results in provenance (coefficients: exact)


def plant_provenance(params: PlantParameters) -> dict:
    return {"identified_from": "eq. (2)", "numerator": list(PAPER_NUMERATOR),
            "denominator": list(PAPER_DENOMINATOR), "force_constant": params.force_constant,
            "motor_mass": params.motor_mass, "load_mass": params.load_mass}


def continuous_poles(poles, period: float) -> list:
    """ln(z)/T of discrete poles, as [real, imag] pairs sorted by magnitude then imaginary part."""
    s = np.log(np.asarray(poles, dtype=complex)) / period
    return [[float(p.real), float(p.imag)] for p in sorted(s, key=lambda p: (round(abs(p), 6), p.imag))]


def report_summary(report: dict) -> dict:
    keys = ("pole_radius", "gain_margin_up_db", "gain_margin_down_db", "phase_margin_deg", "crossover_rad_s",
            "gain_at_fundamental_db", "command_noise_rms", "step_overshoot_percent", "step_final_value")
    return {key: report[key] for key in keys if key in report}


def _plain(value):
    """numpy -> built-in types, recursively."""
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(item) for item in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot write {type(value).__name__} to a coefficient file")


def rounded(value, digits: int = PROVENANCE_DIGITS):
    """Computed results for provenance: floats to ``digits`` significant digits, recursively."""
    value = _plain(value)
    if isinstance(value, dict):
        return {key: rounded(item, digits) for key, item in value.items()}
    if isinstance(value, list):
        return [rounded(item, digits) for item in value]
    if isinstance(value, float) and math.isfinite(value) and value != 0.0:
        return float(f"{value:.{digits - 1}e}")
    return value


def tidy(document: dict) -> dict:
    """Built-in types only, coefficients in the law's schema order."""
    from .laws import LAWS

    coefficients = _plain(document["coefficients"])
    order = list(LAWS[document["law"]].schema)
    result = {"law": document["law"], "sample_period": float(document["sample_period"]),
              "coefficients": {key: coefficients[key] for key in order if key in coefficients}}
    if "provenance" in document:
        result["provenance"] = _plain(document["provenance"])
    return result


class _Dumper(yaml.SafeDumper):
    """Mappings in block style, lists of numbers in flow style."""


_Dumper.add_representer(dict, lambda dumper, data: dumper.represent_mapping(
    "tag:yaml.org,2002:map", data.items(), flow_style=False))
_Dumper.add_representer(list, lambda dumper, data: dumper.represent_sequence(
    "tag:yaml.org,2002:seq", data, flow_style=not any(isinstance(item, dict) for item in data)))


HEADER = ("# Written by wire_core.tuning (rerun: wire-sim tune {law}); do not edit by hand.\n"
          "# Coefficients are exact (repr floats); computed results in provenance have 6 significant digits.\n")


def render(document: dict) -> str:
    """Deterministic YAML text of a coefficient document."""
    body = yaml.dump(tidy(document), Dumper=_Dumper, sort_keys=False, width=100, allow_unicode=False)
    return HEADER.format(law=document["law"]) + body


def tune(law: str, params: PlantParameters | None = None, progress=None) -> dict:
    """The coefficient document of ``law`` ("observer" or "smc")."""
    if law not in TUNERS:
        raise ValueError(f"tune: no automatic tuning for law {law!r} (known: {', '.join(sorted(TUNERS))})")
    return TUNERS[law](params, progress)
