"""Run every benchmark, print its figures and write them all to bench/results.json.

One key per figure, ``<benchmark>.<figure>``, next to the machine it was measured on.
"""

import json
import os
from pathlib import Path
import platform

import design_time
import identify_speed
import loop_rate
import offline_speed
import param_latency
import plugin_law_speed
import python_control
import startup

RESULTS = Path(__file__).resolve().parent / "results.json"
BENCHMARKS = {"startup": startup, "param_latency": param_latency, "loop_rate": loop_rate,
              "offline_speed": offline_speed, "python_control": python_control, "design_time": design_time,
              "identify_speed": identify_speed, "plugin_law_speed": plugin_law_speed}
ARGUMENTS = {"startup": ["--make-run"]}


def main():
    results = {"machine.cores": os.cpu_count(), "machine.python": platform.python_version()}
    for name, module in BENCHMARKS.items():
        print(f"== {name}", flush=True)
        for key, value in module.main(ARGUMENTS.get(name, [])).items():
            if not isinstance(value, (list, dict)):
                results[f"{name}.{key}"] = value
    RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"written {RESULTS}")


if __name__ == "__main__":
    main()
