"""Print docs/identification.md's tables of the estimators' accuracy, offline (the graph gives the
same samples: tests/test_graph.py).

    python tools/identification_tables.py accuracy      # exact positions vs readings, three plants
    python tools/identification_tables.py consistency   # 5.5 .. 40.5 s of one experiment, from readings
    python tools/identification_tables.py calibration [--seeds 12]   # (estimate - truth) / SE over seeds

The runs are docs/identification.md's two (the shipped identify law on the +-10 rad sweep, the
slow triangle), with the sensors' noise of half a step rms on both channels (0.25 mm, 0.75 mrad),
through ``simulation.simulate``; each is identified from the plant's exact positions (the
two-mass fit and the triangle's friction and backlash) and from the DSP's readings (the
output-error fit of both records).
"""

import argparse
from dataclasses import replace
import math
from pathlib import Path
import time

import numpy as np

from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.excitation import Triangle
from wire_core.identification import TWO_MASS, Recording, fit_output_error, identify, resonance
from wire_core.laws import build_law, load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_core.validation import argument, whole_number

CONFIG = Path(__file__).resolve().parents[1] / "config" / "controllers"
TICK = 200e-6
DEFAULT = PlantParameters.identified()
PLANTS = {"default": DEFAULT,
          "k_j -30 %, F_c 3 N, b 0.5 mm": DEFAULT.replace(wire_stiffness=0.7 * DEFAULT.wire_stiffness,
                                                          coulomb_friction=3.0, backlash=0.5e-3),
          "L +20 %, d_j x2": DEFAULT.replace(load_mass=1.2 * DEFAULT.load_mass, wire_damping=2.0 * DEFAULT.wire_damping)}
NAMES = (*TWO_MASS, "resonance")
SWEEP, SLOW = Reference("triangle", 0.2, 10.0, 0.0), Reference("triangle", 0.25, 1.0, 0.0)


def noisy(seed: int = 0) -> DspConfig:
    dsp = DspConfig()
    return dsp.replace(motor_sensor=replace(dsp.motor_sensor, noise=0.25e-3),
                       load_sensor=replace(dsp.load_sensor, noise=0.75e-3), noise_seed=seed)


def runs(params, seconds=10.5, periods=20, seed=0):
    """((exact, readings) of the excitation run, (exact, readings) of the triangle run, the law)."""
    document = load_law_file(CONFIG / "identify.yaml").coefficients
    law = build_law({"law": "identify", "sample_period": TICK, "coefficients": {
        **document, "excitation": {**document["excitation"], "periods": periods}}})
    dsp = noisy(seed)
    trace = simulate(WirePlant(params, tick=TICK), Dsp(dsp, TICK), Controller({"identify": law}, SWEEP),
                     round(seconds / TICK))
    excitation = tuple(Recording.from_trace(trace, law.excitation, dsp, readings=r) for r in (False, True))
    slow = simulate(WirePlant(params, tick=TICK), Dsp(dsp, TICK),
                    Controller({"pd": load_law_file(CONFIG / "identify_triangle.yaml")}, SLOW), round(8.0 / TICK))
    triangle = tuple(Recording.from_trace(slow, None, dsp, readings=r) for r in (False, True))
    return excitation, triangle, law


def value(params, name):
    return resonance(params) if name == "resonance" else getattr(params, name)


def accuracy():
    """One row per parameter; per plant the exact positions' and the readings' difference from
    the truth (%), the readings' standard error beside it."""
    sweep, slow = Triangle(10.0, 8.0, 0.0, 3), Triangle(1.0, 1.0, 0.0, 2)
    found = {}
    for label, truth in PLANTS.items():
        excitation, triangle, law = runs(truth)
        exact = identify(excitation[0], law.signal, triangle[0], slow, sweep=sweep)
        start = time.perf_counter()
        readings = identify(excitation[1], law.signal, triangle[1], slow, sweep=sweep)
        print(f"{label}: readings identified in {time.perf_counter() - start:.1f} s, "
              f"{readings.output_error.iterations} iterations, {readings.output_error.simulations} replays")
        found[label] = (truth, exact, readings)
    print("\n| parameter | " + " | ".join(f"{label}: exact positions | readings (+- SE)" for label in PLANTS) + " |")
    print("|---" * (2 * len(PLANTS) + 1) + "|")
    for name in NAMES:
        cells = []
        for truth, exact, readings in found.values():
            true = value(truth, name)
            cells += [f"{100 * (value(exact.plant, name) / true - 1):+.3f} %",
                      f"{100 * (value(readings.plant, name) / true - 1):+.3f} +- "
                      f"{100 * readings.standard_errors[name] / true:.2g} %"]
        print(f"| {name} | " + " | ".join(cells) + " |")


def consistency():
    excitation, _, law = runs(DEFAULT, 40.5, periods=80)
    record = excitation[1]
    lengths = (5.5, 10.5, 20.5, 40.5)
    found = {}
    for seconds in lengths:
        n = round(seconds / TICK)
        part = Recording(record.time[:n], record.command[:n], record.motor_position[:n], record.output_angle[:n],
                         record.excitation[:n], record.command_delay, record.k_t, record.sensor_steps)
        found[seconds] = fit_output_error([part], law.signal.band(TICK))
    print("| parameter | " + " | ".join(f"{s:g} s" for s in lengths) + " |")
    print("|---" * (len(lengths) + 1) + "|")
    for name in NAMES:
        true = value(DEFAULT, name)
        cells = [f"{100 * (value(found[s].parameters, name) / true - 1):+.3f} +- "
                 f"{100 * found[s].standard_errors[name] / true:.3f}" for s in lengths]
        print(f"| {name} (%) | " + " | ".join(cells) + " |")


def calibration(seeds: int):
    print("| plant | " + " | ".join(NAMES) + " |")
    print("|---" * (len(NAMES) + 1) + "|")
    for label, truth in PLANTS.items():
        scores = {"sandwich": [], "naive": []}
        for seed in range(seeds):
            excitation, _, law = runs(truth, seed=seed)
            fit = fit_output_error([excitation[1]], law.signal.band(TICK))
            for kind, errors in (("sandwich", fit.standard_errors), ("naive", fit.naive_errors)):
                scores[kind].append([(value(fit.parameters, n) - value(truth, n)) / errors[n] for n in NAMES])
        for kind, values in scores.items():
            z = np.array(values)
            cells = [f"{math.sqrt(np.mean(z[:, i] ** 2)):.2f} ({np.max(np.abs(z[:, i])):.1f})" for i in range(len(NAMES))]
            print(f"| {label}, {kind} | " + " | ".join(cells) + " |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", choices=("accuracy", "consistency", "calibration"))
    parser.add_argument("--seeds", type=argument(whole_number, int, low=2, high=1000), default=12,
                        help="noise seeds per plant (calibration; default 12)")
    args = parser.parse_args()
    {"accuracy": accuracy, "consistency": consistency, "calibration": lambda: calibration(args.seeds)}[args.table]()


if __name__ == "__main__":
    main()
