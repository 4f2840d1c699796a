"""Where one tick of the composed graph goes, per node: wall-clock time of each part, per tick.

    python bench/tick_profile.py [--duration 2.0] [--law pd] [--json]

Runs the composed graph (``GraphRun``) with each lockstep callback, each publish, each take of the
schedule and each observer's drain timed with ``time.perf_counter`` (about 0.1 us a timing, so the
figures are a little above an untimed run's), plain and recording a bag, and prints the
microseconds per tick of: each node's
callback (its own work: the compiled tick and the Python around it), the publishes inside it (the
transport), the schedule's takes, the observers' drains (monitor, recorder), and the rest of the
container's loop (clocks, services, the dashboard hook).
"""

import argparse
from collections import defaultdict
import json
from pathlib import Path
import sys
import tempfile
import time
from types import SimpleNamespace

from wire_bringup.domains import claim
from wire_bringup.graph import GraphRun, Monitor
from wire_graph import composition, rcl_take, runtime

REPO = Path(__file__).resolve().parent.parent


def profile(duration: float, law: str, bag: Path | None) -> dict:
    spent = defaultdict(float)
    clock = time.perf_counter
    send = runtime.LockstepNode.send

    def timed_send(node, publisher, data):
        started = clock()
        send(node, publisher, data)
        spent[f"{node.get_name()} publishes"] += clock() - started
    runtime.LockstepNode.send = timed_send

    run_pass = composition.LockstepSchedule.run_pass

    def timed_pass(schedule, timeout_sec):
        if not hasattr(schedule, "timed"):
            schedule.timed = True
            hops = []
            for pointer, callback in schedule.hops:
                name = f"{callback.__self__.get_name()}.{callback.__name__}"

                def timed_callback(data, callback=callback, name=name):
                    started = clock()
                    callback(data)
                    spent[name] += clock() - started
                hops.append((pointer, timed_callback))
            schedule.hops = hops
        started = clock()
        result = run_pass(schedule, timeout_sec)
        spent["schedule passes"] += clock() - started
        return result
    composition.LockstepSchedule.run_pass = timed_pass
    take = rcl_take.take

    def timed_take(pointer):
        started = clock()
        taken = take(pointer)
        spent["schedule takes"] += clock() - started
        return taken
    composition.rcl_take = SimpleNamespace(take=timed_take)   # the schedule's takes (run_pass looks it up)

    drain = composition.Container.drain

    def timed_drain(container, on_batch=None):
        for observer in container.observers:
            started = clock()
            observer.drain()
            spent[f"{observer.get_name()} drain"] += clock() - started
        if on_batch is not None:
            started = clock()
            on_batch()
            spent["progress and dashboard hook"] += clock() - started
    composition.Container.drain = timed_drain
    try:
        held = claim("bench")
        graph = GraphRun(parameters={"plant": {"duration": duration}, "bridge": {},
                                     "controller": {"controllers_dir": str(REPO / "config" / "controllers"),
                                                    "law": law}},
                         domain_id=held.domain_id, duration=duration, bag=bag)
        started = clock()
        monitor: Monitor = graph.run()
        total = clock() - started
    finally:
        runtime.LockstepNode.send = send
        composition.LockstepSchedule.run_pass = run_pass
        composition.Container.drain = drain
        composition.rcl_take = rcl_take
    ticks = len(monitor.log)
    per_tick = {f"{name} us": seconds / ticks * 1e6 for name, seconds in spent.items()}
    loop = monitor.wall_seconds()
    callbacks = sum(value for name, value in per_tick.items() if "." in name)
    per_tick["callbacks' own work us"] = callbacks - sum(value for name, value in per_tick.items()
                                                         if name.endswith("publishes us"))
    per_tick["loop us"] = loop / ticks * 1e6
    per_tick["rest of the loop us"] = per_tick["loop us"] - sum(
        value for name, value in per_tick.items() if name.endswith(("passes us", "drain us", "hook us")))
    per_tick["ticks_per_s"] = ticks / loop
    per_tick["whole run s"] = total
    return per_tick


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--law", default="pd")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    figures = {}
    with tempfile.TemporaryDirectory() as directory:
        for kind, bag in (("composed", None), ("recording", Path(directory) / "profile")):
            print(f"profiling the composed graph{', recording' if bag else ''}...", file=sys.stderr)
            figures.update({f"{kind}.{name}": value for name, value in profile(args.duration, args.law, bag).items()})
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name:<55} {value:10.2f}")
    return figures


if __name__ == "__main__":
    main()
