"""Soak run: ten minutes of simulated time over DDS, recording, with a law switch every second.

    python bench/soak.py [--duration 600] [--out bench/soak]

Reports each node's resident memory (VmRSS) once settled (SETTLED s after the start) and at the
end of the run, sampled every few seconds (and plotted: OUT/soak-rss.png), the ticks, the law
switches that took effect and the lost messages: ticks whose state or DSP output the run's
monitor did not receive and samples whose command it did not receive (with ``--bag``, also the
recorder's count from the publishers' sequence numbers). Writes OUT/soak.json.
"""

import argparse
import json
from pathlib import Path
import sys
import threading
import time

from wire_bringup.bagfile import recorder_counts
from wire_bringup.domains import own_domain_id
from wire_bringup.graph import GraphRun

REPO = Path(__file__).resolve().parent.parent
LAWS = ("pd", "hinf", "smc", "observer")
SAMPLE_EVERY = 5.0  # s of wall time between two memory samples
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
    """Append (monotonic time, {role: VmRSS in KiB}) every SAMPLE_EVERY s while every node is alive."""
    while not stop.wait(SAMPLE_EVERY if samples else 1.0):
        row = {role: rss_kib(process.pid) for role, process in graph.processes.items()}
        if all(value is not None for value in row.values()) and row:
            samples.append((time.monotonic(), row))


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds (default 600)")
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "soak")
    parser.add_argument("--bag", action="store_true", help="record a bag too (slower: a fourth process)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    schedule = ",".join(f"{t}:{LAWS[t % len(LAWS)]}" for t in range(1, int(args.duration)))
    bag = args.out / "soak-bag" if args.bag else None
    graph = GraphRun(parameters={"plant": {"duration": args.duration}, "bridge": {},
                                 "controller": {"controllers_dir": str(REPO / "config" / "controllers"),
                                                "switch_schedule": schedule}},
                     domain_id=own_domain_id(), duration=args.duration, bag=bag,
                     timeout=24 * 3600.0, progress=sys.stderr.isatty(), log_dir=args.out / "logs")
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
    lost = (expected - min(tally.states, expected)) + (expected - min(tally.pwm_ticks, expected)) + len(tally.awaiting_command)
    counts = recorder_counts(bag) if bag else {"received": {}, "lost": {}}
    # Start: the first sample once settled; end: the last one taken while the loop still ran
    # (the nodes free memory as they shut down after the last tick).
    running = [(t - start, row) for t, row in samples if t <= monitor.last_wall]
    settled = [row for t, row in running if t >= SETTLED] or [running[len(running) // 2][1]]
    first, last = settled[0], running[-1][1]
    samples = [(t - start, row) for t, row in samples]
    results = {"ticks": len(monitor.states), "law_switches": switches, "wall_seconds": monitor.wall_seconds(),
               "lost_messages": lost, "commands_received": len(tally.commands),
               "recorded_messages": sum(counts["received"].values()), "recorder_lost_messages": sum(counts["lost"].values()),
               **{f"rss_start_kib.{role}": first[role] for role in first},
               **{f"rss_end_kib.{role}": last[role] for role in last},
               **{f"rss_growth_percent.{role}": 100.0 * (last[role] - first[role]) / first[role] for role in first}}
    (args.out / "soak.json").write_text(json.dumps({"results": results, "rss_samples": samples}, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4))
    for role in first:
        ax.plot([t for t, _ in samples], [row[role] / 1024 for _, row in samples], label=role)
    ax.axvline(monitor.last_wall - start, color="grey", linestyle=":", label="last tick")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("resident memory (MiB)")
    ax.set_title(f"soak: {args.duration:g} s simulated, {switches} law switches, "
                 f"{results['lost_messages']} messages lost")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "soak-rss.png", dpi=110)
    for key, value in results.items():
        print(f"{key:36s} {value:.6g}" if isinstance(value, float) else f"{key:36s} {value}")
    print(f"wrote {args.out / 'soak.json'} and {args.out / 'soak-rss.png'}", file=sys.stderr)
    return results


if __name__ == "__main__":
    main()
