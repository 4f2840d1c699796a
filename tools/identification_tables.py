"""Print docs/identification.md's tables of the estimators' accuracy, offline (the graph gives the
same samples: tests/test_graph.py).

    python tools/identification_tables.py accuracy      # exact positions vs readings, three plants
    python tools/identification_tables.py consistency   # 5.5 .. 40.5 s of one experiment, from readings
    python tools/identification_tables.py calibration [--seeds 12]   # (estimate - truth) / SE over seeds
    python tools/identification_tables.py noise [--figure docs/identification-noise.png]   # 0 .. 8 steps rms

The runs are docs/identification.md's two (the shipped identify law on the +-10 rad sweep, the
slow triangle), with the sensors' noise of half a step rms on both channels (0.25 mm, 0.75 mrad),
through ``experiment.offline_run`` (compiled: the samples of ``simulation.simulate``); each is
identified from the plant's exact positions (the two-mass fit and the triangle's friction and
backlash) and from the DSP's readings (the output-error fit of both records).
"""

import argparse
from dataclasses import replace
import math
from pathlib import Path
import time

import numpy as np

from wire_core.dsp import DspConfig
from wire_core.excitation import Triangle
from wire_core.experiment import offline_run
from wire_core.identification import TWO_MASS, Recording, fit_output_error, identify, resonance
from wire_core.laws import build_law, load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import ConfigError, argument, whole_number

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
    trace = offline_run(law, SWEEP, seconds, params, dsp)
    excitation = tuple(Recording.from_trace(trace, law.excitation, dsp, readings=r) for r in (False, True))
    slow = offline_run(load_law_file(CONFIG / "identify_triangle.yaml"), SLOW, 8.0, params, dsp)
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


NOISE_STEPS = (0.0, 1.0, 2.0, 4.0, 8.0)    # white noise on both sensors, rms in their steps (0.5 mm, 1.5 mrad)
NOISE_PLANTS = {"default": DEFAULT,
                "M +10 %, k_j +15 %, F_c 5 N, b 0.25 mm": DEFAULT.replace(
                    motor_mass=1.1 * DEFAULT.motor_mass, wire_stiffness=1.15 * DEFAULT.wire_stiffness,
                    coulomb_friction=5.0, backlash=0.25e-3)}
NOISE_NAMES = ("motor_mass", "load_mass", "wire_stiffness", "motor_damping", "wire_damping", "coulomb_friction",
               "backlash", "resonance")


def noise_runs(params, steps: float):
    """The two runs' readings at ``steps`` of white noise on both sensors, identified."""
    dsp = DspConfig()
    dsp = dsp.replace(motor_sensor=replace(dsp.motor_sensor, noise=steps * dsp.motor_sensor.resolution),
                      load_sensor=replace(dsp.load_sensor, noise=steps * dsp.load_sensor.resolution))
    law = load_law_file(CONFIG / "identify.yaml")
    trace = offline_run(law, SWEEP, 10.5, params, dsp)
    slow = offline_run(load_law_file(CONFIG / "identify_triangle.yaml"), SLOW, 8.0, params, dsp)
    return identify(Recording.from_trace(trace, law.excitation, dsp, readings=True), law.signal,
                    Recording.from_trace(slow, None, dsp, readings=True), Triangle(1.0, 1.0, 0.0, 2),
                    sweep=Triangle(10.0, 8.0, 0.0, 3))


def noise(figure: Path):
    """Per plant and noise level, each parameter's difference from the truth and the standard error
    the report gives (%); the figure: both against the noise level, the 2-sigma band shaded."""
    from matplotlib.figure import Figure
    found = {}
    for label, truth in NOISE_PLANTS.items():
        for steps in NOISE_STEPS:
            start = time.perf_counter()
            try:
                result = noise_runs(truth, steps)
            except ConfigError as error:     # a refusal is a result of the table: a line, not a number
                found[label, steps] = str(error)
                print(f"{label}, {steps:g} steps: refused: {error}")
                continue
            found[label, steps] = {name: (100 * (value(result.plant, name) / value(truth, name) - 1),
                                          100 * result.standard_errors[name] / value(truth, name))
                                   for name in NOISE_NAMES}
            print(f"{label}, {steps:g} steps: identified in {time.perf_counter() - start:.1f} s")
    for label in NOISE_PLANTS:
        print(f"\n{label}: difference from the truth +- the report's standard error (%)\n")
        print("| noise (steps rms) | " + " | ".join(NOISE_NAMES) + " |")
        print("|---" * (len(NOISE_NAMES) + 1) + "|")
        for steps in NOISE_STEPS:
            row = found[label, steps]
            cells = [f"refused: {row}"] + [""] * (len(NOISE_NAMES) - 1) if isinstance(row, str) else [
                f"{row[name][0]:+.2f} +- {row[name][1]:.2g}" + ("" if abs(row[name][0]) <= 2 * row[name][1] else " *")
                for name in NOISE_NAMES]
            print(f"| {steps:g} | " + " | ".join(cells) + " |")
    fig = Figure(figsize=(12, 6.5), layout="constrained")
    axes = fig.subplots(2, 4, sharex=True).ravel()
    for axis, name in zip(axes, NOISE_NAMES):
        for color, label in zip(("C0", "C3"), NOISE_PLANTS):
            rows = [(steps, found[label, steps][name]) for steps in NOISE_STEPS if not isinstance(found[label, steps], str)]
            levels = np.array([steps for steps, _ in rows])
            error, spread = (np.array([cell[i] for _, cell in rows]) for i in (0, 1))
            axis.fill_between(levels, -2 * spread, 2 * spread, color=color, alpha=0.15)
            axis.plot(levels, error, "o-", color=color, label=label)
        axis.axhline(0.0, color="k", linewidth=0.6)
        axis.set_title(name, fontsize=9)
        axis.grid(True, alpha=0.3)
    for axis in axes[4:]:
        axis.set_xlabel("white noise (sensor steps rms)")
    axes[0].set_ylabel("difference from the truth (%)")
    axes[4].set_ylabel("difference from the truth (%)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Identified from the DSP's readings: the error (points) and +-2 standard errors (band) "
                 "against the sensors' noise")
    fig.savefig(figure, dpi=80)
    print(f"\nwrote {figure}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", choices=("accuracy", "consistency", "calibration", "noise"))
    parser.add_argument("--figure", type=Path, default=Path(__file__).resolve().parents[1] / "docs/identification-noise.png",
                        help="the noise table's figure (default docs/identification-noise.png)")
    parser.add_argument("--seeds", type=argument(whole_number, int, low=2, high=1000), default=12,
                        help="noise seeds per plant (calibration; default 12)")
    args = parser.parse_args()
    {"accuracy": accuracy, "consistency": consistency, "calibration": lambda: calibration(args.seeds),
     "noise": lambda: noise(args.figure)}[args.table]()


if __name__ == "__main__":
    main()
