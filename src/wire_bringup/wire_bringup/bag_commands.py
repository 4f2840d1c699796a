"""wire-sim bag info BAG, wire-sim replay BAG [--rate R] [--loop] [--topics ...] [--law LAW]."""

from dataclasses import fields
import json
from pathlib import Path
import sys

from wire_core.outputs import FIGURE_SUFFIXES
from wire_core.validation import ConfigError, argument, rate, within

from wire_recorder_node.bagfile import EVENT_TIMES, EVENT_TIMES_KEY, BagError, bag_file, bag_info, beside_bag, read_metadata
from .domains import own_domain_id
from .options import InputPath, add_overwrite, outputs

# The heavier modules (rclpy messages, the offline core, Rerun, matplotlib) are imported by the
# commands that use them, so that `wire-sim --help` and argument errors answer at once.

TICK = 200e-6  # s: the plant's tick when a run's parameters do not name one


def add_parser(commands, config_dir) -> None:
    bag = commands.add_parser("bag", help="inspect recorded bags")
    bag_commands = bag.add_subparsers(dest="bag_command", required=True)
    info = bag_commands.add_parser("info", help="topics, types, counts, duration, size")
    info.add_argument("bag", type=InputPath)
    info.add_argument("--json", action="store_true")
    info.set_defaults(func=info_command)
    rrd = commands.add_parser("rrd", help="convert a bag into a Rerun recording with the dashboard layout")
    rrd.add_argument("bag", type=InputPath)
    rrd.add_argument("-o", "--out", type=Path, help="output .rrd (default: BAG.rrd beside the bag)")
    add_overwrite(rrd)
    rrd.set_defaults(func=rrd_command)
    replay = commands.add_parser("replay", help="republish a bag with its timing, or re-run it through another law")
    replay.add_argument("bag", type=InputPath)
    replay.add_argument("--rate", type=argument(rate), default=1.0, help="speed factor (default 1: original timing)")
    replay.add_argument("--loop", action="store_true", help="start again at the end (until Ctrl-C)")
    replay.add_argument("--topics", nargs="+", help="only these topics")
    replay.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID to publish on")
    replay.add_argument("--wait-for-subscribers", type=argument(within, low=0.0, high=3600.0), default=0.0,
                        metavar="SECONDS", help="wait up to SECONDS for a subscriber on every topic before the "
                                                "first message (default 0: start at once, as ros2 bag play does)")
    replay.add_argument("--law", help="instead: re-run the recorded run offline through LAW (<the run's "
                                      "controllers_dir>/LAW.yaml) on its recorded reference, plant and plant "
                                      "changes, and compare")
    replay.add_argument("--out", type=Path, help="comparison plot (default BAG-replay-LAW.png beside the bag)")
    replay.add_argument("--json", action="store_true")
    add_overwrite(replay)
    replay.set_defaults(func=lambda args: replay_command(args, config_dir()))


def info_command(args) -> int:
    info = bag_info(args.bag)
    if args.json:
        print(json.dumps({**info, "topics": [vars(topic) for topic in info["topics"]]}))
        return 0
    files = f" (and {len(info['files']) - 1} more files)" if len(info["files"]) > 1 else ""
    print(f"bag      {info['file']}{files}\nsize     {info['size_bytes'] / 1e6:.3f} MB\n"
          f"start    {info['start_ns'] * 1e-9:.6f} s (simulated)\nduration {info['duration_ns'] * 1e-9:.6f} s\n"
          f"messages {info['message_count']}")
    for topic in info["topics"]:
        print(f"  {topic.topic:<30} {topic.type:<40} {topic.count:>8}")
    if len(info["files"]) > 1:
        print(f"files    {len(info['files'])}\n  {'file':<30} {'size':>13} {'start':>14} {'duration':>14} {'messages':>9}")
        for entry in info["per_file"]:
            print(f"  {Path(entry['path']).name:<30} {entry['size_bytes'] / 1e6:>10.3f} MB "
                  f"{entry['start_ns'] * 1e-9:>12.6f} s {entry['duration_ns'] * 1e-9:>12.6f} s {entry['message_count']:>9}")
    return 0


def replay_command(args, config: Path) -> int:
    from .replay import replay_bag
    if args.law:
        return rerun_with_law(args, config)
    for option in ("json", "out"):
        if getattr(args, option):
            raise ConfigError(f"--{option}: the comparison of replay --law LAW; a replay on DDS has none")
    info = bag_info(args.bag)
    available = {topic.topic: topic.type for topic in info["topics"]}
    topics = args.topics or list(available)
    missing = [topic for topic in topics if topic not in available]
    if missing:
        raise BagError(f"{info['file']}: no topic {missing[0]} (has {', '.join(available)})")
    domain_id = own_domain_id(args.domain_id, "replay")
    print(f"replaying {args.bag} on ROS_DOMAIN_ID {domain_id}", file=sys.stderr, flush=True)
    pace = replay_bag(args.bag, {topic: available[topic] for topic in topics}, domain_id, args.rate, args.loop,
                      progress=sum(topic.count for topic in info["topics"] if topic.topic in topics),
                      wait_for_subscribers=args.wait_for_subscribers)
    print(f"replayed {pace.messages} messages from {args.bag}: {pace.recorded:.3f} s of recording in {pace.wall:.3f} s")
    if not pace.kept(args.rate):
        print(f"wire-sim replay: --rate {args.rate:g} not held: this machine published at rate {pace.held():.3g} "
              f"({pace.recorded:.3f} s recorded in {pace.wall:.3f} s)", file=sys.stderr)
    return 0


def rrd_command(args) -> int:
    """The bag's ticks through the same Dashboard as a live run, saved to an .rrd file: read in one
    pass a batch at a time (``recorded.RunReader``), each batch sent as it is read."""
    from .dashboard import Dashboard, Ticks, open_stream
    from .recorded import COMMANDS, PWM, STATES, STATUS, HeldCommands, RunReader
    radius = 5e-3   # m: the load pulley's, as the live dashboard shows the load
    files = outputs(args)
    out = files.file("--out", args.out or beside_bag(args.bag, ".rrd"))
    reader = RunReader(args.bag, [STATES, COMMANDS, PWM, STATUS], progress="rrd")
    held, ticks = HeldCommands(), 0
    with files:
        stream, _ = open_stream(save=files.temporary(out))
        dashboard = Dashboard(stream)
        for batch in reader.batches():
            reference, command, law = held.at_states(batch)
            duty, sign = batch.pwm_at_states()
            joints, names = batch.joints, reader.laws
            dashboard.send(Ticks(batch.state_stamps * 1e-9, reference, joints[:, 1], joints[:, 0], joints[:, 1] * radius,
                                 joints[:, 5] / radius, command, duty, sign.astype(float),
                                 [names[k] if k >= 0 else "" for k in law.tolist()]))
            dashboard.compute_time(*batch.compute)
            ticks += len(batch.state_stamps)
        if not ticks:
            raise BagError(f"{reader.file}: no /wire/joint_states messages")
        stream.flush()
    print(f"wrote {out} ({ticks} ticks)")
    return 0


def law_file(parameters: dict, law: str, config: Path) -> Path:
    """``<controllers_dir>/<law>.yaml`` of the run (the graph's controllers_dir; the config folder's
    for a run that did not name one)."""
    directory = Path(parameters.get("controller", {}).get("controllers_dir") or config / "controllers")
    path = (directory / f"{law}.yaml").absolute()
    if not path.is_file():
        raise ConfigError(f"--law: no coefficient file {path} (the recorded run's controllers_dir)")
    return path


def recorded_dsp(bridge: dict):
    """The DSP's configuration (wire_core DspConfig) of a run's recorded bridge parameters (its
    converters, sensor noise and faults; the other node parameters ignored)."""
    from wire_core.dsp import DspConfig
    from wire_graph.parameters import config_with
    dsp_fields = {spec.name for spec in fields(DspConfig)}
    return config_with(DspConfig(), {name: value for name, value in bridge.items()
                                     if name.partition(".")[0] in dsp_fields})


class RecordedConditions:
    """What the recorded run ran on: the plant's parameters and faults and the DSP's configuration at
    start-up (``params``, ``faults``, ``dsp``), then, as the run's parameter events are read in
    order (``apply``), the plant's run-time changes {tick: (parameters, faults)} (``changes``) and
    as [(time, name, value)] (``applied``), whether a wave without plateaus (reference.WAVES: a
    sine or a triangle) was in use (``sine``) and the
    last reference frequency (``frequency``). Refuses (BagError) what a re-run cannot reproduce: the
    DSP bridge's run-time changes, or plant changes in a bag that did not log them at their ticks."""

    def __init__(self, file: Path, description: dict, parameters: dict, tick: float):
        from wire_core.faults import PlantFaults
        from wire_core.plant import PlantParameters
        from wire_graph.parameters import config_with
        self.file, self.description, self.tick_ns = file, description, round(tick * 1e9)
        plant_values, fault_values = self._split(parameters.get("plant", {}))
        self.params = config_with(PlantParameters.identified(), plant_values)
        self.faults = config_with(PlantFaults(), fault_values, "faults.")
        self.dsp = recorded_dsp(parameters.get("bridge", {}))
        from wire_core.reference import WAVES
        reference = json.loads(description["reference"])
        self.sine, self.frequency = reference["shape"] in WAVES, reference["frequency"]
        self.changes, self.applied = {}, []

    @staticmethod
    def _split(values: dict) -> tuple[dict, dict]:
        from wire_core.plant import RANGES
        return ({name: value for name, value in values.items() if name in RANGES},
                {name.removeprefix("faults."): value for name, value in values.items() if name.startswith("faults.")})

    def apply(self, log_time: int, node: str, values: dict) -> None:
        """One parameter event (log time ns, node name, {parameter: value}) of the run, in order."""
        from wire_core.reference import WAVES
        from wire_graph.contract import NODE_NAMES
        from wire_graph.parameters import config_with
        when = f"at {log_time * 1e-9:.4f} s"
        if node == NODE_NAMES["bridge"]:
            raise BagError(f"{self.file}: {node} changed {', '.join(values)} {when}: the offline re-run cannot "
                           "reproduce a DSP change made during the run")
        if node == NODE_NAMES["controller"]:   # in the recorded reference and law of every sample
            self.sine = self.sine or values.get("reference.shape") in WAVES
            self.frequency = values.get("reference.frequency", self.frequency)
        if node != NODE_NAMES["plant"]:
            return
        plant_values, fault_values = self._split(values)
        unknown = sorted(set(values) - set(plant_values) - {f"faults.{name}" for name in fault_values})
        if unknown:
            raise BagError(f"{self.file}: {node} changed {', '.join(unknown)} {when}: the offline re-run cannot "
                           "reproduce it")
        if self.description.get(EVENT_TIMES_KEY) != EVENT_TIMES:
            raise BagError(f"{self.file}: {node} changed {', '.join(values)} {when}, in a bag recorded before "
                           "changes were logged at their ticks: the re-run cannot place it")
        self.params = config_with(self.params, plant_values)
        self.faults = config_with(self.faults, fault_values, "faults.")
        self.changes[log_time // self.tick_ns] = (self.params, self.faults)
        self.applied += [(log_time * 1e-9, name, value) for name, value in values.items()]


def rerun_with_law(args, config: Path) -> int:
    """The recorded reference through another law, offline on the recorded plant with its run-time
    changes at their ticks; metrics of both and a plot. One pass over the bag, a batch at a time:
    each batch's events, then its ticks re-run (``recorded_run.Rerun``), both runs' metrics
    (``TrackingMetrics``) and plot lines (``Envelope``) taken as they go, so memory does not grow
    with the run."""
    from wire_core.laws import load_law_file
    from wire_core.metrics import TrackingMetrics
    from wire_core.recorded_run import Rerun
    from .recorded import COMMANDS, EVENTS, PWM, STATES, HeldCommands, LawSwitches, RunReader
    file = bag_file(args.bag)
    description = read_metadata(file)
    if "reference" not in description:
        raise BagError(f"{file}: no run description (not recorded by wire-sim run)")
    parameters = json.loads(description["parameters"])
    path = law_file(parameters, args.law, config)
    files = outputs(args)
    out = files.file("--out", args.out or beside_bag(args.bag, f"-replay-{args.law}.png"), FIGURE_SUFFIXES)
    law = load_law_file(path)
    tick = float(parameters.get("plant", {}).get("tick", TICK))
    conditions = RecordedConditions(file, description, parameters, tick)
    ticks = sum(topic.count for topic in bag_info(args.bag)["topics"] if topic.topic == STATES)
    rerun = Rerun(law, tick, conditions.params, conditions.faults, conditions.dsp, conditions.changes)
    metrics = [TrackingMetrics(conditions.sine, conditions.frequency) for _ in range(2)]
    lines = {name: Envelope(ticks) for name in ("reference", "recorded", "rerun", "recorded command", "rerun command")}
    reader, held, switches, count = RunReader(args.bag, [STATES, COMMANDS, PWM, EVENTS], "replay --law"), \
        HeldCommands(), LawSwitches(), 0
    for batch in reader.batches():
        for event in batch.events:
            conditions.apply(*event)
        reference, command, laws = held.at_states(batch)
        time, output = batch.state_stamps * 1e-9, batch.joints[:, 1]
        again = rerun.advance(reference)
        for run_metrics, run_output in zip(metrics, (output, again.load_angle)):
            run_metrics.wave(conditions.sine, conditions.frequency)
            run_metrics.add(time, reference, run_output, reference)
        for name, values in (("reference", reference), ("recorded", output), ("rerun", again.load_angle),
                             ("recorded command", command), ("rerun command", again.command)):
            lines[name].add(time, values)
        switches.add(time, laws, reader.laws)
        count += len(time)
    if not count:
        raise BagError(f"{reader.file}: no /wire/joint_states messages")
    label = "->".join(name for _, name in switches.found)
    results = {f"{label} (recorded)": metrics[0].result(), f"{args.law} (re-run)": metrics[1].result()}
    with files:
        files.write(out, overlay_plot(lines, label, args.law, switches.found, conditions.applied), dpi=90)
    if args.json:
        print(json.dumps({"metrics": results, "recorded_laws": [{"time": t, "law": name} for t, name in switches.found],
                          "plant_changes": [{"time": t, "name": name, "value": value}
                                            for t, name, value in conditions.applied],
                          "law_file": str(path), "plot": str(out)}))
        return 0
    def number(value, unit):
        return "n/a" if value is None else f"{value:.4g} {unit}"
    width = max(map(len, results))
    for name, run_metrics in results.items():
        print(f"{name:<{width}}  RMS error {number(run_metrics['rms_error'], 'rad')}, steady-state error "
              f"{number(run_metrics['steady_state_error'], 'rad')}, overshoot "
              f"{number(run_metrics['overshoot_percent'], '%')}")
    print("recorded laws  " + ", ".join(f"{name} from {t:.4g} s" for t, name in switches.found))
    for t, name, value in conditions.applied:
        print(f"plant change   {name} = {value!r} from {t:.4f} s (applied in the re-run)")
    print(f"law file       {path}\nplot           {out}")
    return 0


PLOT_POINTS = 20_000   # points a line of the overlay plot draws at most (the figure is 810 pixels wide)


class Envelope:
    """A line of the overlay plot, given a block at a time, of ``total`` samples in all: the
    samples as they are up to PLOT_POINTS, else each of PLOT_POINTS / 2 buckets' first time with its
    minimum and its maximum (every peak stays; memory and drawing time do not grow with the run)."""

    def __init__(self, total: int):
        import numpy as np
        self.size = 1 if total <= PLOT_POINTS else -(-total // (PLOT_POINTS // 2))   # samples a bucket
        buckets = -(-max(total, 1) // self.size)
        self.time, self.low, self.high = np.zeros(buckets), np.full(buckets, np.inf), np.full(buckets, -np.inf)
        self.count = 0

    def add(self, time, values) -> None:
        import numpy as np
        if not len(values):
            return
        bucket = (self.count + np.arange(len(values))) // self.size
        starts = np.flatnonzero(np.diff(bucket, prepend=-1))
        which = bucket[starts]
        first = (self.count + starts) % self.size == 0
        self.time[which[first]] = np.asarray(time)[starts[first]]
        self.low[which] = np.minimum(self.low[which], np.minimum.reduceat(values, starts))
        self.high[which] = np.maximum(self.high[which], np.maximum.reduceat(values, starts))
        self.count += len(values)

    def line(self):
        """(time, values) to draw."""
        import numpy as np
        buckets = -(-self.count // self.size)
        if self.size == 1:
            return self.time[:buckets], self.low[:buckets]
        return (np.repeat(self.time[:buckets], 2),
                np.column_stack([self.low[:buckets], self.high[:buckets]]).ravel())


def overlay_plot(lines: dict, recorded_label: str, law: str, switches: list, changes: list):
    """The figure of the output angle and the command of both runs (``lines``: their Envelopes);
    the recorded run's law switches as dashed lines (named), its plant changes as dotted ones."""
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (response, command) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    response.plot(*lines["reference"].line(), color="0.6", lw=1, label="reference (recorded)")
    response.plot(*lines["recorded"].line(), lw=1, label=f"{recorded_label} (recorded)")
    response.plot(*lines["rerun"].line(), lw=1, ls="--", label=f"{law} (re-run)")
    response.set_ylabel("output angle (rad)")
    recorded_time, recorded_command = lines["recorded command"].line()
    command.plot(recorded_time, np.clip(recorded_command, -1, 1), lw=0.6, label=f"{recorded_label} (recorded)")
    rerun_time, rerun_command = lines["rerun command"].line()
    command.plot(rerun_time, np.clip(rerun_command, -1, 1), lw=0.6, ls="--", label=f"{law} (re-run)")
    command.set_ylabel("command u")
    command.set_xlabel("time (s)")
    marks = response.get_xaxis_transform()
    for index, (t, name) in enumerate(switches):
        for axes in (response, command):
            if index:
                axes.axvline(t, color="k", ls="--", lw=0.8)
        response.text(t, 1.01, f" {name}", transform=marks, fontsize=8, va="bottom")
    for t, name, value in changes:
        for axes in (response, command):
            axes.axvline(t, color="tab:red", ls=":", lw=1)
        response.text(t, 0.02, f" {name} = {value:g}", transform=marks, fontsize=7, color="tab:red", rotation=90,
                      va="bottom")
    response.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig
