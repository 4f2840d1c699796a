"""Observer-based and sliding-mode laws: realizations against independent computations, linear
models, closed-loop stability, nonlinear square-wave behaviour, file checks, reproducible tuning."""

import argparse
import math
import sys

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
import yaml

from wire_core import tuning
from wire_core.laws import Measurement, build_law, load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import ConfigError

from conftest import REPO

sys.path.insert(0, str(REPO / "src" / "wire_bringup"))
from wire_bringup import tune as tune_cli  # noqa: E402  (pure module: no ROS import)

CONTROLLERS = REPO / "config" / "controllers"
PARAMS = PlantParameters.identified()
LSB = 0.0015  # rad, output-angle sensor resolution


def committed(name: str) -> dict:
    return yaml.safe_load((CONTROLLERS / f"{name}.yaml").read_text())


def zoh(a, b, period):
    """Exact zero-order hold through the matrix exponential of the augmented matrix."""
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a, b
    phi = scipy.linalg.expm(augmented * period)
    return phi[:n, :n], phi[:n, n:]


def nominal_plant(period):
    """Eq. (1) discretized here (not with the tuning code); measurements [y_m, y]."""
    a, b, _, _ = PARAMS.linear_state_space()
    ad, bd = zoh(a, b, period)
    c = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, PARAMS.k_t, 0.0]])
    return ad, bd, c


def closed_loop_matrix(law, plant_gain=1.0):
    """Plant with its input scaled by plant_gain, closed with law.linear_model() (r = 0)."""
    ad, bd, c = nominal_plant(law.sample_period)
    a, b, cc, d = law.linear_model()
    bm, dm = b[:, 1:], d[:, 1:]
    bd = plant_gain * bd
    return np.block([[ad + bd @ dm @ c, bd @ cc], [bm @ c, a]])


# ---------------------------------------------------------------------------------------------
# Discrete realizations against independent computations
# ---------------------------------------------------------------------------------------------

def observer_reference(document, angles, applied, reference):
    """Raw commands u = u_pd - d_hat of the observer law, d_hat = Q s^2/k_n y - Q u_applied: Q P_M^-1
    and Q each ZOH-discretized by scipy as transfer functions, the PD derivative bilinear, lfilter."""
    c, period = document["coefficients"], document["sample_period"]
    n, w = int(c["filter_order"]), c["filter_cutoff"]
    k_n = c["force_constant"] * c["angle_per_metre"] / c["nominal_mass"]
    denominator = np.poly(np.full(n, -w))
    num_y, den_y, _ = scipy.signal.cont2discrete(([w ** n / k_n, 0.0, 0.0], denominator), period, method="zoh")
    num_u, den_u, _ = scipy.signal.cont2discrete(([w ** n], denominator), period, method="zoh")
    num_d, den_d, _ = scipy.signal.cont2discrete(([c["kd"], 0.0], [c["derivative_time_constant"], 1.0]), period,
                                                 method="bilinear")
    disturbance = (scipy.signal.lfilter(np.ravel(num_y), den_y, angles)
                   - scipy.signal.lfilter(np.ravel(num_u), den_u, applied))
    return c["kp"] * (reference - angles) - scipy.signal.lfilter(np.ravel(num_d), den_d, angles) - disturbance


def run_observer(law, angles, reference, limit=math.inf):
    """Raw commands of the law and the commands applied after saturation to +-limit (reset at rest
    at zero reference and command: the filter starts at zero)."""
    law.reset(Measurement(0.0, 0.0), 0.0, 0.0)
    raw, applied = [], []
    for angle in angles:
        raw.append(law.update(Measurement(0.0, angle), reference))
        applied.append(min(max(raw[-1], -limit), limit))
        law.track(applied[-1])
    return np.array(raw), np.array(applied)


@pytest.mark.parametrize("period", [200e-6, 400e-6])
def test_observer_matches_scipy_discretization_of_its_continuous_filter(period):
    """The law's state-space realization at two sample periods against scipy's transfer functions."""
    document = committed("observer")
    document["sample_period"] = period
    rng = np.random.default_rng(1)
    angles = 0.002 * rng.standard_normal(600) + 0.01 * np.sin(np.arange(600) * 0.03)
    raw, applied = run_observer(build_law(document), angles, 0.01)
    assert np.max(np.abs(raw)) < 1.0   # linear region
    expected = observer_reference(document, angles, applied, 0.01)
    assert np.allclose(raw, expected, rtol=0, atol=1e-10 * np.max(np.abs(raw)))


def test_observer_anti_windup_drives_the_observer_with_the_applied_command():
    """Saturated for most of the run: the raw commands are those of the filter fed with the
    applied (clipped) commands, not with its own raw ones."""
    document = committed("observer")
    angles = np.minimum(np.arange(1500) * 2e-4, 0.25)
    raw, applied = run_observer(build_law(document), angles, 1.0, limit=1.0)
    assert np.mean(raw > 1.0) > 0.5
    assert np.allclose(raw, observer_reference(document, angles, applied, 1.0), rtol=0, atol=1e-9)
    assert not np.allclose(raw, observer_reference(document, angles, raw, 1.0), rtol=0, atol=1e-3)


@pytest.mark.parametrize("name, rejects", [("observer", True), ("pd", False)])
def test_a_constant_force_disturbance_leaves_no_static_error_with_the_observer(name, rejects):
    """Static gain from a constant force at the plant input (Coulomb friction) to the output angle
    in the linear closed loop: zero with the observer's integral action, kf/(kp kt ...) with PD."""
    law = load_law_file(CONTROLLERS / f"{name}.yaml")
    ad, bd, _ = nominal_plant(law.sample_period)
    loop = closed_loop_matrix(law)
    disturbance = np.concatenate([bd[:, 0], np.zeros(loop.shape[0] - 4)])   # enters like u
    rest = np.linalg.solve(np.eye(loop.shape[0]) - loop, disturbance)         # x = A x + B d
    static = PARAMS.k_t * rest[2]
    if rejects:
        assert abs(static) < 1e-9
    else:
        assert static == pytest.approx(1.0 / law.kp, rel=1e-9)   # PD: u = -kp y balances d


def test_smc_model_is_the_zoh_of_eq1_at_its_design_period():
    c = committed("smc")["coefficients"]
    ad, bd, cm = nominal_plant(c["design_period"])
    assert np.allclose(c["model_a"], ad, rtol=1e-9, atol=1e-12)
    assert np.allclose(c["model_b"], bd[:, 0], rtol=1e-9, atol=1e-15)
    assert np.allclose(c["model_c"], cm)


def test_smc_hyperplane_is_the_lq_sliding_surface():
    """Regular form from scipy's null space of B^T (another basis than the design's Householder),
    reduced LQ with the cross term by scipy's DARE: the same hyperplane."""
    c = committed("smc")["coefficients"]
    weights = np.diag(tuning.SMC_DESIGN["state_weights"])
    a, b = np.array(c["model_a"]), PARAMS.k_t * np.array(c["model_b"])[:, None]   # output-angle units
    t = np.vstack([scipy.linalg.null_space(b.T).T, b.T / (b.T @ b).item()])      # z = T x, T b = (0, 0, 0, 1)
    t_inv = np.linalg.inv(t)
    a_z, q_z = t @ a @ t_inv, t_inv.T @ weights @ t_inv
    a11, a12 = a_z[:3, :3], a_z[:3, 3:]
    q11, q12, q22 = q_z[:3, :3], q_z[:3, 3:], q_z[3:, 3:]
    p = scipy.linalg.solve_discrete_are(a11, a12, q11, q22, s=q12)
    k1 = np.linalg.solve(q22 + a12.T @ p @ a12, a12.T @ p @ a11 + q12.T)
    hyperplane = PARAMS.k_t * (np.hstack([k1[0], [1.0]]) @ t)
    hyperplane /= hyperplane @ np.array(c["reference_state"])
    assert np.allclose(c["hyperplane"], hyperplane, rtol=1e-6, atol=1e-9 * np.max(np.abs(hyperplane)))
    assert np.max(np.abs(np.linalg.eigvals(a11 - a12 @ k1))) < 1.0


def test_smc_kalman_gain_matches_dlqe():
    """python-control's dlqe (predictor gain L = A M) with R = resolution^2 / 12 per sensor."""
    c = committed("smc")["coefficients"]
    a, b, cm = (np.array(c[key]) for key in ("model_a", "model_b", "model_c"))
    noise = tuning.SMC_DESIGN["process_noise_rms"] ** 2
    r = np.diag([0.5e-3 ** 2 / 12, 0.0015 ** 2 / 12])
    predictor, _, _ = control.dlqe(a, b[:, None], cm, [[noise]], r)
    assert np.allclose(a @ np.array(c["kalman_gain"]), predictor, rtol=1e-6, atol=1e-9)


def test_smc_linear_region_has_the_sliding_and_reaching_poles():
    """Inside the boundary layer u = -F e; eig(A - B F) = the sliding-mode poles (eig of the LQ
    reduced loop, from the hyperplane: the eigenvalues of A - B (S B)^-1 S A other than 0) plus
    the reaching pole 1 - S B eta / phi = the design's reaching_pole."""
    law = build_law(committed("smc"))
    c = committed("smc")["coefficients"]
    a, b, s = np.array(c["model_a"]), np.array(c["model_b"])[:, None], np.array(c["hyperplane"])[None, :]
    sb = (s @ b).item()
    reaching = 1.0 - sb * c["switching_gain"] / c["boundary_layer"]
    assert reaching == pytest.approx(tuning.SMC_DESIGN["reaching_pole"], rel=1e-12)
    feedback = np.linalg.solve([[sb]], s @ (a - np.eye(4))) + c["switching_gain"] / c["boundary_layer"] * s
    loop = np.sort_complex(np.linalg.eigvals(a - b @ feedback))
    sliding = np.linalg.eigvals(a - b @ np.linalg.solve([[sb]], s @ a))   # deadbeat on s: one pole at 0
    expected = np.sort_complex(np.append(sliding[np.argsort(np.abs(sliding))[1:]], reaching))
    assert np.allclose(loop, expected, atol=1e-9)
    assert law.reaching == pytest.approx(reaching)


# ---------------------------------------------------------------------------------------------
# Linear models, closed-loop stability, bumpless reset
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, scale", [("observer", 0.01), ("smc", 0.002)])
def test_linear_model_reproduces_update(name, scale):
    law = build_law(committed(name))
    a, b, c, d = law.linear_model()
    rng = np.random.default_rng(7)
    inputs = scale * rng.standard_normal((400, 3)) * np.array([1.0, 1.0 / PARAMS.k_t, 1.0])
    law.reset(Measurement(0.0, 0.0), 0.0, 0.0)
    x = np.zeros(a.shape[0])
    for r, y_m, y in inputs:
        measurement = Measurement(y_m, y)
        if name == "smc":   # the linear region: inside the boundary layer
            assert abs(law.sliding_variable(measurement, r)) < law.phi
        u = law.update(measurement, r)
        law.track(u)
        w = np.array([r, y_m, y])
        expected = float((c @ x + d @ w)[0])
        x = a @ x + b @ w
        assert u == pytest.approx(expected, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", ["observer", "smc", "pd"])
def test_closed_loop_is_stable_on_the_nominal_plant_with_6db_gain_margin(name):
    """Eigenvalues of the ZOH plant (expm, computed here) closed with linear_model(), at the
    plant gain 1/2, 1 and 2: all inside the unit circle."""
    law = load_law_file(CONTROLLERS / f"{name}.yaml")
    radii = {gain: np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(law, gain)))) for gain in (0.5, 1.0, 2.0)}
    assert all(radius < 1.0 for radius in radii.values()), radii
    if name != "pd":
        recorded = yaml.safe_load((CONTROLLERS / f"{name}.yaml").read_text())["provenance"]
        summary = recorded["chosen"] if name == "observer" else recorded["linear_check"]
        assert radii[1.0] == pytest.approx(summary["pole_radius"], rel=1e-5)


def test_observer_at_a_plant_gain_beyond_the_margin_is_unstable():
    """The recorded upper gain margin is where the loop goes unstable: 1 % beyond it, it is."""
    law = load_law_file(CONTROLLERS / "observer.yaml")
    margin = yaml.safe_load((CONTROLLERS / "observer.yaml").read_text())["provenance"]["chosen"]["gain_margin_up_db"]
    gain = 10 ** (margin / 20) * 1.01
    assert np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(law, gain)))) > 1.0


@pytest.mark.parametrize("name", ["observer", "smc"])
@pytest.mark.parametrize("measurement, reference, command", [
    (Measurement(0.003, 0.61), 1.0, 0.37),
    (Measurement(-0.001, -0.2), 0.0, -0.9),
    (Measurement(0.0, 0.0), 1.0, 0.0),      # SMC: far outside the boundary layer
    (Measurement(0.0025, 0.5), 0.5, 1.0),
])
def test_bumpless_reset_first_output_is_the_command(name, measurement, reference, command):
    law = build_law(committed(name))
    law.reset(measurement, reference, command)
    assert law.update(measurement, reference) == pytest.approx(command, abs=1e-12)
    law.track(command)
    assert math.isfinite(law.update(measurement, reference))


# ---------------------------------------------------------------------------------------------
# Nonlinear plant, offline, 0.5 Hz square wave
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runs():
    """The square-wave runs the nonlinear tests share (each law at its own sample period)."""
    friction_only = PARAMS.replace(backlash=0.0)
    result = {}
    for key, name, params, duration in (("observer", "observer", PARAMS, 4.0),
                                         ("observer friction only", "observer", friction_only, 2.0),
                                         ("pd friction only", "pd", friction_only, 2.0),
                                         ("smc", "smc", PARAMS, 4.0)):
        trace, metrics = tuning.square_wave_run(committed(name), params, duration)
        result[key] = (trace, metrics)
    return result


def test_observer_removes_the_friction_steady_state_error(runs):
    """With the Coulomb friction alone (backlash removed, everything else as the DSP sees it),
    PD stops short by tens of LSB and the observer within 2 LSB."""
    observer = runs["observer friction only"][1]["steady_state_error"]
    pd = runs["pd friction only"][1]["steady_state_error"]
    assert pd > 10 * LSB
    assert observer <= 2 * LSB
    assert observer <= pd


def test_observer_on_the_full_plant_stays_within_the_backlash_band(runs):
    """With the 0.3 mm backlash the load floats freely in the gap (+-0.03 rad at the output) and
    the observer's integral action hunts it: bounded, its mean error within that band."""
    trace, metrics = runs["observer"]
    assert tuning.bounded(trace, Reference(), 0.1)
    assert metrics["steady_state_error"] <= 0.5 * PARAMS.backlash * PARAMS.k_t


def test_smc_shows_a_steady_state_error_and_stays_bounded(runs):
    """No integral action: the 6 N friction is balanced inside the boundary layer at
    |s| = phi (F_c / k_f) / eta, a steady-state error of that order (the balance ignores the
    backlash, the load's friction and the Kalman estimate's bias); the loop stays bounded."""
    trace, metrics = runs["smc"]
    c = committed("smc")["coefficients"]
    predicted = c["boundary_layer"] * (PARAMS.coulomb_friction / PARAMS.force_constant) / c["switching_gain"]
    assert tuning.bounded(trace, Reference(), 0.3)
    assert metrics["steady_state_error"] > 10 * LSB
    assert 0.5 * predicted < metrics["steady_state_error"] < 2.5 * predicted
    assert np.all(np.isfinite(trace.command)) and np.max(np.abs(trace.command)) <= 1.0


# ---------------------------------------------------------------------------------------------
# Coefficient files
# ---------------------------------------------------------------------------------------------

def _nyquist(document):
    document["coefficients"]["filter_cutoff"] = 20000.0


def _negate_hyperplane(document):
    document["coefficients"]["hyperplane"] = [-v for v in document["coefficients"]["hyperplane"]]


@pytest.mark.parametrize("name, change, message", [
    ("observer", lambda d: d["coefficients"].update(filter_order=2.5), "coefficients.filter_order: must be a whole"),
    ("observer", lambda d: d["coefficients"].update(filter_order=7.0), "coefficients.filter_order: must be a whole"),
    ("observer", lambda d: d["coefficients"].update(filter_cutoff=0.0), "coefficients.filter_cutoff: must be > 0"),
    ("observer", _nyquist, "coefficients.filter_cutoff: must be below the Nyquist"),
    ("observer", lambda d: d["coefficients"].pop("nominal_mass"), "coefficients.nominal_mass: missing"),
    ("observer", lambda d: d["coefficients"].update(kp="six"), "coefficients.kp: must be numeric"),
    ("smc", lambda d: d.update(sample_period=0.0002), "coefficients.design_period: the matrices were made for 0.001"),
    ("smc", lambda d: d["coefficients"].update(hyperplane=[1.0, 2.0, 3.0]),
     "coefficients.hyperplane: must have shape (4,)"),
    ("smc", lambda d: d["coefficients"]["kalman_gain"][0].__setitem__(0, math.nan),
     "coefficients.kalman_gain: must be finite"),
    ("smc", lambda d: d["coefficients"].update(boundary_layer=0.0), "coefficients.boundary_layer: must be > 0"),
    ("smc", _negate_hyperplane, "coefficients.hyperplane: S B must be > 0"),
    ("smc", lambda d: d["coefficients"].update(gain=1.0), "coefficients.gain: unknown coefficient"),
])
def test_bad_coefficient_files_are_refused_naming_file_and_key(tmp_path, name, change, message):
    document = committed(name)
    change(document)
    path = tmp_path / f"bad_{name}.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError) as error:
        load_law_file(path)
    text = str(error.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


# ---------------------------------------------------------------------------------------------
# Reproducible tuning through the CLI piece
# ---------------------------------------------------------------------------------------------

def cli(argv) -> int:
    parser = argparse.ArgumentParser(prog="wire-sim")
    tune_cli.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_tuning_reruns_byte_identical_to_the_committed_files(tmp_path, monkeypatch, capsys):
    """Both tunings rerun from scratch through `wire-sim tune` into temporary files: the same bytes
    as the committed files (and the smc design twice: the same bytes again)."""
    monkeypatch.chdir(tmp_path)   # a relative --out is relative to the working directory
    assert cli(["tune", "observer", "--out", "fresh/observer.yaml"]) == 0
    assert (tmp_path / "fresh/observer.yaml").read_bytes() == (CONTROLLERS / "observer.yaml").read_bytes()
    for attempt in ("a", "b"):
        assert cli(["tune", "smc", "--out", str(tmp_path / f"smc_{attempt}.yaml")]) == 0
    assert (tmp_path / "smc_a.yaml").read_bytes() == (tmp_path / "smc_b.yaml").read_bytes()
    assert (tmp_path / "smc_a.yaml").read_bytes() == (CONTROLLERS / "smc.yaml").read_bytes()
    out = capsys.readouterr()
    assert "wrote" in out.out and "chosen: filter order" in out.out and "hyperplane S" in out.out
    assert "wire-sim tune observer: linear screen" in out.err


def test_committed_files_record_their_provenance():
    observer = committed("observer")["provenance"]
    assert observer["candidates"] == math.prod(len(v) for v in tuning.OBSERVER_GRID.values())
    assert observer["chosen"]["gain_margin_up_db"] >= tuning.OBSERVER_LIMITS["gain_margin_db"]
    assert observer["confirmations"][-1]["passed"] is True
    chosen = {key: committed("observer")["coefficients"][key] for key in tuning.OBSERVER_GRID}
    assert observer["confirmations"][-1]["coefficients"] == chosen
    smc = committed("smc")["provenance"]
    assert smc["design"]["state_weights"] == list(tuning.SMC_DESIGN["state_weights"])
    assert smc["measurement_noise_variance"] == [0.5e-3 ** 2 / 12, 0.0015 ** 2 / 12]
