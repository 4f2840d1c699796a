"""H-infinity design pipeline and the lti law, each against an independent reference.

References: python-control's own interconnection of the blocks (generalized plant), frequency
sweeps in plain numpy of the paper's formulas (mixed-sensitivity norm, margins), polynomial
closed-loop characteristic equations (eq. 21 finding), scipy.signal.bilinear / dlsim (the
discretization and the law), and the nonlinear plant in closed loop.
"""

import math
import subprocess
import sys

import control as ct
import numpy as np
import pytest
import scipy.optimize
import scipy.signal
import yaml

from wire_core import hinf
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import Measurement, build_law, load_law_file
from wire_core.metrics import tracking_metrics
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_core.validation import ConfigError

from conftest import REPO

sys.path.insert(0, str(REPO / "src" / "wire_bringup"))
from wire_bringup import design as design_cli  # noqa: E402  (pure module: no ROS import)

DESIGN_FILE = REPO / "config" / "design" / "hinf.yaml"
HINF_FILE = REPO / "config" / "controllers" / "hinf.yaml"
PAPER_FILE = REPO / "config" / "controllers" / "hinf_paper.yaml"
NUM_EQ2, NUM_EQ17 = [5608.0, 7852444.0], [5608.0, 785244.0]
DEN = [1.0, 364.0, 320733.0, 43960000.0, 0.0]
NUM21 = [2183.5528, 852531.35, 722098600.0, 114823090000.0, 27193658000000.0]
DEN21 = [1.0, 597.88482, 433674.55, 116623830.0, 2332305.0]
PERIOD = 200e-6
LSB = 0.0015  # rad, load sensor resolution


@pytest.fixture(scope="module")
def result():
    return hinf.design(hinf.load_design(DESIGN_FILE))


def ss_response(A, B, C, D, s):
    """G(s) of a SISO state space at an array of s, by plain numpy solves."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    return np.array([(C @ np.linalg.solve(x * np.eye(len(A)) - A, B) + D)[0, 0] for x in np.atleast_1d(s)])


# ------------------------------------------------------------------------------ generalized plant

def test_generalized_plant_equals_interconnection_of_the_blocks(result):
    """Eqs. (12)-(16) (W_T fed by P1's output, z3 = eps u) against ct.interconnect and eq. (6)."""
    parts, G = result.parts, result.generalized
    eps = parts.control_weight
    systems = [ct.ss(parts.P1, inputs="u", outputs="v"), ct.ss(parts.P2, inputs="e", outputs="y"),
               ct.ss(parts.Ws_hat, inputs="y", outputs="z1"), ct.ss(parts.WT, inputs="v", outputs="z2"),
               ct.ss(ct.tf([eps], [1.0]), inputs="u", outputs="z3"),
               ct.summing_junction(inputs=["w", "-v"], output="e")]
    reference = ct.interconnect(systems, inplist=["w", "u"], outlist=["z1", "z2", "z3", "y"])
    s = 1j * np.array([0.05, 1.0, 20.0, 150.0, 538.0, 2000.0, 3e4])
    # eq. (6) evaluated from the paper's formulas directly (no python-control)
    P1 = np.polyval(NUM_EQ2, s) / np.polyval(np.polymul([1, 364, 320733, 43960000], [1, 50]), s)
    P2 = (s + 50) / s
    Ws_hat = 1500 / ((s + 0.02) * (s + 50))
    WT = (s + 50) ** 2 / (1000 * 50 ** 3) / (1 + s / 1e4) ** 2
    eq6 = [[Ws_hat * P2, -Ws_hat * P2 * P1], [0 * s, WT * P1], [0 * s, eps + 0 * s], [P2, -P2 * P1]]
    assert G.nstates == 9 and G.ninputs == 2 and G.noutputs == 4
    for i in range(4):
        for j in range(2):
            mine = ss_response(G.A, G.B[:, [j]], G.C[[i]], G.D[i, j], s)
            # the interconnection's matrices, evaluated in numpy (python-control's own evaluation
            # loses ~1e-9 near the integrator with these polynomial coefficients)
            theirs = ss_response(reference.A, reference.B[:, [j]], reference.C[[i]], reference.D[i, j], s)
            if not np.any(eq6[i][j]):                      # z2 and z3 do not see w
                assert np.all(np.abs(mine) < 1e-14) and np.all(np.abs(theirs) < 1e-14), (i, j)   # roundoff only
                continue
            assert np.all(np.abs(mine - theirs) <= 1e-9 * np.abs(theirs)), (i, j)
            assert np.all(np.abs(mine - eq6[i][j]) <= 1e-9 * np.abs(eq6[i][j])), (i, j)


def test_d12_is_rank_deficient_without_the_control_weight(result):
    """D12 = [0; 0] without z3: SB10AD refuses it; with eps it is [0; 0; eps]."""
    G = result.generalized
    assert np.allclose(G.D[:2, 1], 0.0) and G.D[2, 1] == result.parts.control_weight
    without = ct.ss(G.A, G.B, np.delete(G.C, 2, axis=0), np.delete(G.D, 2, axis=0))
    with pytest.raises(Exception):
        ct.hinfsyn(without, 1, 1)


# ------------------------------------------------------------------------------ synthesis

def test_mixed_sensitivity_norm_by_frequency_sweep_is_at_most_gamma(result):
    """sup |[W_S S; W_T T]| of the synthesized loop, swept in numpy from the paper's formulas."""
    w = np.logspace(-3, 5, 6000)
    s = 1j * w
    K = ss_response(*ct.ssdata(result.full), s)
    P = np.polyval(NUM_EQ2, s) / np.polyval(DEN, s)
    S = 1 / (1 + K * P)
    T = 1 - S
    Ws = 1500 / (s * (s + 0.02))
    WT = (s + 50) ** 2 / (1000 * 50 ** 3) / (1 + s / 1e4) ** 2
    two = np.sqrt(np.abs(Ws * S) ** 2 + np.abs(WT * T) ** 2)
    three = np.sqrt(two ** 2 + np.abs(result.parts.control_weight * K * S) ** 2)
    gamma = result.gamma
    assert gamma < 1.0                                  # the paper's specification (4)
    assert two.max() <= gamma and two.max() >= 0.85 * gamma
    assert three.max() <= gamma and three.max() >= 0.98 * gamma   # the norm hinfsyn minimized
    poles = np.linalg.eigvals(ct.feedback(result.full * ct.ss(result.parts.P), 1).A)
    assert poles.real.max() < 0


def test_reduced_controller_keeps_the_near_integrator_and_the_gain_near_crossover(result):
    full, reduced = result.full, result.reduced
    assert full.nstates == 9 and reduced.nstates == 4
    assert np.min(np.abs(np.linalg.eigvals(reduced.A) + 0.02)) < 1e-9
    wc = result.analysis["full_order_continuous"]["crossover_rad_s"]
    band = 1j * np.logspace(math.log10(wc) - 0.5, math.log10(wc) + 0.5, 50)
    error_db = 20 * np.log10(np.abs(ss_response(*ct.ssdata(reduced), band) / ss_response(*ct.ssdata(full), band)))
    assert np.max(np.abs(error_db)) < 0.05
    assert abs(result.analysis["gain_error"]["at_crossover_db"]) < 0.05


def test_bilinear_controller_matches_the_continuous_one_below_a_tenth_of_nyquist(result):
    """Transfer function from scipy.signal.cont2discrete (tf form, bilinear) of the continuous
    reduced controller equals the shipped discrete one; both match the continuous response below
    Nyquist/10, and exactly at the prewarped frequency (2/T) tan(ωT/2)."""
    num, den = scipy.signal.ss2tf(*ct.ssdata(result.reduced))
    numd, dend, _ = scipy.signal.cont2discrete((num[0], den), PERIOD, method="bilinear")
    document = yaml.safe_load(HINF_FILE.read_text())
    A, B, C, D = (np.array(document["coefficients"][k]) for k in "ABCD")
    w = np.logspace(-2, math.log10(math.pi / PERIOD / 10), 60)
    z = np.exp(1j * w * PERIOD)
    shipped = ss_response(A, B, C, D, z)
    from_tf = np.polyval(np.ravel(numd), z) / np.polyval(dend, z)
    assert np.allclose(shipped, from_tf, rtol=1e-6, atol=0)
    continuous = ss_response(*ct.ssdata(result.reduced), 1j * w)
    assert np.max(np.abs(shipped / continuous - 1)) < 0.01
    warped = ss_response(*ct.ssdata(result.reduced), 1j * 2 / PERIOD * np.tan(w * PERIOD / 2))
    assert np.allclose(shipped, warped, rtol=1e-6, atol=0)


def test_margins_of_the_shipped_loop_against_a_numpy_sweep():
    """Margins recorded in hinf.yaml against brentq on the discrete loop, computed here."""
    document = yaml.safe_load(HINF_FILE.read_text())
    A, B, C, D = (np.array(document["coefficients"][k]) for k in "ABCD")
    numd, dend, _ = scipy.signal.cont2discrete((NUM_EQ2, DEN), PERIOD, method="zoh")
    L = lambda w: (ss_response(A, B, C, D, np.exp(1j * w * PERIOD))[0]
                   * np.polyval(np.ravel(numd), np.exp(1j * w * PERIOD)) / np.polyval(dend, np.exp(1j * w * PERIOD)))
    wc = scipy.optimize.brentq(lambda w: abs(L(w)) - 1, 10, 400)
    w180 = scipy.optimize.brentq(lambda w: L(w).imag, 200, 1000)
    loop = document["provenance"]["loop"]["discrete_zoh_plant"]
    assert loop["crossover_rad_s"] == pytest.approx(wc, rel=1e-6)
    assert loop["phase_margin_deg"] == pytest.approx(180 + math.degrees(np.angle(L(wc))), abs=1e-6)
    assert loop["gain_margin_db"] == pytest.approx(-20 * math.log10(abs(L(w180))), abs=1e-6)
    assert loop["gain_margin_db"] > 10 and loop["phase_margin_deg"] > 45


# ------------------------------------------------------------------------------ eq. (21)

def closed_loop_roots(num_c, den_c, num_p, den_p):
    return np.roots(np.polyadd(np.polymul(num_c, num_p), np.polymul(den_c, den_p)))


def test_eq21_is_unstable_on_the_eq2_plant_and_barely_stable_on_eq17():
    """Characteristic polynomials num_C num_P + den_C den_P, continuous and sampled (bilinear
    controller, ZOH plant, both from scipy on polynomials)."""
    roots2 = closed_loop_roots(NUM21, DEN21, NUM_EQ2, DEN)
    roots17 = closed_loop_roots(NUM21, DEN21, NUM_EQ17, DEN)
    assert roots2.real.max() == pytest.approx(24.52, abs=0.01)          # unstable pair 24.5 ± 149j
    assert -1.0 < roots17.real.max() < -0.9                               # -0.958 ± 62.9j
    numc, denc = scipy.signal.bilinear(NUM21, DEN21, fs=1 / PERIOD)
    for num, unstable in ((NUM_EQ2, True), (NUM_EQ17, False)):
        nump, denp, _ = scipy.signal.cont2discrete((num, DEN), PERIOD, method="zoh")
        radius = np.abs(closed_loop_roots(numc, denc, np.ravel(nump), denp)).max()
        assert (radius > 1.0) == unstable
    # phase margin of eq. (21) on the eq. (17) plant: 1.8 deg at 62.9 rad/s
    L = lambda w: np.polyval(NUM21, 1j * w) / np.polyval(DEN21, 1j * w) * np.polyval(NUM_EQ17, 1j * w) \
        / np.polyval(DEN, 1j * w)
    wc = scipy.optimize.brentq(lambda w: abs(L(w)) - 1, 10, 200)
    pm = 180 + math.degrees(np.angle(L(wc)))
    assert wc == pytest.approx(62.93, abs=0.01) and pm == pytest.approx(1.84, abs=0.01)
    finding = yaml.safe_load(PAPER_FILE.read_text())["provenance"]["finding"]
    assert not finding["eq2"]["closed_loop_stable"] and not finding["eq2"]["sampled_loop_stable"]
    assert finding["eq17"]["closed_loop_stable"] and finding["eq17"]["sampled_loop_stable"]
    assert finding["eq17"]["continuous"]["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert finding["eq17"]["continuous"]["crossover_rad_s"] == pytest.approx(wc, rel=1e-8)
    assert finding["eq2"]["closed_loop_max_real_part"] == pytest.approx(roots2.real.max(), rel=1e-6)


def test_paper_file_is_eq21_bilinear_at_200us():
    law = load_law_file(PAPER_FILE)
    numc, denc = scipy.signal.bilinear(NUM21, DEN21, fs=1 / PERIOD)
    z = np.exp(1j * np.logspace(-2, 4, 40) * PERIOD)
    A, B, C, D = law.A, law.B.reshape(-1, 1), law.C.reshape(1, -1), [[law.D]]
    assert np.allclose(ss_response(A, B, C, D, z), np.polyval(numc, z) / np.polyval(denc, z), rtol=1e-6, atol=0)
    assert law.sample_period == PERIOD and law.error_scale == 0.005
    assert yaml.safe_load(PAPER_FILE.read_text())["provenance"]["source"].startswith("paper eq. (21)")


# ------------------------------------------------------------------------------ files and CLI

def run_cli(argv) -> int:
    import argparse
    parser = argparse.ArgumentParser(prog="wire-sim")
    design_cli.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_reruns_are_byte_identical_and_equal_the_committed_files(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WIRE_SIM_CONFIG", str(REPO / "config"))
    for target, committed in (("hinf", HINF_FILE), ("hinf_paper", PAPER_FILE)):
        first, second = tmp_path / f"{target}-1.yaml", tmp_path / f"{target}-2.yaml"
        assert run_cli(["design", target, "--out", str(first)]) == 0
        assert run_cli(["design", target, "--out", str(second)]) == 0
        assert first.read_bytes() == second.read_bytes()
        assert first.read_bytes() == committed.read_bytes(), f"{committed} is stale: rerun wire-sim design {target}"
    report = capsys.readouterr().out
    assert "gamma" in report and "9 (hinfsyn)" in report and "written" in report


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["weights"].update(rho=-1.0), "weights.rho: must be > 0"),
    (lambda d: d["weights"].update(rhoo=1.0), "weights.rhoo: unknown key"),
    (lambda d: d["weights"].pop("control_weight"), "weights.control_weight: missing"),
    (lambda d: d["weights"].update(sensitivity_poles=[0.02, -50.0]), "weights.sensitivity_poles[0]: must be < 0"),
    (lambda d: d["reduction"].update(order=0), "reduction.order: must be a whole number >= 1"),
    (lambda d: d["discretization"].update(method="euler"), "discretization.method: must be one of"),
])
def test_bad_design_file_is_one_line_naming_the_file_exit_2(tmp_path, monkeypatch, capsys, edit, message):
    monkeypatch.setenv("WIRE_SIM_CONFIG", str(REPO / "config"))
    document = yaml.safe_load(DESIGN_FILE.read_text())
    edit(document)
    bad = tmp_path / "weights.yaml"
    bad.write_text(yaml.safe_dump(document))
    out = tmp_path / "never.yaml"
    done = subprocess.run(["wire-sim", "design", "hinf", "--weights", str(bad), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    error = done.stderr
    assert error.startswith(f"wire-sim: {bad}: ") and message in error and error.count("\n") == 1
    assert not out.exists()


# ------------------------------------------------------------------------------ the lti law

@pytest.fixture
def document():
    return yaml.safe_load(HINF_FILE.read_text())


def test_update_equals_dlsim_of_the_same_state_space(document):
    law = build_law(document)
    c = document["coefficients"]
    rng = np.random.default_rng(1)
    angles, references = rng.normal(0, 0.1, 300), rng.normal(0, 0.1, 300)
    errors = c["error_scale"] * (references - angles)
    _, expected, _ = scipy.signal.dlsim((np.array(c["A"]), np.array(c["B"]), np.array(c["C"]),
                                         np.array(c["D"]), PERIOD), errors)
    got = []
    for r, y in zip(references, angles):
        got.append(law.update(Measurement(0.0, y), r))
        law.track(got[-1])     # nothing saturates: track is a no-op
    assert np.allclose(got, expected[:, 0], rtol=1e-12, atol=1e-12)


def test_linear_model_reproduces_update_on_random_inputs(document):
    law = build_law(document)
    A, B, C, D = law.linear_model()
    assert B.shape == (4, 3) and D.shape == (1, 3) and np.all(B[:, 1] == 0) and D[0, 1] == 0
    rng = np.random.default_rng(2)
    x = np.zeros(4)
    for _ in range(200):
        r, ym, y = rng.normal(0, 0.2, 3)
        v = np.array([r, ym, y])
        expected = (C @ x + D @ v)[0]
        x = A @ x + B @ v
        assert law.update(Measurement(ym, y), r) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def unstable(d):
    A = np.array(d["coefficients"]["A"])
    d["coefficients"]["A"] = (A * 1.0003 / np.max(np.abs(np.linalg.eigvals(A)))).tolist()


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["coefficients"].update(B=d["coefficients"]["B"][:3]), "coefficients.B: must have shape (4, 1) (got (3, 1))"),
    (lambda d: d["coefficients"].update(C=[d["coefficients"]["C"][0][:3]]), "coefficients.C: must have shape (1, 4)"),
    (lambda d: d["coefficients"].update(D=[[1.0, 2.0]]), "coefficients.D: must have shape (1, 1)"),
    (lambda d: d["coefficients"].update(A=d["coefficients"]["A"][:3]), "coefficients.A: must have shape (3, 3)"),
    (lambda d: d["coefficients"]["A"][1].__setitem__(1, math.nan), "coefficients.A: must be finite"),
    (lambda d: d["coefficients"]["C"][0].__setitem__(0, math.inf), "coefficients.C: must be finite"),
    (lambda d: d["coefficients"].update(B=5.0), "coefficients.B: must be a non-empty matrix"),
    (unstable, "coefficients.A: discrete pole at |z| = 1.0003 outside the unit circle"),
    (lambda d: d.update(sample_period=0.0004), "coefficients.discretization_period: 0.0002 s does not match sample_period 0.0004 s"),
    (lambda d: d.update(sample_period=0.0001), "sample_period: must be a whole multiple of the 0.0002 s plant tick (got 0.0001)"),
    (lambda d: d.update(sample_period=1000.0), "sample_period: must be at most 0.01 s"),
    (lambda d: d.update(sample_period="0.0002"), "sample_period: must be a number (got '0.0002')"),
    (lambda d: d["coefficients"].update(error_scale=0.0), "coefficients.error_scale: must be > 0"),
    (lambda d: d["coefficients"].pop("discretization_period"), "coefficients.discretization_period: missing"),
])
def test_bad_lti_files_are_refused_naming_file_and_key(tmp_path, document, edit, message):
    edit(document)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError) as error:
        load_law_file(path)
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value)
    assert "\n" not in str(error.value)


def test_integrator_on_the_unit_circle_is_accepted(document):
    document["coefficients"]["A"][0][0] = 1.0
    assert build_law(document).order == 4


@pytest.mark.parametrize("angle, reference, command", [(0.0, 1.0, 0.0), (0.3, 0.31, 0.25), (-0.5, 0.2, -1.0)])
def test_reset_is_bumpless(document, angle, reference, command):
    law = build_law(document)
    law.reset(Measurement(0.0, angle), reference, command)
    assert law.update(Measurement(0.0, angle), reference) == pytest.approx(command, abs=1e-9)


def test_reset_at_rest_holds_the_command_on_the_integrator(document):
    """The DC direction: with no error the preloaded state keeps giving the command."""
    law = build_law(document)
    law.reset(Measurement(0.0, 0.5), 0.5, 0.3)
    outputs = [law.update(Measurement(0.0, 0.5), 0.5) for _ in range(100)]
    assert np.allclose(outputs, 0.3, rtol=1e-3)   # only the leak of the pole at -0.02 rad/s


def test_anti_windup_bounds_the_state_under_sustained_saturation(document):
    """A 0.5 rad error the loop cannot remove for 2 s: without track() the near-integrator winds
    up; with it (Hanus: the update is redone with the realizable error) the state settles with
    the integrator holding exactly the limit, and the command leaves saturation as soon as the
    error reverses."""
    windup, guarded = build_law(document), build_law(document)
    assert guarded.anti_windup == "hanus"
    stuck = Measurement(0.0, 0.0)
    controller = Controller(guarded, Reference("step", amplitude=0.25, offset=0.25))
    saturated, states = 0, []
    for k in range(10000):
        windup.update(stuck, 0.5)
        output = controller.sample(k * PERIOD, stuck)
        saturated += output.saturated and output.command == 1.0
        states.append(guarded.x.copy())
    assert saturated > 9500                               # the first samples ramp up from 0 (bumpless)
    assert np.linalg.norm(states[-1] - states[-1000]) <= 1e-9 * np.linalg.norm(states[-1])   # settled
    assert float(guarded.C @ guarded.x) == pytest.approx(1.0, abs=0.01)     # the state holds the limit
    assert float(windup.C @ windup.x) > 20.0             # 20x full command stored in the integrator
    reverse = Measurement(0.0, 0.6)                       # overshoot: error -0.1 rad
    assert guarded.update(reverse, 0.5) < 1.0 < windup.update(reverse, 0.5)


def test_hanus_update_uses_the_realizable_error(document):
    law = build_law(document)
    law.reset(Measurement(0.0, 0.0), 0.0, 0.0)
    x = law.x.copy()
    e = 0.005 * 0.7
    u = law.update(Measurement(0.0, 0.0), 0.7)
    law.track(1.0)
    realizable = e + (1.0 - u) / law.D
    assert np.allclose(law.x, law.A @ x + law.B * realizable, rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------------------ nonlinear loop

def run_square(seconds: float, **plant_changes):
    law = load_law_file(HINF_FILE)
    reference = Reference()   # the paper's 0.5 Hz, 1 rad square wave
    plant = WirePlant(PlantParameters.identified(**plant_changes))
    trace = simulate(plant, Dsp(DspConfig(), plant.tick), Controller(law, reference), round(seconds / plant.tick))
    tails = []
    for start in np.arange(0.0, seconds, 1.0):
        tail = (trace.time >= start + 0.9) & (trace.time < start + 1.0)
        tails.append(float(np.mean(np.abs(trace.reference[tail] - trace.load_angle[tail]))))
    return trace, tracking_metrics(trace.time, trace.reference, trace.load_angle, reference), tails


def test_nonlinear_loop_without_backlash_has_no_steady_state_error():
    """Saturation, 6 N Coulomb friction, ADC/DAC quantization, DSP delay; backlash 0: the
    controller's low-frequency gain removes the friction error to within 3 sensor LSBs."""
    _, metrics, tails = run_square(2.0, backlash=0.0)
    assert max(tails) <= 3 * LSB, tails
    assert metrics["overshoot_percent"] < 30.0


def test_nonlinear_loop_with_backlash_tracks_to_within_the_gap():
    """The identified plant with its 0.3 mm backlash (0.06 rad at the output): inside the gap the
    load is held only by its own 0.1 N bearing friction, so the rest position is only defined to
    within the gap; the loop tracks the square wave with its error bounded by it."""
    trace, metrics, tails = run_square(2.0)
    gap = 0.3e-3 * 200.0
    assert max(tails) < gap, tails
    assert metrics["overshoot_percent"] < 30.0
    assert np.all(np.abs(trace.load_angle) < 1.5)
