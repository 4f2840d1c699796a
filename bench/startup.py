"""Start-up as a user meets it, measured side by side in one run.

    python bench/startup.py [--repeat 3] [--make-run]

- ``wire-sim --help`` and an argument error: from the command to the answer;
- a composed run: from the command to its first tick (the "graph running" line wire-sim prints
  once the monitor has the first batch of ticks, 20 ms simulated after tick 0) and to the end of a
  one-tick run; the same with ``--processes``;
- with ``--make-run``, ``make run`` (set-up check, the default 4 s experiment recorded to a bag),
  whose bag is removed afterwards; ``make setup`` runs first, untimed, so that a change to src/
  since the last build is not timed as a run.
Each figure is the median of ``--repeat`` tries.
"""

import argparse
import json
import os
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import time

from wire_bringup.domains import claim

REPO = Path(__file__).resolve().parent.parent
RUNNING = "wire-sim: graph running on ROS_DOMAIN_ID"


def timed(command, env=None, until=None) -> float:
    """Wall seconds from the start of ``command`` to its end, or to the first stderr line starting with ``until``."""
    start = time.perf_counter()
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               cwd=REPO)
    elapsed = None
    for line in process.stderr:
        if until and elapsed is None and line.startswith(until):
            elapsed = time.perf_counter() - start
    process.wait(timeout=300)
    return elapsed if until else time.perf_counter() - start


def median(repeat: int, measure) -> float:
    return statistics.median(measure() for _ in range(repeat))


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--make-run", action="store_true", help="also time `make run` (4 s recorded)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with claim("bench") as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain.domain_id))
        run = ["wire-sim", "run", "--domain-id", str(domain.domain_id)]
        results = {
            "help_s": median(args.repeat, lambda: timed(["wire-sim", "--help"], env)),
            "argument_error_s": median(args.repeat, lambda: timed(["wire-sim", "run", "--duration", "x"], env)),
            "composed_first_tick_s": median(args.repeat, lambda: timed([*run, "--duration", "1"], env, RUNNING)),
            "composed_one_tick_run_s": median(args.repeat, lambda: timed([*run, "--duration", "0.0002"], env)),
            "processes_first_tick_s": median(args.repeat, lambda: timed([*run, "--duration", "1", "--processes"],
                                                                        env, RUNNING)),
        }
    if args.make_run:   # its set-up brought up to date first: after a change to src/ the first one rebuilds
        subprocess.run(["make", "-s", "setup"], cwd=REPO, check=True, capture_output=True, timeout=1800)
        before = set((REPO / "bags").iterdir())
        results["make_run_s"] = timed(["make", "-s", "run"])
        for path in set((REPO / "bags").iterdir()) - before:
            shutil.rmtree(path)
    if args.json:
        print(json.dumps(results))
        return results
    print(f"wire-sim --help                      {results['help_s']:6.2f} s")
    print(f"wire-sim argument error              {results['argument_error_s']:6.2f} s")
    print(f"composed: command to first tick      {results['composed_first_tick_s']:6.2f} s  (target <= 2 s)")
    print(f"composed: one-tick run, whole        {results['composed_one_tick_run_s']:6.2f} s")
    print(f"processes: command to first tick     {results['processes_first_tick_s']:6.2f} s")
    if "make_run_s" in results:
        print(f"make run (4 s, recorded), whole      {results['make_run_s']:6.2f} s  (target < 8 s)")
    return results


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
