"""Offline simulator speed, side by side in one run: the step-by-step loop (what the ROS graph
mirrors, one Python call per node per tick), the compiled loop (closed_loop.run), per shipped law
and for the identification experiment with noisy sensors (the identify law, config/sensor_noise.yaml),
and a batch of plants over all cores (closed_loop.run_many).

    python bench/offline_speed.py [--duration 2.0] [--plants 64] [--json]

Real-time factor = simulated s per wall s (5,000 ticks per simulated s). Targets: compiled loop
>= 200x real time; a batch of plants (plant.simulate_plants) >= 10 million plant ticks/s.
"""

import argparse
from dataclasses import replace
import json
from pathlib import Path
import sys

import yaml

import numba
import numpy as np

from wire_core import closed_loop
from wire_core.closed_loop import LoopSetup
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant, simulate_plants
from wire_core.reference import Reference
from wire_core.simulation import simulate

from timing import best_of

REPO = Path(__file__).resolve().parent.parent
LAWS = ("pd", "observer", "smc", "hinf", "identify")
TICK = 200e-6
NOISY = yaml.safe_load((REPO / "config/sensor_noise.yaml").read_text())["dsp_bridge"]["ros__parameters"]


def law(name):
    return load_law_file(REPO / f"config/controllers/{name}.yaml")


def dsp_of(name) -> DspConfig:
    """The paper's DSP at the law's period; the identification experiment's with its sensors' noise."""
    dsp = DspConfig(sample_period=law(name).sample_period)
    if name != "identify":
        return dsp
    return dsp.replace(motor_sensor=replace(dsp.motor_sensor, **NOISY["motor_sensor"]),
                       load_sensor=replace(dsp.load_sensor, **NOISY["load_sensor"]), noise_seed=NOISY["noise_seed"])


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--plants", type=int, default=64, help="plants in the batch")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    ticks = round(args.duration / TICK)
    params = PlantParameters.identified()
    results = {}
    for name in LAWS:
        print(f"offline {name}: step by step, compiled...", file=sys.stderr)
        dsp = dsp_of(name)
        stepwise = best_of(1, lambda: simulate(WirePlant(params, tick=TICK), Dsp(dsp, TICK),
                                               Controller(law(name), Reference()), min(ticks, 5000)))
        setup = LoopSetup.of(law(name), Reference(), dsp)
        closed_loop.run(setup, params, 10)                       # load the compiled code
        compiled = best_of(3, lambda: closed_loop.run(setup, params, ticks))
        results[f"{name}_stepwise_real_time_factor"] = min(ticks, 5000) * TICK / stepwise
        results[f"{name}_compiled_real_time_factor"] = args.duration / compiled
        results[f"{name}_compiled_over_stepwise"] = (results[f"{name}_compiled_real_time_factor"]
                                                     / results[f"{name}_stepwise_real_time_factor"])
    print(f"batch of {args.plants} plants (hinf) on {numba.get_num_threads()} threads...", file=sys.stderr)
    rng = np.random.default_rng(1)
    plants = [params.replace(wire_stiffness=params.wire_stiffness * s, coulomb_friction=f, backlash=b)
              for s, f, b in zip(rng.uniform(0.7, 1.3, args.plants), rng.uniform(0.0, 12.0, args.plants),
                                 rng.uniform(0.0, 1e-3, args.plants))]
    commands = np.where((np.arange(ticks) // 2500) % 2 == 0, 0.6, -0.6)   # 2 Hz square, +-10.2 N
    simulate_plants(plants[:2], commands[:10])
    open_loop = best_of(3, lambda: simulate_plants(plants, commands))
    results["batch_plants_ticks_per_s"] = args.plants * ticks / open_loop
    setup = LoopSetup.of(law("hinf"), Reference())
    closed_loop.run_many(setup, plants[:2], 10)
    batch = best_of(3, lambda: closed_loop.run_many(setup, plants, ticks))
    results["batch_plant_ticks_per_s"] = args.plants * ticks / batch
    results["batch_threads"] = numba.get_num_threads()
    results["batch_over_single_compiled"] = (results["batch_plant_ticks_per_s"]
                                             / (results["hinf_compiled_real_time_factor"] / TICK))
    if args.json:
        print(json.dumps(results))
    else:
        for name in LAWS:
            print(f"offline {name:<9} step by step {results[f'{name}_stepwise_real_time_factor']:7.2f}x real time"
                  f"   compiled {results[f'{name}_compiled_real_time_factor']:7.0f}x real time"
                  f"   ratio {results[f'{name}_compiled_over_stepwise']:6.0f}x   (target compiled >= 200x)")
        print(f"batch     {args.plants} plants, {results['batch_threads']} threads: "
              f"{results['batch_plants_ticks_per_s'] / 1e6:6.2f} M plant ticks/s (plants alone, "
              f"simulate_plants; target >= 10 M/s)")
        print(f"          {results['batch_plant_ticks_per_s'] / 1e6:6.2f} M ticks/s closed loop with hinf and the DSP "
              f"(run_many; {results['batch_over_single_compiled']:.1f}x one compiled run)")
    return results


if __name__ == "__main__":
    main()
