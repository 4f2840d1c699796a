"""Plug-in laws (docs/plugins.md), side by side in one run: the example package's PID (a LawForm)
and adaptive-gain PD (a Python update only) against the built-in PD.

    python bench/plugin_law_speed.py [--duration 2.0] [--graph-duration 2.0] [--json]

Prints per law: the cost of one update + track call (what the controller node pays per sample),
the offline real-time factor step by step (simulation.simulate) and compiled (closed_loop.run;
a law without a LawForm has none: it runs step by step), and the graph's wall time for
--graph-duration simulated s (composed, as fast as it goes). The slowdown of an update-only law
is its step-by-step figure against the compiled one of a LawForm law.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

import yaml

from wire_bringup.domains import claim
from wire_core import closed_loop
from wire_core.closed_loop import LoopSetup
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import Measurement, load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate

from timing import best_of

REPO = Path(__file__).resolve().parent.parent
FILES = {"pd": REPO / "config/controllers/pd.yaml",
         "example_pid": REPO / "examples/wire_sim_example_laws/controllers/example_pid.yaml",
         "example_adaptive": REPO / "examples/wire_sim_example_laws/controllers/example_adaptive.yaml"}
TICK = 200e-6
UPDATES = 20000


def update_cost(name) -> float:
    """s per update + track, on a moving angle (the controller's calls of one sample)."""
    law = load_law_file(FILES[name])
    measurements = [Measurement(0.0, 0.4 * ((k % 200) / 100 - 1)) for k in range(UPDATES)]

    def updates():
        for measurement in measurements:
            law.track(min(max(law.update(measurement, 0.5), -1.0), 1.0))
    return best_of(3, updates) / UPDATES


def graph_wall(name, duration, directory: Path) -> float:
    """Wall s of ``wire-sim run --law NAME`` for ``duration`` simulated s, start-up excluded."""
    params = directory / "graph.yaml"
    params.write_text(yaml.safe_dump({"wire_controller": {"ros__parameters": {"controllers_dir": str(directory)}}}))
    with claim("bench") as domain:
        result = subprocess.run(["wire-sim", "run", "--json", "--law", name, "--duration", str(duration),
                                 "--params", str(params), "--domain-id", str(domain.domain_id)],
                                capture_output=True, text=True, env=dict(os.environ), timeout=600)
    if result.returncode:
        raise SystemExit(result.stderr)
    return json.loads(result.stdout)["wall_seconds"]


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per offline run")
    parser.add_argument("--graph-duration", type=float, default=2.0, help="simulated s per graph run (0: none)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    ticks = round(args.duration / TICK)
    params = PlantParameters.identified()
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, path in FILES.items():
            (Path(folder) / path.name).write_text(path.read_text())
        for name in FILES:
            print(f"{name}: update, step by step, compiled, graph...", file=sys.stderr)
            results[f"{name}_update_us"] = update_cost(name) * 1e6
            dsp = DspConfig(sample_period=load_law_file(FILES[name]).sample_period)
            stepwise = best_of(1, lambda: simulate(WirePlant(params, tick=TICK), Dsp(dsp, TICK),
                                                   Controller(load_law_file(FILES[name]), Reference()), ticks))
            results[f"{name}_stepwise_real_time_factor"] = args.duration / stepwise
            law = load_law_file(FILES[name])
            if name != "example_adaptive":      # a LawForm: the compiled loop runs it
                setup = LoopSetup.of(law, Reference())
                closed_loop.run(setup, params, 10)                       # load the compiled code
                compiled = best_of(3, lambda: closed_loop.run(setup, params, ticks))
                results[f"{name}_compiled_real_time_factor"] = args.duration / compiled
            if args.graph_duration:
                results[f"{name}_graph_wall_s"] = graph_wall(name, args.graph_duration, Path(folder))
    results["update_only_over_compiled"] = (results["example_pid_compiled_real_time_factor"]
                                            / results["example_adaptive_stepwise_real_time_factor"])
    results["update_only_over_form_stepwise"] = (results["example_pid_stepwise_real_time_factor"]
                                                 / results["example_adaptive_stepwise_real_time_factor"])
    if args.json:
        print(json.dumps(results))
        return results
    for name in FILES:
        compiled = results.get(f"{name}_compiled_real_time_factor")
        graph = results.get(f"{name}_graph_wall_s")
        print(f"{name:<17} update {results[f'{name}_update_us']:6.1f} us"
              f"   step by step {results[f'{name}_stepwise_real_time_factor']:6.2f}x real time"
              f"   compiled {f'{compiled:6.0f}x real time' if compiled else '  (no LawForm)  '}"
              + (f"   graph {args.graph_duration:g} s in {graph:5.2f} s wall" if graph else ""))
    print(f"update-only law offline: {results['update_only_over_compiled']:.0f}x slower than a LawForm law "
          f"compiled, {results['update_only_over_form_stepwise']:.2f}x its step-by-step time")
    return results


if __name__ == "__main__":
    main()
