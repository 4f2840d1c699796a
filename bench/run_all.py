"""Run every benchmark, print its figures and write them all to bench/results.json.

    python bench/run_all.py            # every benchmark (make bench)
    python bench/run_all.py NAME ...   # these again: their figures replaced, the others kept

One key per figure, ``<benchmark>.<figure>``, next to the machine it was measured on.
"""

import json
import os
from pathlib import Path
import platform
import sys

import codegen_speed
import design_time
import identify_command
import identify_speed
import loop_rate
import offline_speed
import param_latency
import pil_speed
import plugin_law_speed
import python_control
import startup
import tick_profile

RESULTS = Path(__file__).resolve().parent / "results.json"
BENCHMARKS = {"startup": startup, "param_latency": param_latency, "loop_rate": loop_rate, "tick_profile": tick_profile,
              "offline_speed": offline_speed, "python_control": python_control, "design_time": design_time,
              "identify_speed": identify_speed, "identify_command": identify_command,
              "plugin_law_speed": plugin_law_speed, "codegen_speed": codegen_speed, "pil_speed": pil_speed}
ARGUMENTS = {"startup": ["--make-run"]}


def main(names=None):
    names = names or list(BENCHMARKS)
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        raise SystemExit(f"run_all: no benchmark {unknown[0]} (known: {', '.join(BENCHMARKS)})")
    results = {} if set(names) == set(BENCHMARKS) or not RESULTS.exists() else {
        key: value for key, value in json.loads(RESULTS.read_text()).items() if key.split(".")[0] not in names}
    results.update({"machine.cores": os.cpu_count(), "machine.python": platform.python_version()})
    for name in names:
        module = BENCHMARKS[name]
        print(f"== {name}", flush=True)
        for key, value in module.main(ARGUMENTS.get(name, [])).items():
            if not isinstance(value, (list, dict)):
                results[f"{name}.{key}"] = value
    RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"written {RESULTS}")


if __name__ == "__main__":
    main(sys.argv[1:])
