"""``make run`` here against ``make run`` in another checkout of the project, run alternately.

    python bench/make_run_ab.py OTHER_CHECKOUT [--runs 4] [--json]

Each try runs ``make run`` in this tree, then in OTHER_CHECKOUT (set up there beforehand: its own
``make setup``), and reads the speed (x real time) each run prints, and its whole wall time; the
bags they record are removed. The ratio of the two speeds, try by try, cancels out the machine's
speed of the moment, which two figures taken minutes apart do not.
"""

import argparse
import json
from pathlib import Path
import re
import shutil
import statistics
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parent.parent
SPEED = re.compile(r"speed\s+([0-9.]+) x real time")
BAG = re.compile(r"bag\s+(\S+) \(")


def make_run(tree: Path) -> tuple[float, float]:
    """(speed, wall seconds) of one ``make run`` in ``tree``; its bag removed."""
    started = time.perf_counter()
    result = subprocess.run(["make", "--no-print-directory", "run"], cwd=tree, capture_output=True, text=True,
                            timeout=300)
    wall = time.perf_counter() - started
    output = result.stdout + result.stderr
    speed, bag = SPEED.search(output), BAG.search(output)
    if result.returncode != 0 or speed is None:
        raise SystemExit(f"make run in {tree} failed (exit status {result.returncode}): {output[-500:]}")
    if bag is not None:
        shutil.rmtree(tree / bag.group(1), ignore_errors=True)
    return float(speed.group(1)), wall


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("other", type=Path, help="another checkout of the project, set up")
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    here, there = [], []
    for attempt in range(args.runs):
        print(f"try {attempt + 1}/{args.runs}...", file=sys.stderr, flush=True)
        here.append(make_run(REPO))
        there.append(make_run(args.other.resolve()))
    ratios = [a[0] / b[0] for a, b in zip(here, there)]
    results = {"speed": statistics.median(s for s, _ in here), "wall_s": statistics.median(w for _, w in here),
               "other_speed": statistics.median(s for s, _ in there),
               "other_wall_s": statistics.median(w for _, w in there),
               "speed_ratio": statistics.median(ratios), "speed_ratio_min": min(ratios),
               "speed_ratio_max": max(ratios)}
    if args.json:
        print(json.dumps(results))
    else:
        print(f"make run here       {results['speed']:.2f}x real time, {results['wall_s']:.1f} s of wall time")
        print(f"make run, {args.other}  {results['other_speed']:.2f}x real time, {results['other_wall_s']:.1f} s")
        print(f"speed ratio         {results['speed_ratio']:.2f} (min {min(ratios):.2f}, max {max(ratios):.2f})")
    return results


if __name__ == "__main__":
    main()
