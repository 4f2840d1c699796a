"""The nonlinear plant simulated by the project's compiled integrator and by python-control
(control.nlsys + input_output_response), side by side, at matched accuracy.

    python bench/python_control.py [--json]

Both simulate eqs. (1)-(2) with backlash, tension-only wire, Coulomb friction on the motor and
saturation under the first two levels of the square command of tests/test_plant.py (+-10.2 N,
0.2 s: the motor breaks away, reverses through zero velocity, the wire goes slack and taut both
ways). Accuracy is the largest error against that test's independent reference (DOP853 with
located events, rtol 1e-10), relative to each state's range. python-control has no events: its
right-hand side applies the friction law pointwise, so its adaptive solver resolves each
discontinuity by shrinking its steps. (The stuck phases of the later levels make it chatter
around v_m = 0: 0.6 s took more than ten minutes, so they are left out.) It runs at tightening
tolerances until its error is at most the project's, or a trial takes over TRIAL_LIMIT s; the
ratio is taken at that point.
"""

import argparse
import json
from pathlib import Path
import sys
import time

import control
import numpy as np

from wire_core.plant import PlantParameters, actuator_force, simulate_plants

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_plant import LEVELS, reference_hybrid  # noqa: E402  the tests' independent reference

TICK = 200e-6
TICKS_PER_LEVEL = 500
LEVELS_USED = 2
TOLERANCES = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
TRIAL_LIMIT = 60.0  # s


def python_control_system(params: PlantParameters):
    M, L, k_a, k_j, d_j = (params.motor_mass, params.load_mass, params.motor_damping,
                           params.wire_stiffness, params.wire_damping)
    F_c, half = params.coulomb_friction, 0.5 * params.backlash
    forces = [actuator_force(level, params.vector) for level in LEVELS[:LEVELS_USED]]

    def wire_force(x):
        delta = x[0] - x[2]
        if delta > half:
            return max(k_j * (delta - half) + d_j * (x[1] - x[3]), 0.0)
        if delta < -half:
            return min(k_j * (delta + half) + d_j * (x[1] - x[3]), 0.0)
        return 0.0

    def update(t, x, u, parameters):
        force = forces[min(int(t / (TICKS_PER_LEVEL * TICK)), len(forces) - 1)]
        f_w = wire_force(x)
        net = force - f_w
        if x[1] == 0.0 and abs(net) <= F_c:
            motor = 0.0
        else:
            direction = np.sign(x[1]) if x[1] != 0.0 else np.sign(net)
            motor = (net - k_a * x[1] - F_c * direction) / M
        return np.array([x[1], motor, x[3], f_w / L])

    return control.nlsys(update, None, inputs=0, states=4, outputs=4, name="wire_plant")


def relative_error(states, expected):
    return float(np.max(np.abs(states - expected) / np.ptp(expected, axis=0)))


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    params = PlantParameters.identified(load_coulomb_friction=0.0)   # the test's plant: the paper's model
    levels = LEVELS[:LEVELS_USED]
    ticks = TICKS_PER_LEVEL * len(levels)
    times = TICK * np.arange(1, ticks + 1)
    print("reference: DOP853 with events...", file=sys.stderr)
    edges = [0.0] + [k * TICKS_PER_LEVEL * TICK for k in range(len(levels))]
    state_at, _, _ = reference_hybrid(params, edges, (0.0,) + levels, ticks * TICK)
    expected = np.array([state_at(t) for t in times])

    commands = np.array([levels[k // TICKS_PER_LEVEL] for k in range(ticks)])
    simulate_plants([params], commands[:10])                          # load the compiled code
    start = time.perf_counter()
    for _ in range(20):
        states = simulate_plants([params], commands)[0]
    ours = (time.perf_counter() - start) / 20
    our_error = relative_error(states, expected)

    system = python_control_system(params)
    trials = []
    for rtol in TOLERANCES:
        print(f"python-control input_output_response, rtol {rtol:g}...", file=sys.stderr)
        start = time.perf_counter()
        response = control.input_output_response(system, np.concatenate([[0.0], times]), 0, X0=np.zeros(4),
                                                 solve_ivp_kwargs={"rtol": rtol, "atol": rtol * 1e-3})
        elapsed = time.perf_counter() - start   # the response starts at T[0] = 0 with X0
        trials.append((rtol, elapsed, relative_error(response.states.T[1:], expected)))
        if trials[-1][2] <= our_error or elapsed > TRIAL_LIMIT:
            break
    rtol, theirs, their_error = trials[-1]
    results = {"compiled_seconds": ours, "compiled_error": our_error,
               "python_control_seconds": theirs, "python_control_error": their_error,
               "python_control_rtol": rtol, "python_control_reached_our_accuracy": their_error <= our_error,
               "speed_ratio": theirs / ours,
               "trials": [{"rtol": r, "seconds": s, "error": e} for r, s, e in trials]}
    if args.json:
        print(json.dumps(results))
    else:
        print(f"plant, {ticks} ticks of 200 us ({ticks * TICK:g} s), error against DOP853 with events, "
              "relative to the range:")
        print(f"  compiled (this project)      {ours * 1e3:9.3f} ms   error {our_error:.2e}")
        for r, s, e in trials:
            print(f"  python-control rtol {r:<8g} {s * 1e3:9.1f} ms   error {e:.2e}")
        matched = "matched" if results["python_control_reached_our_accuracy"] else "closest reached"
        print(f"  speed ratio at {matched} accuracy: {results['speed_ratio']:.0f}x  (target >= 100x)")
    return results


if __name__ == "__main__":
    main()
