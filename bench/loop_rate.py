"""Lockstep loop rates, measured side by side in one run: the graph composed and in processes.

    python bench/loop_rate.py [--duration 2.0] [--round-trips 3000] [--json]

Every figure is the median of ROUNDS rounds, each round measuring every figure in turn, and every
ratio the median of the ROUNDS ratios of figures measured in one round (moments apart); the
dashboard's, of 2 ROUNDS: recording and recording with the dashboard run A B B A each round. Prints
plain rclpy round trips/s between two processes; the bare in-process chain (inprocess_chain.py: the
graph's four hops in one process, with message objects, with CDR bytes as the graph sends them, and
with an MCAP recorder, without and with /clock), the graph chain (what the composed graph sends,
with its observers' takes, and with the recorder's writer; taking with rclpy's take_message, as
bare rclpy does, and once as the graph takes, with wire_graph.rcl_take), the composed graph per law, recording,
and recording with the dashboard; the bare 3-process chain (raw_chain.py), the graph-faithful one
(raw_graph_chain.py) and the graph in separate processes, plain and recording; and their ratios:
the graph's figures over the chains that send what it sends are the share of the transport's
ceiling its own work leaves.
"""

import argparse
import itertools
import json
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64

from wire_bringup.dashboard import Dashboard, open_stream
from wire_bringup.domains import claim
from wire_bringup.graph import GraphRun
from wire_graph.contract import LOCKSTEP_QOS

from inprocess_chain import chain_rate, graph_chain_rate

HERE = Path(__file__).resolve().parent
ROUNDS = 5   # rounds of every figure (medians; a ratio: the median of its rounds' ratios)
REPO = HERE.parent


def ping_pong_rate(round_trips: int, domain_id: int) -> float:
    """Round trips per second between this process and an echo process."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    echo = subprocess.Popen([sys.executable, str(HERE / "pingpong_echo.py")], env=env, start_new_session=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = rclpy.create_node("bench_ping", context=context)
        received = []
        ping = node.create_publisher(Float64, "ping", LOCKSTEP_QOS)
        pong = node.create_subscription(Float64, "pong", received.append, LOCKSTEP_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        while ping.get_subscription_count() < 1 or pong.get_publisher_count() < 1:
            executor.spin_once(timeout_sec=0.05)
        message = Float64()
        start = time.perf_counter()
        for index in range(round_trips):
            message.data = float(index)
            ping.publish(message)
            while len(received) <= index:
                executor.spin_once(timeout_sec=1.0)
        return round_trips / (time.perf_counter() - start)
    finally:
        os.killpg(echo.pid, signal.SIGINT)
        echo.wait(timeout=10)
        rclpy.try_shutdown(context=context)


def raw_chain_rate(ticks: int, domain_id: int, observers: int = 0) -> float:
    """Ticks/s of raw_chain.py: the graph's four hops in three bare processes (+ observers)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    roles = ["observer"] * observers + ["controller", "bridge", "plant"]
    processes = [subprocess.Popen([sys.executable, str(HERE / "raw_chain.py"), role, "--ticks", str(ticks),
                                   "--observers", str(observers)], env=env, start_new_session=True,
                                  stdout=subprocess.PIPE, text=True) for role in roles]
    try:
        output, _ = processes[-1].communicate(timeout=120)
        return json.loads(output)["ticks_per_s"]
    finally:
        for process in processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)


def raw_graph_chain_rate(ticks: int, domain_id: int) -> float:
    """Ticks/s of raw_graph_chain.py: what the graph's nodes send, in four bare processes."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    processes = [subprocess.Popen([sys.executable, str(HERE / "raw_graph_chain.py"), role, "--ticks", str(ticks)],
                                  env=env, start_new_session=True, stdout=subprocess.PIPE, text=True)
                 for role in ("observer", "controller", "bridge", "plant")]
    try:
        output, _ = processes[-1].communicate(timeout=120)
        return json.loads(output)["ticks_per_s"]
    finally:
        for process in processes:
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)


def lockstep_rate(duration: float, domain_id: int, composed: bool = True, law: str = "pd", bag: Path | None = None,
                  rrd: Path | None = None) -> dict:
    """Plant ticks per wall second of a run (square reference), composed or one process per node,
    optionally recording a bag and/or feeding the Rerun dashboard (saved to ``rrd``: the same
    batched logging as live); and the composed schedule's misses."""
    dashboard = Dashboard(open_stream(save=rrd)[0]) if rrd else None
    graph = GraphRun(parameters={"plant": {"duration": duration}, "bridge": {},
                                 "controller": {"controllers_dir": str(REPO / "config" / "controllers"), "law": law}},
                     domain_id=domain_id, duration=duration, bag=bag, dashboard=dashboard, composed=composed)
    monitor = graph.run()
    return {"ticks_per_s": len(monitor.log) / monitor.wall_seconds(), "misses": graph.misses}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds of each graph run")
    parser.add_argument("--round-trips", type=int, default=3000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    claims = [claim("bench") for _ in range(6)]   # domains in turn, held to the end
    domains = itertools.cycle([held.domain_id for held in claims])
    ticks = round(args.duration * 5000)
    results = {}
    print("measuring raw rclpy ping-pong...", file=sys.stderr)
    results["pingpong_round_trips_per_s"] = ping_pong_rate(args.round_trips, next(domains))
    chains = (("inprocess_chain_messages", "messages", False, None), ("inprocess_chain", "bytes", False, None),
              ("inprocess_chain_clock_every_tick", "bytes", False, "every_tick"),
              ("inprocess_chain_clock_every_batch", "bytes", False, "every_batch"),
              ("inprocess_chain_recording", "bytes", True, None),
              ("inprocess_chain_clock_recording", "bytes", True, "every_batch"))
    laws = ("pd", "observer", "smc", "hinf")
    rates = {}   # figure -> its rate in each round; the machine's speed drifts (by half, from one minute to
    misses = {}  # the next, on a shared host), so the figures are measured in turn, ROUNDS times each
    dashboard_ratios = []   # recording with the dashboard over recording, two pairs a round

    def measured(key, outcome):
        rates.setdefault(key, []).append(outcome["ticks_per_s"])
        if outcome.get("misses") is not None:   # the in-process chains and the composed graph's schedule
            misses[key] = misses.get(key, 0) + outcome["misses"]
    with tempfile.TemporaryDirectory() as directory:
        for round_ in range(ROUNDS):
            print(f"round {round_ + 1}/{ROUNDS}: the bare in-process chain (messages, CDR bytes, /clock readers, "
                  "MCAP), the composed graph per law, recording, with the dashboard; the raw 3-process chains, "
                  "the graph in separate processes...", file=sys.stderr)
            for key, kind, record, clock in chains:
                measured(key, chain_rate(ticks, next(domains), kind, record, clock))
            for key, record, takes in (("graph_chain", False, "rclpy"), ("graph_chain_recording", True, "rclpy"),
                                       ("graph_chain_rcl_take", False, "rcl_take")):
                measured(key, graph_chain_rate(ticks, next(domains), record, takes))
            for law in laws:
                measured(f"composed_{law}", lockstep_rate(args.duration, next(domains), law=law))
            # recording and recording with the dashboard as A B B A: two pairs, one each way round (the
            # machine's speed flips between two levels from one run to the next: a pair's ratio is noisy)
            runs = []
            for order, dashboard in enumerate((False, True, True, False)):
                name = f"{round_}-{order}"
                runs.append(lockstep_rate(args.duration, next(domains), bag=Path(directory) / f"bag{name}",
                                          rrd=Path(directory) / f"{name}.rrd" if dashboard else None))
            measured("composed_recording", runs[0])
            measured("composed_recording_dashboard", runs[1])
            dashboard_ratios += [runs[1]["ticks_per_s"] / runs[0]["ticks_per_s"],
                                 runs[2]["ticks_per_s"] / runs[3]["ticks_per_s"]]
            measured("raw_chain", {"ticks_per_s": raw_chain_rate(ticks // 2, next(domains))})
            measured("raw_chain_observed", {"ticks_per_s": raw_chain_rate(ticks // 2, next(domains), observers=1)})
            measured("raw_graph_chain", {"ticks_per_s": raw_graph_chain_rate(ticks // 2, next(domains))})
            short = args.duration / 2
            measured("processes", lockstep_rate(short, next(domains), composed=False))
            measured("processes_recording", lockstep_rate(short, next(domains), composed=False,
                                                          bag=Path(directory) / f"processes{round_}"))
    for key, values in rates.items():
        results[f"{key}_ticks_per_s"] = statistics.median(values)
    for key, count in misses.items():
        results[f"{key}_misses"] = count

    def paired(numerator: str, denominator: str) -> float:
        """The median over the rounds of numerator / denominator, each pair measured in one round."""
        return statistics.median(a / b for a, b in zip(rates[numerator], rates[denominator]))
    results.update({f"composed_{law}_over_graph_chain": paired(f"composed_{law}", "graph_chain") for law in laws})
    results.update({
        "composed_pd_over_graph_chain_rcl_take": paired("composed_pd", "graph_chain_rcl_take"),
        "composed_recording_over_graph_chain_recording": paired("composed_recording", "graph_chain_recording"),
        "composed_recording_over_inprocess_chain_recording": paired("composed_recording", "inprocess_chain_recording"),
        "composed_recording_over_inprocess_chain_clock_recording":
            paired("composed_recording", "inprocess_chain_clock_recording"),
        "composed_dashboard_over_recording": statistics.median(dashboard_ratios),
        "processes_over_raw_graph_chain": paired("processes", "raw_graph_chain"),
        "processes_over_raw_chain": paired("processes", "raw_chain"),
        "composed_over_inprocess_chain": paired("composed_pd", "inprocess_chain"),
        "composed_over_inprocess_chain_messages": paired("composed_pd", "inprocess_chain_messages"),
        "composed_over_processes": paired("composed_pd", "processes"),
        "composed_real_time_factor": results["composed_pd_ticks_per_s"] * 200e-6,
        "composed_recording_real_time_factor": results["composed_recording_ticks_per_s"] * 200e-6,
        "composed_recording_dashboard_real_time_factor": results["composed_recording_dashboard_ticks_per_s"] * 200e-6})
    if args.json:
        print(json.dumps(results))
        return results
    r = results

    def line(label, rate, note=""):
        print(f"{label:<40} {rate:8.0f} ticks/s  ({rate * 200e-6:5.2f}x real time){note}")
    print(f"{'raw rclpy ping-pong, 2 processes':<40} {r['pingpong_round_trips_per_s']:8.0f} round trips/s")
    line("bare in-process chain, message objects", r["inprocess_chain_messages_ticks_per_s"],
         f"  misses {r['inprocess_chain_messages_misses']}")
    line("bare in-process chain, CDR bytes", r["inprocess_chain_ticks_per_s"], f"  misses {r['inprocess_chain_misses']}")
    line("  + /clock, sim-time readers every tick", r["inprocess_chain_clock_every_tick_ticks_per_s"])
    line("  + /clock, sim-time readers per batch", r["inprocess_chain_clock_every_batch_ticks_per_s"])
    line("bare in-process chain, bytes + MCAP", r["inprocess_chain_recording_ticks_per_s"])
    line("  + /clock (recorded), readers per batch", r["inprocess_chain_clock_recording_ticks_per_s"])
    line("graph chain (what the graph sends)", r["graph_chain_ticks_per_s"], f"  misses {r['graph_chain_misses']}")
    line("graph chain + the recorder's writer", r["graph_chain_recording_ticks_per_s"])
    line("graph chain, taken with rcl_take", r["graph_chain_rcl_take_ticks_per_s"])
    for law in ("pd", "observer", "smc", "hinf"):
        line(f"composed graph, {law}", r[f"composed_{law}_ticks_per_s"], f"  misses {r[f'composed_{law}_misses']}")
    line("composed graph, recording a bag", r["composed_recording_ticks_per_s"])
    line("composed graph, bag + Rerun dashboard", r["composed_recording_dashboard_ticks_per_s"])
    line("raw 3-process chain", r["raw_chain_ticks_per_s"])
    line("raw 3-process chain + observer", r["raw_chain_observed_ticks_per_s"])
    line("raw graph chain, 4 processes", r["raw_graph_chain_ticks_per_s"])
    line("graph in separate processes", r["processes_ticks_per_s"])
    line("graph in separate processes, recording", r["processes_recording_ticks_per_s"])
    for law in laws:
        print(f"ratio composed {law:<8} / graph chain   {r[f'composed_{law}_over_graph_chain']:8.3f}  (target >= 0.5)")
    print(f"ratio composed pd / chain with rcl_take {r['composed_pd_over_graph_chain_rcl_take']:8.3f}")
    print(f"ratio recording / graph chain + writer  {r['composed_recording_over_graph_chain_recording']:8.3f}  "
          "(target >= 0.5)")
    print(f"ratio recording / bytes + MCAP chain    {r['composed_recording_over_inprocess_chain_recording']:8.3f}")
    print(f"ratio recording / + /clock, MCAP chain  {r['composed_recording_over_inprocess_chain_clock_recording']:8.3f}"
          "  (target >= 0.5)")
    print(f"ratio dashboard / recording             {r['composed_dashboard_over_recording']:8.3f}  (target >= 0.9; "
          f"{2 * ROUNDS} pairs, A B B A)")
    print(f"ratio processes / raw graph chain       {r['processes_over_raw_graph_chain']:8.3f}  (target >= 0.85)")
    print(f"ratio processes / raw 3-process chain   {r['processes_over_raw_chain']:8.3f}")
    print(f"ratio composed / bare chain (messages)  {r['composed_over_inprocess_chain_messages']:8.3f}")
    print(f"ratio composed / processes              {r['composed_over_processes']:8.1f}")
    return results


if __name__ == "__main__":
    main()
