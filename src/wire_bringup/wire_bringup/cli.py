"""wire-sim: run the wire actuator testbed.

    wire-sim run [--law pd] [--reference square|sine|step] [--duration S] [--json]
"""

import argparse
from dataclasses import fields
import json
import os
from pathlib import Path
import signal
import sys
import time

import numpy as np

from wire_core.metrics import tracking_metrics
from wire_core.reference import Reference
from wire_core.validation import ConfigError, positive

from . import compare
from .graph import GraphError, GraphRun

TICK = 200e-6


def config_dir() -> Path:
    """The project's config/ folder: $WIRE_SIM_CONFIG (set by setup.bash) or ./config."""
    return Path(os.environ.get("WIRE_SIM_CONFIG", "config")).resolve()


def default_domain_id() -> int:
    """A DDS domain of this run's own (1..100), unless ROS_DOMAIN_ID or --domain-id says otherwise."""
    return int(os.environ.get("ROS_DOMAIN_ID", 1 + os.getpid() % 100))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wire-sim", description="Wire-driven actuator testbed.")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run the three nodes in lockstep and print tracking metrics")
    run.add_argument("--law", default="pd", help="control law: a file config/controllers/LAW.yaml (default pd)")
    run.add_argument("--reference", default="square", help="square, sine or step (default square)")
    run.add_argument("--frequency", type=float, default=0.5, help="reference frequency, Hz (default 0.5)")
    run.add_argument("--amplitude", type=float, default=0.5, help="half the peak-to-peak width, rad (default 0.5)")
    run.add_argument("--offset", type=float, default=0.5, help="centre of the wave, rad (default 0.5)")
    run.add_argument("--duration", type=float, default=4.0, help="simulated seconds (default 4)")
    run.add_argument("--real-time-factor", type=float, default=0.0,
                     help="pace the loop to the wall clock (1 = real time; default 0: as fast as possible)")
    run.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the run (default: own)")
    run.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit, s (default 600)")
    run.add_argument("--trace", type=Path, help="write every tick to this CSV file")
    run.add_argument("--log-dir", type=Path, default=None,
                     help="keep the nodes' logs and parameter file here (default log/wire-sim/<time>-<pid>)")
    run.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    run.set_defaults(func=run_command)
    compare.add_parser(commands, config_dir)
    return parser


def run_command(args) -> int:
    if args.log_dir is None:
        args.log_dir = Path("log", "wire-sim", time.strftime("%Y%m%d-%H%M%S-") + str(os.getpid()))
    reference = Reference(args.reference, args.frequency, args.amplitude, args.offset)
    duration = positive("duration", args.duration)
    controllers = config_dir() / "controllers"
    graph = GraphRun(
        parameters={
            "plant": {"duration": duration, "real_time_factor": args.real_time_factor},
            "bridge": {},
            "controller": {"law": args.law, "controllers_dir": str(controllers),
                           "reference.shape": reference.shape, "reference.frequency": reference.frequency,
                           "reference.amplitude": reference.amplitude, "reference.offset": reference.offset},
        },
        domain_id=default_domain_id() if args.domain_id is None else args.domain_id,
        duration=duration, tick=TICK, timeout=args.timeout, log_dir=args.log_dir,
        progress=sys.stderr.isatty() and not args.json)
    trace, wall = graph.run()
    summary = {"law": args.law, "reference": reference.shape, "frequency": reference.frequency,
               "duration": duration, "ticks": len(trace),
               **tracking_metrics(trace.time, trace.reference, trace.load_angle, reference),
               "wall_seconds": wall, "sim_seconds_per_wall_second": (len(trace) * TICK / wall) if wall else None}
    summary["logs"] = str(args.log_dir)
    if args.trace:
        write_trace(trace, args.trace)
        summary["trace"] = str(args.trace)
    print(json.dumps(summary) if args.json else format_summary(summary))
    return 0


def write_trace(trace, path: Path) -> None:
    """One CSV row per tick, every float with 17 significant digits (exact round trip)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [spec.name for spec in fields(trace)]
    np.savetxt(path, np.column_stack([getattr(trace, name) for name in names]), delimiter=",",
               header=",".join(names), comments="", fmt="%.17g")


def format_summary(summary: dict) -> str:
    def number(value, unit, digits=4):
        return "n/a" if value is None else f"{value:.{digits}g} {unit}".strip()
    speed = summary["sim_seconds_per_wall_second"]
    lines = [f"wire-sim run: law {summary['law']}, {summary['reference']} at {summary['frequency']:g} Hz, "
             f"{summary['duration']:g} s simulated",
             f"  overshoot            {number(summary['overshoot_percent'], '%')}",
             f"  settling time (2 %)  {number(summary['settling_time'], 's')}",
             f"  steady-state error   {number(summary['steady_state_error'], 'rad')}",
             f"  RMS tracking error   {number(summary['rms_error'], 'rad')}",
             f"  ticks                {summary['ticks']}",
             f"  speed                {number(speed, 'x real time', 3)} "
             f"({summary['ticks'] / summary['wall_seconds']:.0f} ticks/s)" if speed else "  speed  n/a"]
    if "trace" in summary:
        lines.append(f"  trace                {summary['trace']}")
    lines.append(f"  node logs            {summary['logs']}")
    return "\n".join(lines)


def interrupt(signum, _frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, interrupt)  # SIGTERM stops the nodes like Ctrl-C does
    try:
        return args.func(args)
    except (ConfigError, GraphError) as error:
        print(f"wire-sim: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("wire-sim: interrupted; nodes stopped", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
