"""Long recordings (issue 23): replay's pace, and every bag tool's time and peak memory on a split
10-minute bag beside a 2-minute one. Not in CI, not in run_all (about 45 minutes, most of it
recording):

    python bench/long_bag.py [--minutes 10] [--short-minutes 2] [--dir DIR] [--only STEP ...]

Steps: ``record`` (the default 4 s bag; the short and the long bag, split into 100 MB files, of
the identification experiment run for their length: 10 minutes record in 10 to 15 on two cores),
``pace`` (the 4 s bag replayed at rates 1, 2 and 5), ``tools`` (bag info, rrd, replay --law,
identify and wire_sim.read_bag on the short and the long bag), ``replay`` (the long bag at rate
1). Each tool runs as its own process; its peak memory is that process's maximum resident set
(wait4's ru_maxrss), its time the wall clock. The figures are merged into bench/results.json as
``long_bag.*``, with the load average before and after (the machine's other work).
"""

import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import threading
import time

RESULTS = Path(__file__).resolve().parent / "results.json"
SPLIT_SIZE = 100_000_000   # bytes: the files of the split bags
# the short and the long bag run the identification experiment (docs/identification.md) for their
# length, so that identify has its excitation to read; the default bag is `wire-sim run`'s
EXPERIMENT = ["--law", "identify", "--reference", "triangle", "--amplitude", "10", "--offset", "0",
              "--frequency", "0.2"]
READ_BAG = ("import sys, wire_sim; run = wire_sim.read_bag(sys.argv[1]); "
            "print(sum(getattr(run.trace, name).nbytes for name in run.trace.__dataclass_fields__))")


def run_measured(command: list[str], env: dict) -> dict:
    """Run ``command``: wall time (s), peak resident memory of its process (MB, wait4's ru_maxrss),
    exit status, output."""
    start = time.monotonic()
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    output = {"stdout": [], "stderr": []}
    readers = [threading.Thread(target=lambda s=s, k=k: output[k].append(s.read()))
               for s, k in ((process.stdout, "stdout"), (process.stderr, "stderr"))]
    for reader in readers:
        reader.start()
    _, status, usage = os.wait4(process.pid, 0)
    for reader in readers:
        reader.join()
    process.returncode = os.waitstatus_to_exitcode(status)
    return {"wall_s": time.monotonic() - start, "peak_mb": usage.ru_maxrss / 1024, "returncode": process.returncode,
            "stdout": "".join(output["stdout"]), "stderr": "".join(output["stderr"])}


def checked(result: dict, what: str) -> dict:
    if result["returncode"] != 0:
        raise SystemExit(f"long_bag: {what} failed ({result['returncode']}): {result['stderr'][-2000:]}")
    return result


def replayed(result: dict) -> tuple[float, float, str]:
    """(recorded s, wall s, the not-held line or '') from replay's output."""
    found = re.search(r"([\d.]+) s of recording in ([\d.]+) s", result["stdout"])
    held = next((line for line in result["stderr"].splitlines() if "not held" in line), "")
    return float(found.group(1)), float(found.group(2)), held


def environment(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return env


def bag_size(bag: Path) -> int:
    return sum(file.stat().st_size for file in bag.glob("*.mcap"))


def describe(folder: Path, name: str, duration: float, figures: dict) -> None:
    from wire_recorder_node.bagfile import bag_info
    bag = folder / name
    figures[f"{name}_bag_seconds"] = duration
    figures[f"{name}_bag_mb"] = bag_size(bag) / 1e6
    figures[f"{name}_bag_files"] = len(list(bag.glob("*.mcap")))
    figures[f"{name}_bag_messages"] = bag_info(bag)["message_count"]


def record(folder: Path, env: dict, minutes: float, short_minutes: float, figures: dict) -> None:
    split = ["--max-bag-size", str(SPLIT_SIZE), *EXPERIMENT]
    for name, duration, split in (("default", 4.0, []), ("short", short_minutes * 60, split),
                                  ("long", minutes * 60, split)):
        bag = folder / name
        result = checked(run_measured(["wire-sim", "run", "--duration", f"{duration:g}", "--bag", str(bag),
                                       "--overwrite", "--timeout", "20000", "--json", "--log-dir", str(folder / f"{name}-logs"),
                                       *split], env), f"record {name}")
        describe(folder, name, duration, figures)
        figures[f"{name}_record_wall_s"] = result["wall_s"]
        print(f"recorded {name}: {duration:g} s in {result['wall_s']:.1f} s, {bag_size(bag) / 1e6:.1f} MB, "
              f"{figures[f'{name}_bag_files']} files", flush=True)


def pace(folder: Path, env: dict, figures: dict) -> None:
    for rate in (1, 2, 5):
        result = checked(run_measured(["wire-sim", "replay", str(folder / "default"), "--rate", str(rate)], env),
                         f"replay --rate {rate}")
        recorded, wall, held = replayed(result)
        target = recorded / rate
        figures[f"default_rate_{rate}_peak_mb"] = result["peak_mb"]
        figures[f"default_rate_{rate}_wall_s"] = wall
        figures[f"default_rate_{rate}_error_percent"] = 100 * (wall - target) / target
        figures[f"default_rate_{rate}_statement"] = held
        print(f"replay 4 s bag at rate {rate}: {wall:.3f} s (target {target:.3f} s) {held}", flush=True)


def tools(folder: Path, env: dict, figures: dict) -> None:
    for name in ("short", "long"):
        bag = str(folder / name)
        commands = {"bag_info": ["wire-sim", "bag", "info", bag],
                    "rrd": ["wire-sim", "rrd", bag, "-o", str(folder / f"{name}.rrd"), "--overwrite"],
                    "replay_law": ["wire-sim", "replay", bag, "--law", "pd", "--out", str(folder / f"{name}-pd.png"),
                                   "--overwrite", "--json"],
                    "identify": ["wire-sim", "identify", bag, "--out", str(folder / f"{name}-plant.yaml"),
                                 "--overwrite"],
                    "read_bag": [sys.executable, "-c", READ_BAG, bag]}
        for tool, command in commands.items():
            result = run_measured(command, env)
            checked(result, f"{tool} {name}")
            figures[f"{name}_{tool}_peak_mb"] = result["peak_mb"]
            figures[f"{name}_{tool}_wall_s"] = result["wall_s"]
            if tool == "identify":
                figures[f"{name}_identify_answer"] = (result["stdout"] + result["stderr"]).strip()[:400]
            if tool == "read_bag":
                figures[f"{name}_read_bag_arrays_mb"] = int(result["stdout"].split()[-1]) / 1e6
            print(f"{tool} {name}: {result['wall_s']:.1f} s, {result['peak_mb']:.0f} MB peak", flush=True)
        figures[f"{name}_rrd_over_recorded_time"] = figures[f"{name}_bag_seconds"] / figures[f"{name}_rrd_wall_s"]


def replay_long(folder: Path, env: dict, figures: dict) -> None:
    result = checked(run_measured(["wire-sim", "replay", str(folder / "long"), "--rate", "1"], env), "replay long")
    recorded, wall, held = replayed(result)
    figures["long_replay_rate_1_wall_s"] = wall
    figures["long_replay_rate_1_error_percent"] = 100 * (wall - recorded) / recorded
    figures["long_replay_rate_1_statement"] = held
    figures["long_replay_peak_mb"] = result["peak_mb"]
    print(f"replay long bag at rate 1: {wall:.2f} s of {recorded:.2f} s, {result['peak_mb']:.0f} MB peak {held}",
          flush=True)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--short-minutes", type=float, default=2.0)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/wire-sim-long-bag"))
    parser.add_argument("--domain-id", type=int, default=93)
    parser.add_argument("--only", nargs="+", choices=["record", "pace", "tools", "replay"])
    args = parser.parse_args(argv)
    args.dir.mkdir(parents=True, exist_ok=True)
    env = environment(args.domain_id)
    steps = args.only or ["record", "pace", "tools", "replay"]
    previous = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    figures = {key.removeprefix("long_bag."): value for key, value in previous.items() if key.startswith("long_bag.")}
    figures[f"load_before_{'_'.join(steps)}"] = os.getloadavg()[0]
    if "record" not in steps:   # the bags recorded before
        for name, duration in (("default", 4.0), ("short", args.short_minutes * 60), ("long", args.minutes * 60)):
            describe(args.dir, name, duration, figures)
    for step in steps:
        if step == "record":
            record(args.dir, env, args.minutes, args.short_minutes, figures)
        elif step == "pace":
            pace(args.dir, env, figures)
        elif step == "tools":
            tools(args.dir, env, figures)
        else:
            replay_long(args.dir, env, figures)
        figures[f"load_after_{step}"] = os.getloadavg()[0]
        results = {key: value for key, value in previous.items() if not key.startswith("long_bag.")}
        results.update({f"long_bag.{key}": value for key, value in figures.items()})
        RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return figures


if __name__ == "__main__":
    main()
