"""Offline closed-loop speed per law: simulated seconds per wall second (plant + law + DSP emulation).

    python bench/offline_speed.py [--duration 1.0]
"""

import argparse
import json
from pathlib import Path
import sys
import time

from wire_core.experiment import offline_run
from wire_core.laws import load_law_file
from wire_core.reference import Reference

REPO = Path(__file__).resolve().parent.parent
LAWS = ("pd", "observer", "smc", "hinf")


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds per law")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    results = {}
    for law in LAWS:
        print(f"offline run of {law}...", file=sys.stderr)
        start = time.perf_counter()
        offline_run(load_law_file(REPO / f"config/controllers/{law}.yaml"), Reference(), args.duration)
        results[f"{law}_sim_seconds_per_wall_second"] = args.duration / (time.perf_counter() - start)
    if args.json:
        print(json.dumps(results))
    else:
        for law in LAWS:
            speed = results[f"{law}_sim_seconds_per_wall_second"]
            print(f"offline {law:<10} {speed:6.3f} simulated s per wall s ({speed * 5000:7.0f} ticks/s)")
    return results


if __name__ == "__main__":
    main()
