"""wire-sim: run the wire actuator testbed.

    wire-sim run [--law pd] [--reference square|sine|step] [--duration S] [--switch T:LAW,...]
                 [--params FILE] [--json] [--trace FILE.csv]
    wire-sim switch LAW            switch the running graph's law (SetParameters service)
    wire-sim param NODE NAME VALUE set a run-time parameter of a running node
    wire-sim compare | design | tune  (offline tools)
"""

import argparse
from collections import Counter
from dataclasses import asdict, fields
import json
import os
from pathlib import Path
import signal
import sys
import time

import yaml

from wire_core.validation import ConfigError, load_yaml, non_negative
from wire_graph import contract
from wire_graph.parameters import config_dir
from wire_recorder_node.errors import BagError

from . import bag_commands, compare, design, identify, sweep, tune
from .domains import own_domain_id, running_graph_domain
from .errors import GraphError
from .parameter_files import ROLES, read_parameter_file

# The graph, the compiled core and Rerun are imported by the commands that use them, so that
# `wire-sim --help` and argument errors answer at once.

TICK = 200e-6


class OneLineParser(argparse.ArgumentParser):
    """argparse whose error is one line, ``wire-sim CMD: argument --x: reason`` (usage: --help).
    The subcommands' parsers are of the same class."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message}\n")


def yaml_value(text: str):
    """A parameter value written as YAML (0.5, true, hinf, [1, 2])."""
    try:
        return load_yaml(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"value: not a YAML value: {text!r} ({getattr(error, 'problem', None) or error})") from None


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="wire-sim", description="Wire-driven actuator testbed.")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run the three nodes in lockstep and print tracking metrics")
    run.add_argument("--law", help="control law: a file config/controllers/LAW.yaml (default pd)")
    run.add_argument("--reference", help="square, sine, step or triangle (default square)")
    run.add_argument("--frequency", type=float, help="reference frequency, Hz (default 0.5)")
    run.add_argument("--amplitude", type=float, help="half the peak-to-peak width, rad (default 0.5)")
    run.add_argument("--offset", type=float, help="centre of the wave, rad (default 0.5)")
    run.add_argument("--duration", type=float, help="simulated seconds (default 4; 0: until Ctrl-C)")
    run.add_argument("--switch", help="scheduled law switches at simulated times, e.g. 1.0:hinf,2.0:smc")
    run.add_argument("--params", type=Path, help="ROS parameters file for the graph (node: ros__parameters:)")
    run.add_argument("--real-time-factor", type=float,
                     help="pace the loop to the wall clock (1 = real time; default 0: as fast as possible)")
    run.add_argument("--processes", action="store_true",
                     help="one process per node (as ros2 run starts them; default: the nodes composed in this process)")
    run.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else a free one)")
    run.add_argument("--timeout", type=float, default=None,
                     help="wall-clock limit, s (default 600; none for --duration 0)")
    run.add_argument("--trace", type=Path, help="write every tick to this CSV file")
    run.add_argument("--bag", type=Path, help="record every topic to this bag (rosbag2 layout, MCAP): "
                                              "bags/NAME or bags/NAME.mcap -> bags/NAME/NAME_0.mcap")
    run.add_argument("--log-dir", type=Path, default=None,
                     help="keep the nodes' logs and parameter file here (default log/wire-sim/<time>-<pid>)")
    run.add_argument("--rerun", action="store_true", help="live dashboard in a spawned Rerun viewer")
    run.add_argument("--rerun-connect", metavar="URL", help="live dashboard to a Rerun viewer at URL "
                                                           "(e.g. rerun+http://127.0.0.1:9876/proxy)")
    run.add_argument("--rerun-serve", action="store_true",
                     help="live dashboard in a web viewer served on 127.0.0.1 (headless boxes)")
    run.add_argument("--rrd", type=Path, help="save the dashboard recording to this .rrd file")
    run.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    run.set_defaults(func=run_command)
    switch = commands.add_parser("switch", help="switch the law of a running graph")
    switch.add_argument("law")
    switch.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the running graph (default: $ROS_DOMAIN_ID, else the one wire-sim run going)")
    switch.set_defaults(func=lambda args: parameter_command(args.domain_id, "controller", "law", args.law))
    param = commands.add_parser("param", help="set a run-time parameter of a running node (law, reload, reference.*, plant parameters, faults.*)")
    param.add_argument("node", choices=sorted(contract.NODE_NAMES.values()))
    param.add_argument("name")
    param.add_argument("value", help="a YAML value: 0.5, true, hinf, ...")
    param.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the running graph (default: $ROS_DOMAIN_ID, else the one wire-sim run going)")
    param.set_defaults(func=lambda args: parameter_command(args.domain_id, ROLES[args.node], args.name,
                                                           yaml_value(args.value)))
    compare.add_parser(commands, config_dir)
    bag_commands.add_parser(commands, config_dir)
    design.add_parser(commands)
    tune.add_parser(commands)
    sweep.add_parser(commands, config_dir)
    identify.add_parser(commands, config_dir)
    return parser


def graph_parameters(args) -> dict:
    """The file's parameters (if any), then what the command line gives explicitly."""
    parameters = {"plant": {}, "bridge": {}, "controller": {}}
    if args.params:
        for role, values in read_parameter_file(args.params).items():
            parameters[role].update(values)
    plant, controller = parameters["plant"], parameters["controller"]
    for role in ("plant", "bridge"):
        tick = parameters[role].get("tick", TICK)
        if tick != TICK:
            raise ConfigError(f"{args.params}: {contract.NODE_NAMES[role]}: tick: wire-sim runs the graph at "
                              f"{TICK:g} s, the paper's sample time (got {tick!r})")
    controller.setdefault("controllers_dir", str(config_dir() / "controllers"))
    given = {"law": args.law, "switch_schedule": args.switch, "reference.shape": args.reference,
             "reference.frequency": args.frequency, "reference.amplitude": args.amplitude,
             "reference.offset": args.offset}
    controller.update({key: value for key, value in given.items() if value is not None})
    if args.duration is not None:
        plant["duration"] = args.duration
    non_negative("duration", plant.setdefault("duration", 4.0))
    if args.real_time_factor is not None:
        plant["real_time_factor"] = args.real_time_factor
    return parameters


def run_command(args) -> int:
    from wire_core.controller import parse_schedule
    from wire_core.reference import Reference

    from wire_recorder_node.bagfile import bag_paths
    from .graph import GraphRun
    parameters = graph_parameters(args)
    controller = parameters["controller"]
    defaults = Reference()
    try:   # checked here, before anything starts, in the controller's words
        reference = Reference(*(controller.get(f"reference.{f.name}", getattr(defaults, f.name))
                                for f in fields(Reference)))
    except ConfigError as error:
        raise ConfigError(f"{contract.NODE_NAMES['controller']}: {error}") from None
    parse_schedule(controller.get("switch_schedule", ""))
    duration = parameters["plant"]["duration"]
    if args.bag and bag_paths(args.bag)[0].exists():
        raise ConfigError(f"--bag: {bag_paths(args.bag)[0]} exists already; name a new bag or remove that one")
    if args.log_dir is None:
        args.log_dir = Path("log", "wire-sim", time.strftime("%Y%m%d-%H%M%S-") + str(os.getpid()))
    dashboard = served = None
    if args.rerun or args.rerun_connect or args.rerun_serve or args.rrd:
        from .dashboard import GRPC_PORT, WEB_VIEWER_PORT, Dashboard, open_stream, stop_served, viewer_problem
        problem = viewer_problem(spawn=args.rerun, connect=args.rerun_connect, serve=args.rerun_serve)
        if problem:
            raise ConfigError(problem)
        stream, served = open_stream(spawn=args.rerun, connect=args.rerun_connect, serve=args.rerun_serve,
                                     save=args.rrd)
        dashboard = Dashboard(stream)
        if served:
            print(f"wire-sim: web viewer on http://127.0.0.1:{WEB_VIEWER_PORT} "
                  f"(?url=rerun%2Bhttp://127.0.0.1:{GRPC_PORT}/proxy)", file=sys.stderr)
    graph = GraphRun(parameters=parameters,
                     domain_id=own_domain_id(args.domain_id),
                     duration=duration, tick=TICK, log_dir=args.log_dir,
                     timeout=args.timeout if args.timeout is not None else (600.0 if duration else float("inf")),
                     progress=sys.stderr.isatty() and not args.json, bag=args.bag,
                     description={"law": controller.get("law", "pd"), "duration": duration,
                                  "reference": json.dumps(asdict(reference)),
                                  "parameters": json.dumps(parameters, sort_keys=True)},
                     dashboard=dashboard, composed=not args.processes)
    try:
        return report_run(args, graph, parameters, reference, dashboard, served)
    finally:
        if served:
            stop_served(served)


def report_run(args, graph, parameters: dict, reference, dashboard, served) -> int:
    """Run the graph, print its summary (the summary so far when interrupted); 130 if interrupted.
    A served web viewer keeps serving after a complete run until Ctrl-C."""
    from wire_graph.runtime import stop_on_signals

    with stop_on_signals(graph.interrupt, ignore_once_stopped=True):   # a Ctrl-C just after the run: a summary still
        monitor = graph.run()
        summary = run_summary(args, graph, monitor, parameters, reference, dashboard)
        print(json.dumps(summary) if args.json else format_summary(summary), flush=True)
    if graph.interrupted:
        print("wire-sim: interrupted; nodes stopped", file=sys.stderr)
        return 130
    if served and served.poll() is None:  # not dropped mid-run (gone, and warned about)
        print("wire-sim: run complete; the web viewer keeps serving until Ctrl-C", file=sys.stderr)
        served.wait()
    return 0


def run_summary(args, graph, monitor, parameters: dict, reference, dashboard) -> dict:
    """The summary of a run (of what it ran, when interrupted): metrics, laws, pace, files."""
    from wire_core.metrics import tracking_metrics

    from wire_recorder_node.bagfile import bag_paths, recorder_counts
    controller, duration = parameters["controller"], parameters["plant"]["duration"]
    if dashboard is not None:
        dashboard.stream.flush()
    trace, wall = monitor.trace(), monitor.wall_seconds()
    summary = {"law": controller.get("law", "pd"), "reference": reference.shape, "frequency": reference.frequency,
               "duration": duration, "ticks": len(trace),
               **tracking_metrics(trace.time, trace.reference, trace.load_angle, reference),
               "laws": law_summary(monitor), "wall_seconds": wall,
               "safe_state_samples": len(monitor.tally.awaiting_command),
               "sim_seconds_per_wall_second": (len(trace) * TICK / wall) if wall else None,
               "mode": "processes" if args.processes else "composed", "schedule_misses": graph.misses,
               **run_figures(graph.node_figures), "outside_subscribers": graph.outside_subscribers,
               "interrupted": graph.interrupted,
               "logs": str(args.log_dir)}
    real_time_factor = parameters["plant"].get("real_time_factor", 0.0)
    if real_time_factor:
        summary["real_time_factor"] = real_time_factor
    if args.rrd:
        summary["rrd"] = str(args.rrd)
    if args.bag:
        counts = recorder_counts(args.bag)
        summary["bag"] = str(bag_paths(args.bag)[0])
        summary["recorded_messages"] = sum(counts["received"].values())
        summary["lost_messages"] = sum(counts["lost"].values())
    if args.trace:
        write_trace(trace, args.trace)
        summary["trace"] = str(args.trace)
    return summary


def run_figures(node_figures: dict) -> dict:
    """Pace and back-pressure figures from the nodes (their last report): ticks published more than
    one tick behind the wall clock, the worst lag, and publishes that waited for a slow reader."""
    plant = node_figures.get(contract.NODE_NAMES["plant"], {})

    def number(value, kind):
        return None if value is None else kind(value)
    return {"late_ticks": number(plant.get("late_ticks"), int), "worst_lag": number(plant.get("worst_lag_s"), float),
            "publish_waits": sum(int(figures.get("publish_waits", 0)) for figures in node_figures.values()),
            "publish_wait_seconds": sum(float(figures.get("publish_wait_s", 0)) for figures in node_figures.values())}


def law_summary(monitor) -> dict:
    """Per law used: its share of the ticks, and its compute time per sample (controller/status)."""
    laws = monitor.law_per_tick()
    shares = Counter(laws)
    status = monitor.status
    timing = {}
    if status is not None:
        timing = {name: (mean, peak) for name, mean, peak in
                  zip(status.laws, status.law_compute_time_mean, status.law_compute_time_max)}
    return {name: {"tick_share": count / len(laws), "first_tick": laws.index(name),
                   "compute_time_mean": timing.get(name, (None, None))[0],
                   "compute_time_max": timing.get(name, (None, None))[1]}
            for name, count in shares.items()}


def parameter_command(domain_id, role: str, name: str, value) -> int:
    """Set one parameter of a running node. A refusal is ``NODE: the node's reason``, the very
    line the same value gives at start-up (``wire-sim: wire_controller: reference.amplitude: ...``)."""
    from .parameters_client import set_parameter
    domain = running_graph_domain(domain_id)
    reason = set_parameter(domain, contract.NODE_NAMES[role], name, value)
    if reason is not None:
        raise ConfigError(f"{contract.NODE_NAMES[role]}: {reason}")
    print(f"{contract.NODE_NAMES[role]}: {name} = {value!r}")
    return 0


def write_trace(trace, path: Path) -> None:
    """One CSV row per tick, every float with 17 significant digits (exact round trip)."""
    import numpy as np
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [spec.name for spec in fields(trace)]
    np.savetxt(path, np.column_stack([getattr(trace, name) for name in names]), delimiter=",",
               header=",".join(names), comments="", fmt="%.17g")


def format_summary(summary: dict) -> str:
    def number(value, unit, digits=4):
        return "n/a" if value is None else f"{value:.{digits}g} {unit}".strip()
    speed = summary["sim_seconds_per_wall_second"]
    simulated = f"{summary['ticks'] * TICK:g} s simulated"
    if not summary["duration"]:
        simulated += " (until stopped)"
    elif summary["interrupted"]:
        simulated += f" of {summary['duration']:g}"
    lines = [f"wire-sim run: law {summary['law']}, {summary['reference']} at {summary['frequency']:g} Hz, {simulated}",
             f"  overshoot            {number(summary['overshoot_percent'], '%')}",
             f"  settling time (2 %)  {number(summary['settling_time'], 's')}",
             f"  steady-state error   {number(summary['steady_state_error'], 'rad')}",
             f"  RMS tracking error   {number(summary['rms_error'], 'rad')}",
             f"  ticks                {summary['ticks']}",
             f"  speed                {number(speed, 'x real time', 3)} "
             f"({summary['ticks'] / summary['wall_seconds']:.0f} ticks/s)" if speed else "  speed  n/a"]
    if summary["schedule_misses"]:
        lines.append(f"  schedule misses      {summary['schedule_misses']} (a take found no message: see the logs)")
    if "real_time_factor" in summary:
        lag = summary["worst_lag"]
        lines.append(f"  pace                 {summary['late_ticks']} ticks more than one tick late, worst lag "
                     + ("n/a" if lag is None else f"{1e3 * lag:.2f} ms") + f" (asked {summary['real_time_factor']:g}x)")
    if summary["publish_waits"]:
        lines.append(f"  held back            {summary['publish_waits']} publishes blocked "
                     f"{summary['publish_wait_seconds']:.3g} s in all, waiting for a slow subscriber (over 1 ms each)")
    for name, topics in summary["outside_subscribers"].items():
        lines.append(f"  outside subscriber   {name} on {len(topics)} lockstep topic{'s' * (len(topics) > 1)}")
    for name, law in summary["laws"].items():
        compute = law["compute_time_mean"]
        lines.append(f"  law {name:<16} {100 * law['tick_share']:5.1f} % of ticks"
                     + (f", {1e6 * compute:.1f} us per update" if compute is not None else ""))
    if summary["safe_state_samples"]:
        lines.append(f"  WATCHDOG             {summary['safe_state_samples']} samples answered with PWM 0: "
                     "the controller was silent (see the bridge's log)")
    if "trace" in summary:
        lines.append(f"  trace                {summary['trace']}")
    if "rrd" in summary:
        lines.append(f"  rrd                  {summary['rrd']}")
    if "bag" in summary:
        lines.append(f"  bag                  {summary['bag']} ({summary['recorded_messages']} messages, "
                     f"{summary['lost_messages']} lost)")
    lines.append(f"  node logs            {summary['logs']}")
    return "\n".join(lines)


def interrupt(signum, _frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, interrupt)  # SIGTERM stops the nodes like Ctrl-C does
    signal.signal(signal.SIGINT, signal.default_int_handler)   # even when started with SIGINT ignored
    try:
        code = args.func(args)
    except (ConfigError, GraphError, BagError) as error:
        print(f"wire-sim: {error}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print("wire-sim: interrupted; nodes stopped", file=sys.stderr)
        code = 130
    if argv is None and args.command in ("switch", "param"):
        # The client has closed its participant; skip the interpreter's exit, where Fast DDS's
        # atexit shutdown sleeps 2 x 100 ms (bench/param_latency.py).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
