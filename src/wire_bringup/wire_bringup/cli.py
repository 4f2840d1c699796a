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
import threading
import time

import yaml

from wire_core.validation import (MAX_RATE, PRECISIONS, REALIZATIONS, TICK, ConfigError, argument, bag_duration,
                                  bag_size, duration, finite, load_yaml, one_line, one_of, positive, within)
from wire_core.codegen.target import DEFAULT_PART, PARTS
from wire_graph import contract
from wire_graph.parameters import config_dir
from wire_recorder_node.errors import BagError

from . import bag_commands, compare, design, export, identify, sweep, tune
from .domains import own_domain_id, running_graph_domain
from .errors import GraphError
from .options import InputPath, add_overwrite, discard_claims, outputs

# The graph, the compiled core and Rerun are imported by the commands that use them, so that
# `wire-sim --help` and argument errors answer at once.


class OneLineParser(argparse.ArgumentParser):
    """argparse whose error is one line, ``wire-sim CMD: argument --x: reason`` (usage: --help).
    The subcommands' parsers are of the same class."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message}\n")


PARAMETER_SCALARS = (bool, int, float, str)   # what a ROS parameter holds, or a non-empty list of one of them


def yaml_value(text: str):
    """A parameter value written as YAML (0.5, true, hinf, [1, 2]): one a ROS parameter can hold."""
    try:
        value = load_yaml(text)
    except yaml.YAMLError as error:
        reason = " ".join(str(getattr(error, "problem", None) or error).split())
        raise ConfigError(f"value: not a YAML value: {text!r} ({reason})") from None
    items = value if isinstance(value, list) else [value]
    if not items or not all(type(item) in PARAMETER_SCALARS for item in items) or len({type(item) for item in items}) > 1:
        raise ConfigError(f"value: {text!r} is no ROS parameter value: give a number, true or false, a string, "
                          "or a list of numbers, booleans or strings of one kind")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="wire-sim", description="Wire-driven actuator testbed.")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run the three nodes in lockstep and print tracking metrics")
    run.add_argument("--law", help="control law: a file config/controllers/LAW.yaml (default pd)")
    run.add_argument("--reference", help="square, sine, step or triangle (default square)")
    run.add_argument("--frequency", type=argument(finite), help="reference frequency, Hz (default 0.5)")
    run.add_argument("--amplitude", type=argument(finite), help="half the peak-to-peak width, rad (default 0.5)")
    run.add_argument("--offset", type=argument(finite), help="centre of the wave, rad (default 0.5)")
    run.add_argument("--duration", type=argument(duration, until_stopped=True),
                     help="simulated seconds (default 4; 0: until Ctrl-C)")
    run.add_argument("--switch", help="scheduled law switches at simulated times, e.g. 1.0:hinf,2.0:smc")
    run.add_argument("--params", type=InputPath, help="ROS parameters file for the graph (node: ros__parameters:)")
    run.add_argument("--real-time-factor", type=argument(within, low=0.0, high=MAX_RATE),
                     help="pace the loop to the wall clock (1 = real time; default 0: as fast as possible)")
    run.add_argument("--processes", action="store_true",
                     help="one process per node (as ros2 run starts them; default: the nodes composed in this process)")
    run.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else a free one)")
    run.add_argument("--timeout", type=argument(positive), default=None,
                     help="wall-clock limit, s (default 600; none for --duration 0)")
    run.add_argument("--trace", type=Path, help="write every tick to this CSV file")
    run.add_argument("--bag", type=Path, help="record every topic to this bag (rosbag2 layout, MCAP): "
                                              "bags/NAME or bags/NAME.mcap -> bags/NAME/NAME_0.mcap")
    run.add_argument("--max-bag-size", type=argument(bag_size, parse=int), default=0, metavar="BYTES",
                     help="split the bag into files of this size, as ros2 bag record does "
                          "(NAME_0.mcap, NAME_1.mcap, ... in one metadata.yaml; default 0: one file)")
    run.add_argument("--max-bag-duration", type=argument(bag_duration, parse=int), default=0, metavar="SECONDS",
                     help="split the bag into files of this much simulated time (default 0: no splitting)")
    run.add_argument("--log-dir", type=Path, default=None,
                     help="keep the nodes' logs and parameter file here (default log/wire-sim/<time>-<pid>)")
    run.add_argument("--rerun", action="store_true", help="live dashboard in a spawned Rerun viewer")
    run.add_argument("--rerun-connect", metavar="URL", help="live dashboard to a Rerun viewer at URL "
                                                           "(e.g. rerun+http://127.0.0.1:9876/proxy)")
    run.add_argument("--rerun-serve", action="store_true",
                     help="live dashboard in a web viewer served on 127.0.0.1 (headless boxes)")
    run.add_argument("--rrd", type=Path, help="save the dashboard recording to this .rrd file")
    run.add_argument("--sil", nargs="?", const="", default=None, metavar="LAWS",
                     help="run laws as their generated C, compiled at start-up (software in the loop): the ones "
                          "named (comma-separated), or without LAWS those of --law and --switch")
    run.add_argument("--sil-precision", type=argument(one_of, parse=str, choices=PRECISIONS),
                     help="the generated C's arithmetic: double (default) or float (the TMS320C30's 32 bits)")
    run.add_argument("--sil-realization", type=argument(one_of, parse=str, choices=REALIZATIONS),
                     help="the generated C's state basis (default designed; docs/codegen.md)")
    run.add_argument("--pil", nargs="?", const="", default=None, metavar="LAWS",
                     help="run laws as their float C built for a Cortex-M4F part, on an emulated core (processor in "
                          "the loop): the ones named (comma-separated), or without LAWS those of --law and --switch")
    run.add_argument("--pil-part", type=argument(one_of, parse=str, choices=tuple(PARTS)),
                     help=f"the part of --pil: {', '.join(PARTS)} (default {DEFAULT_PART}; docs/codegen.md)")
    run.add_argument("--pil-realization", type=argument(one_of, parse=str, choices=REALIZATIONS),
                     help="the state basis of --pil's C (default designed; docs/codegen.md)")
    run.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    add_overwrite(run)
    run.set_defaults(func=run_command)
    switch = commands.add_parser("switch", help="switch the law of a running graph")
    switch.add_argument("law")
    switch.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the running graph (default: $ROS_DOMAIN_ID, else the one wire-sim run going)")
    switch.set_defaults(func=lambda args: parameter_command(args.domain_id, contract.NODE_NAMES["controller"], "law",
                                                            args.law))
    param = commands.add_parser("param", help="set a run-time parameter of a running node (law, reload, reference.*, plant parameters, faults.*)")
    param.add_argument("node", choices=sorted(contract.NODE_NAMES.values()))
    param.add_argument("name")
    param.add_argument("value", help="a YAML value: 0.5, true, hinf, ...")
    param.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the running graph (default: $ROS_DOMAIN_ID, else the one wire-sim run going)")
    param.set_defaults(func=lambda args: parameter_command(args.domain_id, args.node, args.name,
                                                           yaml_value(args.value)))
    compare.add_parser(commands, config_dir)
    bag_commands.add_parser(commands, config_dir)
    design.add_parser(commands)
    tune.add_parser(commands)
    sweep.add_parser(commands, config_dir)
    identify.add_parser(commands, config_dir)
    export.add_parser(commands, config_dir)
    return parser


def graph_parameters(args) -> dict:
    """The file's parameters (if any), then what the command line gives explicitly."""
    from .parameter_files import read_parameter_file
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
    for option in ("sil", "pil"):   # --sil or --pil alone: the laws the run names
        if getattr(args, option) is not None:
            from wire_core.controller import parse_schedule
            named = [controller.get("law", "pd"),
                     *(name for _, name in parse_schedule(controller.get("switch_schedule", "")))]
            controller[option] = getattr(args, option) or ",".join(dict.fromkeys(named))
    sil = set(controller.get("sil", "").split(","))
    both = [name for name in controller.get("pil", "").split(",") if name and name in sil]
    if both:
        raise ConfigError(f"--pil: law {both[0]} is in sil too: a law runs as its C on this machine or on the target, "
                          "not both")
    for key in ("sil_precision", "sil_realization", "pil_part", "pil_realization"):
        if getattr(args, key) is not None:
            option = key.split("_")[0]
            if not controller.get(option):
                raise ConfigError(f"--{key.replace('_', '-')}: sets how the laws of --{option} run, and there are "
                                  f"none: give --{option} too")
            controller[key] = getattr(args, key)
    if args.duration is not None:
        plant["duration"] = args.duration
    where = f"{args.params}: {contract.NODE_NAMES['plant']}: " if args.params and args.duration is None else ""
    try:
        plant["duration"] = duration("duration", plant.setdefault("duration", 4.0), until_stopped=True)
    except ConfigError as error:
        raise ConfigError(f"{where}{error}") from None
    if args.real_time_factor is not None:
        plant["real_time_factor"] = args.real_time_factor
    return parameters


def checked_schedule(controller: dict, run_duration: float) -> list:
    """The run's switch schedule, refused in one line if a switch falls at or after the end of a
    run of known duration (it would never happen)."""
    from wire_core.controller import parse_schedule
    schedule = parse_schedule(controller.get("switch_schedule", ""))
    late = [f"{moment:g}:{name}" for moment, name in schedule if run_duration and moment >= run_duration]
    if late:
        raise ConfigError(f"switch: {late[0]} is at or after the end of the {run_duration:g} s run: it would "
                          "never happen")
    return schedule


def run_command(args) -> int:
    from wire_core.reference import Reference

    from .graph import GraphRun
    parameters = graph_parameters(args)
    controller = parameters["controller"]
    defaults = Reference()
    try:   # checked here, before anything starts, in the controller's words
        reference = Reference(*(controller.get(f"reference.{f.name}", getattr(defaults, f.name))
                                for f in fields(Reference)))
    except ConfigError as error:
        raise ConfigError(f"{contract.NODE_NAMES['controller']}: {error}") from None
    run_duration = parameters["plant"]["duration"]
    schedule = checked_schedule(controller, run_duration)
    first_law = schedule[0][1] if schedule and schedule[0][0] == 0.0 else controller.get("law", "pd")
    files = outputs(args)
    if args.bag:   # NAME or NAME.mcap: the folder NAME, which the recorder makes
        files.recording("--bag", args.bag.with_suffix("") if args.bag.suffix == ".mcap" and not args.bag.exists()
                        else args.bag)
    for option in ("max_bag_size", "max_bag_duration"):
        if getattr(args, option) and not args.bag:
            raise ConfigError(f"--{option.replace('_', '-')}: splits the bag of --bag, and no --bag was given")
    for option in ("trace", "rrd"):
        if getattr(args, option):
            files.file(f"--{option}", getattr(args, option))
    if args.log_dir is None:
        args.log_dir = Path("log", "wire-sim", time.strftime("%Y%m%d-%H%M%S-") + str(os.getpid()))
    files.folder("--log-dir", args.log_dir)
    domain_id = own_domain_id(args.domain_id)   # a domain another graph holds: refused before a viewer starts
    dashboard = served = None
    if args.rerun or args.rerun_connect or args.rerun_serve or args.rrd:
        from .dashboard import GRPC_PORT, WEB_VIEWER_PORT, Dashboard, open_stream, viewer_problem
        problem = viewer_problem(spawn=args.rerun, connect=args.rerun_connect, serve=args.rerun_serve)
        if problem:
            raise ConfigError(problem)
        stream, served = open_stream(spawn=args.rerun, connect=args.rerun_connect, serve=args.rerun_serve,
                                     save=files.temporary(args.rrd) if args.rrd else None)
        dashboard = Dashboard(stream)
        if served:
            print(f"wire-sim: web viewer on http://127.0.0.1:{WEB_VIEWER_PORT} "
                  f"(?url=rerun%2Bhttp://127.0.0.1:{GRPC_PORT}/proxy)", file=sys.stderr)
    graph = GraphRun(parameters=parameters,
                     domain_id=domain_id,
                     duration=run_duration, tick=TICK, log_dir=args.log_dir,
                     timeout=args.timeout if args.timeout is not None else (600.0 if run_duration else float("inf")),
                     progress=sys.stderr.isatty() and not args.json, bag=args.bag,
                     bag_split={"max_bag_size": args.max_bag_size, "max_bag_duration": args.max_bag_duration},
                     description={"law": first_law, "duration": run_duration,
                                  "reference": json.dumps(asdict(reference)),
                                  "parameters": json.dumps(parameters, sort_keys=True)},
                     dashboard=dashboard, composed=not args.processes)
    try:
        return report_run(args, graph, parameters, reference, first_law, dashboard, served, files)
    finally:
        files.discard()
        if served:
            from .dashboard import stop_served
            stop_served(served)


def report_run(args, graph, parameters: dict, reference, first_law: str, dashboard, served, files) -> int:
    """Run the graph, write its files, print its summary (the summary so far when interrupted);
    130 if interrupted, 2 after the line saying it timed out. A served web viewer keeps serving after a complete run until Ctrl-C,
    which then ends it normally (status 0)."""
    from wire_graph.runtime import stop_on_signals

    with stop_on_signals(graph.interrupt, ignore_once_stopped=True):   # a Ctrl-C just after the run: a summary still
        monitor = graph.run()
        if dashboard is not None:
            dashboard.stream.flush()
        summary = run_summary(args, graph, monitor, parameters, reference, first_law)
        if args.trace:
            files.write(args.trace, trace_csv(monitor.trace()))
        files.commit()
        print(json.dumps(summary) if args.json else format_summary(summary), flush=True)
    if graph.interrupted:
        print("wire-sim: interrupted; nodes stopped", file=sys.stderr)
        return 130
    if graph.timed_out:
        of = f"of {round(graph.duration / graph.tick)} ticks" if graph.duration else "ticks, the run going until stopped"
        print(f"wire-sim: run timed out after {graph.timeout:g} s of wall time ({summary['ticks']} {of}); nodes stopped",
              file=sys.stderr)
        return 2
    if served and served.poll() is None:  # not dropped mid-run (gone, and warned about)
        print("wire-sim: run complete; the web viewer keeps serving until Ctrl-C", file=sys.stderr)
        try:
            served.wait()
        except KeyboardInterrupt:
            print("wire-sim: web viewer stopped", file=sys.stderr)
    return 0


def reference_stretch(trace, reference) -> int:
    """The ticks that followed ``reference`` (the run's initial one) before its first run-time change:
    the recorded reference equals it up to there."""
    import numpy as np
    from wire_core.reference import reference_value
    expected = np.array([reference_value(*reference.arguments, t) for t in trace.time])
    differs = np.nonzero(np.abs(trace.reference - expected) > 1e-9 * max(1.0, abs(reference.offset)))[0]
    return int(differs[0]) if len(differs) else len(trace)


def run_summary(args, graph, monitor, parameters: dict, reference, first_law: str) -> dict:
    """The summary of a run (of what it ran, when interrupted): metrics, laws, pace, files. After a
    run-time change of the reference, the metrics are those of the stretch before it."""
    from wire_core.metrics import tracking_metrics

    from wire_recorder_node.bagfile import bag_paths, recorder_counts
    duration = parameters["plant"]["duration"]
    trace, wall = monitor.trace(), monitor.wall_seconds()
    stretch = reference_stretch(trace, reference) if monitor.reference_changes else len(trace)
    summary = {"law": first_law, "reference": reference.shape, "frequency": reference.frequency,
               "duration": duration, "ticks": len(trace),
               **tracking_metrics(trace.time[:stretch], trace.reference[:stretch], trace.load_angle[:stretch],
                                  reference),
               "laws": law_summary(monitor), "wall_seconds": wall,
               "safe_state_samples": len(monitor.tally.awaiting_command),
               "sim_seconds_per_wall_second": (len(trace) * TICK / wall) if wall else None,
               "mode": "processes" if args.processes else "composed", "schedule_misses": graph.misses,
               **run_figures(graph.node_figures), "outside_subscribers": graph.outside_subscribers,
               "interrupted": graph.interrupted,
               "timed_out": graph.timed_out,
               "logs": str(args.log_dir)}
    if monitor.reference_changes:   # the first one's time exactly, from the recorded reference
        summary["reference_changes"] = [{"time": stretch * TICK if index == 0 else moment, "parameters": values}
                                        for index, (moment, values) in enumerate(monitor.reference_changes)]
        summary["metrics_until"] = stretch * TICK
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
        summary["trace"] = str(args.trace)
    if parameters["controller"].get("sil"):
        summary["sil"] = {"laws": parameters["controller"]["sil"].split(","),
                          "precision": parameters["controller"].get("sil_precision", "double"),
                          "realization": parameters["controller"].get("sil_realization", "designed")}
    if parameters["controller"].get("pil"):
        profiles = json.loads(graph.node_figures.get(contract.NODE_NAMES["controller"], {}).get("pil", "{}"))
        summary["pil"] = {"part": parameters["controller"].get("pil_part", DEFAULT_PART),
                          "realization": parameters["controller"].get("pil_realization", "designed"),
                          "laws": profiles, "overruns": sum(law.get("overruns", 0) for law in profiles.values())}
    return summary


def pil_rows(pil: dict) -> list:
    """The summary's rows of the laws on the target: a row a law (its step's instructions and cycles,
    min/median/max, the worst step's time and share of the period, the stack), its fault if any,
    and the overruns."""
    clock = PARTS[pil["part"]].clock
    rows = [("on the target", f"{pil['part']} at {clock / 1e6:g} MHz ({pil['realization']}), emulated")]
    for name, law in pil["laws"].items():
        if law.get("steps"):
            rows.append((f"  {name}", f"{law['steps']} steps; instructions {'/'.join(map(str, law['instructions']))}, "
                                      f"cycles {'/'.join(map(str, law['cycles']))} (min/median/max); worst "
                                      f"{law['worst_step_time'] * 1e6:.2f} us, {100 * law['worst_share_of_period']:.2f} % "
                                      f"of its period; stack {law['stack_bytes']} bytes"))
        if law.get("fault"):
            rows.append((f"  {name} fault", law["fault"]))
    rows.append(("  overruns", str(pil["overruns"])))
    return rows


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


def parameter_command(domain_id, node: str, name: str, value) -> int:
    """Set one parameter of a running node. A refusal is ``NODE: the node's reason``, the very
    line the same value gives at start-up (``wire-sim: wire_controller: reference.amplitude: ...``)."""
    from .parameters_client import set_parameter
    domain = running_graph_domain(domain_id)
    reason = set_parameter(domain, node, name, value)
    if reason is not None:
        raise ConfigError(f"{node}: {reason}")
    print(f"{node}: {name} = {value!r}")
    return 0


def trace_csv(trace) -> str:
    """One CSV row per tick, every float with 17 significant digits (exact round trip)."""
    import io
    import numpy as np
    names = [spec.name for spec in fields(trace)]
    text = io.StringIO()
    np.savetxt(text, np.column_stack([getattr(trace, name) for name in names]), delimiter=",",
               header=",".join(names), comments="", fmt="%.17g")
    return text.getvalue()


def format_summary(summary: dict) -> str:
    def number(value, unit, digits=4):
        return "n/a" if value is None else f"{value:.{digits}g} {unit}".strip()
    speed = summary["sim_seconds_per_wall_second"]
    simulated = f"{summary['ticks'] * TICK:g} s simulated"
    if not summary["duration"]:
        simulated += " (until stopped)"
    elif summary["interrupted"] or summary["timed_out"]:
        simulated += f" of {summary['duration']:g}"
    header = f"wire-sim run: law {summary['law']}, {summary['reference']} at {summary['frequency']:g} Hz"
    for change in summary.get("reference_changes", []):
        moment = "n/a" if change["time"] is None else f"{change['time']:.4g} s"
        changed = ", ".join(f"{name} {value}" for name, value in change["parameters"].items())
        header += f", then {changed} from {moment}"
    rows = [("overshoot", number(summary["overshoot_percent"], "%")),
            ("settling time (2 %)", number(summary["settling_time"], "s")),
            ("steady-state error", number(summary["steady_state_error"], "rad")),
            ("RMS tracking error", number(summary["rms_error"], "rad"))]
    if "metrics_until" in summary:
        rows.append(("metrics", f"of the first {summary['metrics_until']:g} s, before the reference changed"))
    rows.append(("ticks", str(summary["ticks"])))
    rows.append(("speed", f"{number(speed, 'x real time', 3)} ({summary['ticks'] / summary['wall_seconds']:.0f} ticks/s)"
                 if speed else "n/a"))
    if summary["schedule_misses"]:
        rows.append(("schedule misses", f"{summary['schedule_misses']} (a take found no message: see the logs)"))
    if "real_time_factor" in summary:
        lag = summary["worst_lag"]
        rows.append(("pace", f"{summary['late_ticks']} ticks more than one tick late, worst lag "
                     + ("n/a" if lag is None else f"{1e3 * lag:.2f} ms") + f" (asked {summary['real_time_factor']:g}x)"))
    if summary["publish_waits"]:
        rows.append(("held back", f"{summary['publish_waits']} publishes blocked {summary['publish_wait_seconds']:.3g} s "
                     "in all: a reader did not keep up (its history was full)"))
    for name, topics in summary["outside_subscribers"].items():
        rows.append(("outside subscriber", f"{name} on {len(topics)} lockstep topic{'s' * (len(topics) > 1)}"))
    if "sil" in summary:
        sil = summary["sil"]
        rows.append(("generated C", f"{', '.join(sil['laws'])} ({sil['precision']}, {sil['realization']})"))
    if "pil" in summary:
        rows += pil_rows(summary["pil"])
    for name, law in summary["laws"].items():
        compute = law["compute_time_mean"]
        rows.append((f"law {name}", f"{100 * law['tick_share']:5.1f} % of ticks"
                     + (f", {1e6 * compute:.1f} us per update" if compute is not None else "")))
    if summary["safe_state_samples"]:
        rows.append(("WATCHDOG", f"{summary['safe_state_samples']} samples answered with PWM 0: "
                     "the controller was silent (see the bridge's log)"))
    for key in ("trace", "rrd"):
        if key in summary:
            rows.append((key, summary[key]))
    if "bag" in summary:
        rows.append(("bag", f"{summary['bag']} ({summary['recorded_messages']} messages, "
                     f"{summary['lost_messages']} lost)"))
    rows.append(("node logs", summary["logs"]))
    width = max(20, *(len(name) for name, _ in rows))
    return "\n".join([f"{header}, {simulated}", *(f"  {name:<{width}} {value}" for name, value in rows)])


INTERRUPTED = threading.Event()   # a SIGINT or SIGTERM came: the command is on its way out


def interrupt(signum, _frame):
    """SIGINT and SIGTERM: KeyboardInterrupt (SIGTERM stops the nodes as Ctrl-C does), noted."""
    INTERRUPTED.set()
    raise KeyboardInterrupt


def interrupt_in_a_callback(unraisable):
    """sys.unraisablehook: a Ctrl-C that lands inside a C callback (numba's kernel cache, a ctypes
    call) cannot be raised there; it is delivered again, to be raised where Python can, so that the
    command ends as interrupted in one line. Once interrupted, the error of a finalizer (``__del__``
    of an object the interrupt left half-built, as llvmlite's are) is the interrupt's echo and is
    not reported. Anything else is reported as Python does."""
    if not issubclass(unraisable.exc_type, KeyboardInterrupt):
        if INTERRUPTED.is_set():
            return None
        return sys.__unraisablehook__(unraisable)
    # from another thread 10 ms on: handled in this one once the hook and the callback returned
    threading.Timer(0.01, os.kill, (os.getpid(), signal.SIGINT)).start()


class ClosedPipeGuard:
    """sys.stdout or sys.stderr that survives its reader going away (``wire-sim run | head -2``):
    the first write into a closed pipe points the stream at /dev/null and the command goes on (a
    run still closes its bag and writes its files)."""

    def __init__(self, stream):
        self.stream = stream

    def _closed(self):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self.stream.fileno())   # the interpreter's own flush at exit goes there too
        os.close(devnull)

    def write(self, text):
        try:
            return self.stream.write(text)
        except BrokenPipeError:
            self._closed()
            return len(text)

    def flush(self):
        try:
            self.stream.flush()
        except BrokenPipeError:
            self._closed()

    def __getattr__(self, name):
        return getattr(self.stream, name)


def main(argv=None) -> int:
    if argv is None:
        sys.stdout, sys.stderr = ClosedPipeGuard(sys.stdout), ClosedPipeGuard(sys.stderr)
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, interrupt)  # SIGTERM stops the nodes like Ctrl-C does
    signal.signal(signal.SIGINT, interrupt)   # even when started with SIGINT ignored
    sys.unraisablehook = interrupt_in_a_callback
    try:
        code = args.func(args)
    except (ConfigError, GraphError, BagError) as error:
        print(f"wire-sim: {one_line(str(error))}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        writes = "; nothing written" if hasattr(args, "overwrite") else ""
        print("wire-sim: interrupted; nodes stopped" if args.command == "run"
              else f"wire-sim {args.command}: interrupted{writes}", file=sys.stderr)
        code = 130
    finally:
        discard_claims()
    if argv is None and args.command in ("switch", "param", "replay"):
        # The client (the replay) has closed its participant and written its files; skip the
        # interpreter's exit, where Fast DDS's atexit shutdown sleeps 2 x 100 ms (bench/param_latency.py).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
