"""Lockstep loop rate of the three-node graph against raw rclpy ping-pong, measured in one run.

    python bench/loop_rate.py [--duration 1.0] [--round-trips 3000]

Prints the plain rclpy round trips/s between two processes (SingleThreadedExecutor,
std_msgs/Float64, the lockstep QoS), the ticks/s of raw_chain.py (the graph's four hops in
three bare processes: the ceiling of any three-process loop here), the graph's lockstep
ticks/s (plant + bridge + controller over DDS, 4 hops a tick, plus the run monitor) without
and with the bag recorder and with the dashboard, and their ratios.
"""

import argparse
import json
import os
from pathlib import Path
import signal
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

HERE = Path(__file__).resolve().parent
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


def lockstep_rate(duration: float, domain_id: int, bag: Path | None = None, rrd: Path | None = None) -> float:
    """Plant ticks per wall second of a default run (PD law, square reference), optionally recording
    a bag and/or feeding the Rerun dashboard (saved to ``rrd``: the same batched logging as live)."""
    dashboard = Dashboard(open_stream(save=rrd)[0]) if rrd else None
    graph = GraphRun(parameters={"plant": {"duration": duration}, "bridge": {},
                                 "controller": {"controllers_dir": str(REPO / "config" / "controllers")}},
                     domain_id=domain_id, duration=duration, bag=bag, dashboard=dashboard)
    monitor = graph.run()
    return len(monitor.states) / monitor.wall_seconds()


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds of the graph run")
    parser.add_argument("--round-trips", type=int, default=3000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    claims = [claim("bench") for _ in range(6)]   # one domain per measurement, held to the end
    domains = [held.domain_id for held in claims]
    print("measuring raw rclpy ping-pong...", file=sys.stderr)
    round_trips = ping_pong_rate(args.round_trips, domains[0])
    print("measuring the raw 3-process chain, without and with an observer...", file=sys.stderr)
    chain = raw_chain_rate(round(args.duration * 5000), domains[4])
    chain_observed = raw_chain_rate(round(args.duration * 5000), domains[5], observers=1)
    print("measuring the lockstep graph...", file=sys.stderr)
    ticks = lockstep_rate(args.duration, domains[1])
    print("measuring the lockstep graph while recording a bag...", file=sys.stderr)
    with tempfile.TemporaryDirectory() as directory:
        recording = lockstep_rate(args.duration, domains[2], Path(directory) / "bench")
        print("measuring the lockstep graph with the Rerun dashboard...", file=sys.stderr)
        dashboard = lockstep_rate(args.duration, domains[3], rrd=Path(directory) / "bench.rrd")
    results = {"pingpong_round_trips_per_s": round_trips, "lockstep_ticks_per_s": ticks,
               "lockstep_recording_ticks_per_s": recording,
               "lockstep_real_time_factor": ticks * 200e-6, "lockstep_over_pingpong": ticks / round_trips,
               "lockstep_dashboard_ticks_per_s": dashboard,
               "recording_over_plain": recording / ticks, "dashboard_over_plain": dashboard / ticks,
               "raw_chain_ticks_per_s": chain, "raw_chain_observed_ticks_per_s": chain_observed,
               "lockstep_over_raw_chain": ticks / chain,
               "lockstep_recording_over_raw_chain_observed": recording / chain_observed}
    if args.json:
        print(json.dumps(results))
    else:
        print(f"raw rclpy ping-pong     {round_trips:8.0f} round trips/s")
        print(f"raw 3-process chain     {chain:8.0f} ticks/s  ({chain * 200e-6:.3f}x real time: the ceiling)")
        print(f"raw chain + observer    {chain_observed:8.0f} ticks/s  ({chain_observed * 200e-6:.3f}x real time)")
        print(f"lockstep graph          {ticks:8.0f} ticks/s  ({ticks * 200e-6:.3f}x real time at 5 kHz)")
        print(f"lockstep + recording    {recording:8.0f} ticks/s  ({recording * 200e-6:.3f}x real time)")
        print(f"ratio lockstep/pingpong {ticks / round_trips:8.3f}")
        print(f"ratio lockstep/chain    {ticks / chain:8.3f}   recording/observed chain {recording / chain_observed:.3f}")
        print("target: lockstep + recording >= 1.0x real time (5000 ticks/s)")
        print(f"lockstep + dashboard    {dashboard:8.0f} ticks/s  ({dashboard * 200e-6:.3f}x real time)")
        print(f"ratio recording/plain   {recording / ticks:8.3f}")
        print(f"ratio dashboard/plain   {dashboard / ticks:8.3f}  (target: >= 0.9)")
    return results


if __name__ == "__main__":
    main()
