"""Soak run: ten minutes of simulated time over DDS with a law switch every second.

    python bench/soak.py [--duration 600] [--out bench/soak] [--bag] [--processes] [--replot]

The graph composed in this process (default: its memory is this process's), or one process per
node (``--processes``). Reports the resident memory (VmRSS) once settled (SETTLED s after the start) and at the
end of the run, sampled every few seconds (and plotted: OUT/soak-rss.png), the ticks, the law
switches that took effect and the lost messages: ticks whose state or DSP output the run's
monitor did not receive and samples whose command it did not receive (with ``--bag``, also the
recorder's count from the publishers' sequence numbers). Writes OUT/soak.json.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import threading
import time

from wire_recorder_node.bagfile import recorder_counts
from wire_bringup.domains import own_domain_id
from wire_bringup.graph import GraphRun

REPO = Path(__file__).resolve().parent.parent
LAWS = ("pd", "hinf", "smc", "observer")
SAMPLE_EVERY = 5.0  # s of wall time between two memory samples
COMPOSED = "composed graph less its run log"
SETTLED = 30.0      # s of wall time after the start: imports, compilation and discovery are done


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def sample_memory(graph: GraphRun, samples: list, stop: threading.Event) -> None:
    """Append (monotonic time, {process: VmRSS in KiB}) every SAMPLE_EVERY s while every node is alive."""
    while not stop.wait(SAMPLE_EVERY if samples else 1.0):
        if graph.composed:
            # the process, less what its run monitor keeps on purpose (every tick, RunLog.nbytes)
            rss, log = rss_kib(os.getpid()), graph.monitor.log.nbytes // 1024 if graph.monitor else 0
            row = {COMPOSED: rss - log if rss is not None else None, "run log": log}
        else:
            row = {role: rss_kib(process.pid) for role, process in graph.processes.items()}
        if all(value is not None for value in row.values()) and row:
            samples.append((time.monotonic(), row))


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds (default 600)")
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "soak")
    parser.add_argument("--bag", action="store_true", help="record a bag too")
    parser.add_argument("--processes", action="store_true", help="one process per node (and for the recorder)")
    parser.add_argument("--replot", action="store_true", help="only redraw OUT/soak-rss.png from OUT/soak.json")
    args = parser.parse_args(argv)
    if args.replot:
        document = json.loads((args.out / "soak.json").read_text())
        plot(document, args.out / "soak-rss.png")
        return document["results"]
    args.out.mkdir(parents=True, exist_ok=True)
    schedule = ",".join(f"{t}:{LAWS[t % len(LAWS)]}" for t in range(1, int(args.duration)))
    bag = args.out / "soak-bag" if args.bag else None
    graph = GraphRun(parameters={"plant": {"duration": args.duration}, "bridge": {},
                                 "controller": {"controllers_dir": str(REPO / "config" / "controllers"),
                                                "switch_schedule": schedule}},
                     domain_id=own_domain_id(purpose="bench"), duration=args.duration, bag=bag,
                     timeout=24 * 3600.0, progress=sys.stderr.isatty(), log_dir=args.out / "logs",
                     composed=not args.processes)
    samples, stop = [], threading.Event()
    start = time.monotonic()
    sampler = threading.Thread(target=sample_memory, args=(graph, samples, stop), daemon=True)
    sampler.start()
    try:
        monitor = graph.run()
    finally:
        stop.set()
        sampler.join()
    laws = monitor.law_per_tick()
    switches = sum(1 for a, b in zip(laws, laws[1:]) if a != b)
    expected = round(args.duration / graph.tick)
    tally = monitor.tally
    lost = sum(expected - min(count, expected) for count in (tally.clocks, tally.states, tally.pwm_ticks)) + (
        tally.sampled_ticks - min(tally.adc_samples, tally.sampled_ticks)) + len(tally.awaiting_command)
    counts = recorder_counts(bag) if bag else {"received": {}, "lost": {}}
    # Start: the first sample once settled; end: the last one taken while the loop still ran
    # (the nodes free memory as they shut down after the last tick).
    running = [(t - start, row) for t, row in samples if t <= monitor.last_wall]
    settled = [(t, row) for t, row in running if t >= SETTLED] or [running[len(running) // 2]]
    (start_at, first), (end_at, last) = settled[0], running[-1]
    results = {"mode": "processes" if args.processes else "composed", "duration": args.duration,
               "ticks": len(monitor.log), "law_switches": switches,
               "wall_seconds": monitor.wall_seconds(),
               "lost_messages": lost, "commands_received": tally.commands,
               "recorded_messages": sum(counts["received"].values()), "recorder_lost_messages": sum(counts["lost"].values()),
               "rss_start_wall_seconds": start_at, "rss_end_wall_seconds": end_at,
               **{f"rss_start_kib.{role}": first[role] for role in first},
               **{f"rss_end_kib.{role}": last[role] for role in last},
               **{f"rss_growth_percent.{role}": 100.0 * (last[role] - first[role]) / first[role] for role in first
                  if role != "run log"}}
    document = {"results": results, "rss_samples": [(t - start, row) for t, row in samples]}
    (args.out / "soak.json").write_text(json.dumps(document, indent=1))
    plot(document, args.out / "soak-rss.png")
    for key, value in results.items():
        print(f"{key:36s} {value:.6g}" if isinstance(value, float) else f"{key:36s} {value}")
    print(f"wrote {args.out / 'soak.json'} and {args.out / 'soak-rss.png'}", file=sys.stderr)
    return results


def plot(document: dict, path: Path) -> None:
    """Each process's resident memory (composed: less the run log, whose size is shown too), and its
    change since the start sample, over wall time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    results, samples = document["results"], document["rss_samples"]
    times = [t for t, _ in samples]
    fig, (total, change) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=(1, 2))
    for role in [role for role in samples[-1][1] if role != "run log"]:
        start = results[f"rss_start_kib.{role}"]
        total.plot(times, [row[role] / 1024 for _, row in samples], label=role)
        change.plot(times, [row[role] - start for _, row in samples], label=f"{role} ({start / 1024:.1f} MiB at start)")
    for axes in (total, change):
        for key in ("rss_start_wall_seconds", "rss_end_wall_seconds"):
            axes.axvline(results[key], color="grey", linestyle=":")
    total.set_ylabel("resident memory (MiB)")
    total.set_title(f"soak ({results.get('mode', 'processes')}): {results['duration']:g} s simulated, "
                    f"{results['law_switches']} law switches, {results['lost_messages']} messages lost")
    if "run log" in samples[-1][1]:
        total.plot(times, [row["run log"] / 1024 for _, row in samples], label="run log (kept on purpose)")
    total.legend(loc="upper left")
    settled = [row[role] - results[f"rss_start_kib.{role}"] for t, row in samples
               if t >= results["rss_start_wall_seconds"] for role in row if role != "run log"]
    change.set_ylim(-200, max(1000, 1.2 * max(settled)))    # the start-up ramp off the scale, never a leak
    change.set_ylabel("change since the start sample (KiB)")
    change.set_xlabel("wall time (s); dotted: the start and end samples")
    change.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
