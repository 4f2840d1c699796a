"""wire-sim bag info BAG, wire-sim replay BAG [--rate R] [--loop] [--topics ...] [--law LAW]."""

import json
from pathlib import Path
import sys

from wire_core.validation import ConfigError

from .bagfile import BagError, bag_info, bag_paths, read_messages, read_metadata
from .domains import own_domain_id

# The heavier modules (rclpy messages, the offline core, Rerun, matplotlib) are imported by the
# commands that use them, so that `wire-sim --help` and argument errors answer at once.


def add_parser(commands, config_dir) -> None:
    bag = commands.add_parser("bag", help="inspect recorded bags")
    bag_commands = bag.add_subparsers(dest="bag_command", required=True)
    info = bag_commands.add_parser("info", help="topics, types, counts, duration, size")
    info.add_argument("bag", type=Path)
    info.add_argument("--json", action="store_true")
    info.set_defaults(func=info_command)
    rrd = commands.add_parser("rrd", help="convert a bag into a Rerun recording with the dashboard layout")
    rrd.add_argument("bag", type=Path)
    rrd.add_argument("-o", "--out", type=Path, help="output .rrd (default: BAG/<name>.rrd)")
    rrd.set_defaults(func=rrd_command)
    replay = commands.add_parser("replay", help="republish a bag with its timing, or re-run it through another law")
    replay.add_argument("bag", type=Path)
    replay.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1: original timing)")
    replay.add_argument("--loop", action="store_true", help="start again at the end (until Ctrl-C)")
    replay.add_argument("--topics", nargs="+", help="only these topics")
    replay.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to publish on")
    replay.add_argument("--law", help="instead: re-run the recorded reference through LAW offline and compare")
    replay.add_argument("--out", type=Path, help="comparison plot (default BAG/replay-LAW.png)")
    replay.add_argument("--json", action="store_true")
    replay.set_defaults(func=lambda args: replay_command(args, config_dir()))


def info_command(args) -> int:
    info = bag_info(args.bag)
    if args.json:
        print(json.dumps({**info, "topics": [vars(topic) for topic in info["topics"]]}))
        return 0
    print(f"bag      {info['file']}\nsize     {info['size_bytes'] / 1e6:.3f} MB\n"
          f"start    {info['start_ns'] * 1e-9:.6f} s (simulated)\nduration {info['duration_ns'] * 1e-9:.6f} s\n"
          f"messages {info['message_count']}")
    for topic in info["topics"]:
        print(f"  {topic.topic:<30} {topic.type:<40} {topic.count:>8}")
    return 0


def replay_command(args, config: Path) -> int:
    from .replay import replay_bag
    if args.law:
        return rerun_with_law(args, config)
    if args.rate <= 0:
        raise ConfigError(f"--rate: must be > 0 (got {args.rate})")
    info = bag_info(args.bag)
    available = {topic.topic: topic.type for topic in info["topics"]}
    topics = args.topics or list(available)
    missing = [topic for topic in topics if topic not in available]
    if missing:
        raise BagError(f"{bag_paths(args.bag)[1]}: no topic {missing[0]} (has {', '.join(available)})")
    domain_id = own_domain_id(args.domain_id, "replay")
    print(f"replaying {bag_paths(args.bag)[1]} on ROS_DOMAIN_ID {domain_id}", file=sys.stderr, flush=True)
    count = replay_bag(args.bag, {topic: available[topic] for topic in topics}, domain_id, args.rate, args.loop)
    print(f"replayed {count} messages from {bag_paths(args.bag)[1]}")
    return 0


EXPECTED_TYPES = {"/wire/joint_states": "sensor_msgs/msg/JointState",
                  "/controller/command": "wire_interfaces/msg/ActuatorCommand",
                  "/dsp/pwm": "wire_interfaces/msg/PwmCommand",
                  "/controller/status": "wire_interfaces/msg/ControllerStatus"}


def read_run(bag, with_dsp: bool = False) -> dict:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from wire_interfaces.msg import ActuatorCommand, ControllerStatus, PwmCommand
    """A recorded run, decoded: states [(stamp, positions, velocities, efforts)] in tick order,
    commands {stamp: (reference, command, law)}, and with ``with_dsp`` also pwm {stamp: (duty, sign)}
    and compute [(time s, compute time s)] from controller/status."""
    run = {"states": [], "commands": {}, "pwm": {}, "compute": []}
    wanted = ["/wire/joint_states", "/controller/command"] + (["/dsp/pwm", "/controller/status"] if with_dsp else [])
    for topic, type_name, log_time, data in read_messages(bag, topics=wanted):
        if type_name != EXPECTED_TYPES[topic]:
            raise BagError(f"{bag_paths(bag)[1]}: {topic} has type {type_name or 'unknown'}, "
                           f"not {EXPECTED_TYPES[topic]}")
        if topic == "/wire/joint_states":
            message = deserialize_message(data, JointState)
            run["states"].append((log_time, tuple(message.position), tuple(message.velocity),
                                  tuple(message.effort)))
        elif topic == "/controller/command":
            message = deserialize_message(data, ActuatorCommand)
            run["commands"][log_time] = (message.reference, message.command, message.law)
        elif topic == "/dsp/pwm":
            message = deserialize_message(data, PwmCommand)
            run["pwm"][log_time] = (message.duty, message.sign)
        else:
            run["compute"].append((log_time * 1e-9, deserialize_message(data, ControllerStatus).compute_time_mean))
    if not run["states"]:
        raise BagError(f"{bag_paths(bag)[1]}: no /wire/joint_states messages")
    run["states"].sort()
    return run


def rrd_command(args) -> int:
    """The bag's ticks through the same Dashboard as a live run, saved to an .rrd file."""
    from .dashboard import Dashboard, open_stream, ticks_from_messages
    directory, _ = bag_paths(args.bag)
    out = args.out or directory / f"{directory.name}.rrd"
    run = read_run(args.bag, with_dsp=True)
    stream, _ = open_stream(save=out)
    dashboard = Dashboard(stream)
    dashboard.send(ticks_from_messages(run["states"], run["commands"], run["pwm"]))
    dashboard.compute_time(*zip(*run["compute"]) if run["compute"] else ((), ()))
    stream.flush()
    print(f"wrote {out} ({len(run['states'])} ticks)")
    return 0


def recorded_trace(bag) -> "Trace":
    """The recorded run as a Trace (true state per tick, reference and command held per sample)."""
    from wire_core.simulation import Trace
    run = read_run(bag)
    return Trace.from_messages(run["states"], run["commands"])


def rerun_with_law(args, config: Path) -> int:
    """The recorded reference through another law, offline on the recorded plant; metrics of both and a plot."""
    from wire_core.experiment import offline_run
    from wire_core.laws import load_law_file
    from wire_core.metrics import tracking_metrics
    from wire_core.plant import PlantParameters
    from wire_core.reference import Reference
    description = read_metadata(args.bag)
    if "reference" not in description:
        raise BagError(f"{bag_paths(args.bag)[1]}: no run description (not recorded by wire-sim run)")
    reference = Reference(**json.loads(description["reference"]))
    plant_parameters = json.loads(description["parameters"]).get("plant", {})
    params = PlantParameters.identified().replace(
        **{k: v for k, v in plant_parameters.items() if k in PlantParameters.__dataclass_fields__})
    path = config / "controllers" / f"{args.law}.yaml"
    if not path.is_file():
        raise ConfigError(f"--law: no coefficient file {path}")
    recorded = recorded_trace(args.bag)
    duration = len(recorded) * float(recorded.time[1] - recorded.time[0])
    rerun = offline_run(load_law_file(path), reference, duration, params=params)
    recorded_law = description.get("law", "recorded")
    results = {label: tracking_metrics(trace.time, trace.reference, trace.load_angle, reference)
               for label, trace in ((f"{recorded_law} (recorded)", recorded), (f"{args.law} (re-run)", rerun))}
    out = args.out or bag_paths(args.bag)[0] / f"replay-{args.law}.png"
    overlay_plot(recorded, rerun, recorded_law, args.law, out)
    if args.json:
        print(json.dumps({"metrics": results, "plot": str(out)}))
    else:
        for name, metrics in results.items():
            print(f"{name:<20} RMS error {metrics['rms_error']:.4g} rad, steady-state error "
                  f"{metrics['steady_state_error']:.4g} rad, overshoot {metrics['overshoot_percent'] or 0:.4g} %")
        print(f"plot {out}")
    return 0


def overlay_plot(recorded: "Trace", rerun: "Trace", recorded_law: str, law: str, path: Path) -> None:
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (response, command) = plt.subplots(2, 1, figsize=(9, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    response.plot(recorded.time, recorded.reference, color="0.6", lw=1, label="reference")
    response.plot(recorded.time, recorded.load_angle, lw=1, label=f"{recorded_law} (recorded)")
    response.plot(rerun.time, rerun.load_angle, lw=1, label=f"{law} (re-run)")
    response.set_ylabel("output angle (rad)")
    response.legend(fontsize=8)
    command.plot(recorded.time, np.clip(recorded.command, -1, 1), lw=0.6, label=recorded_law)
    command.plot(rerun.time, np.clip(rerun.command, -1, 1), lw=0.6, label=law)
    command.set_ylabel("command u")
    command.set_xlabel("time (s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
