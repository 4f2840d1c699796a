"""wire_controller node: hosts the control laws and runs the active one on each DSP sample.

Loads every coefficient file ``<controllers_dir>/*.yaml`` (a law is named by its file's stem; a
relative controllers_dir is inside the project's config folder, ``wire_graph.parameters.config_path``),
subscribes to the DSP's measurement (dsp/measured_joint_states), evaluates the reference at the
sample instant and publishes the saturated command (controller/command) stamped with the same
instant. Parameter ``law`` switches laws at run time (on the next sample, bumpless);
``reload`` re-reads one file; ``reference.*`` change the reference. A bad value is refused
(SetParametersResult.successful = false, with the reason) and the running law stays.
``sil`` names laws that run as their generated C (software in the loop, ``wire_core.codegen.sil``),
in ``sil_precision`` and ``sil_realization``, compiled at start-up; ``pil`` names laws whose float C,
built for the part ``pil_part`` in ``pil_realization``, runs on an emulated Cortex-M4F (processor in
the loop, ``wire_core.codegen.pil``): their step profiles go out with the diagnostics.
"""

import json
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, ControllerStatus

from wire_core.controller import Controller, parse_schedule
from wire_core.laws import Measurement, load_law_file
from wire_core.node_ticks import DONE, FOREIGN, LAST_SAMPLE, controller_tick
from wire_core.codegen.target import DEFAULT_PART, part
from wire_core.reference import Reference
from wire_core.simulation import JOINT_NAMES
from wire_core.validation import PRECISIONS, REALIZATIONS, ConfigError, non_negative, one_of
from wire_graph import contract, diagnostics, wire_format
from wire_graph.parameters import OneLineRefusals, config_path, config_with, declare_config
from wire_graph.runtime import LockstepNode, run

STATUS = "controller/status"
DSP_BUDGET = 200e-6  # s: the paper's sample time, the compute budget of one update
FIRST_REPORT = 0.01  # s of simulated time after a switch to the first status naming the new law


class WireControllerNode(OneLineRefusals, LockstepNode):
    ROLE = "controller"
    NODE_NAME = contract.NODE_NAMES[ROLE]
    RUN_TIME = ("law", "reload", "reference.")

    def __init__(self):
        super().__init__(self.NODE_NAME)
        law_name = self.declare_parameter("law", "pd").value
        self.directory = config_path(self.declare_parameter("controllers_dir", "controllers").value)
        self.declare_parameter("reload", "")
        schedule = parse_schedule(self.declare_parameter("switch_schedule", "").value)
        bumpless = self.declare_number("bumpless_time_constant", 0.02, non_negative)
        reference = declare_config(self, Reference(), "reference.")
        self.sil = [name for name in self.declare_parameter("sil", "").value.split(",") if name]
        self.sil_code = (one_of("sil_precision", self.declare_parameter("sil_precision", "double").value, PRECISIONS),
                         one_of("sil_realization", self.declare_parameter("sil_realization", "designed").value,
                                REALIZATIONS))
        self.pil = [name for name in self.declare_parameter("pil", "").value.split(",") if name]
        self.pil_code = (one_of("pil_realization", self.declare_parameter("pil_realization", "designed").value,
                                REALIZATIONS), self.declare_parameter("pil_part", DEFAULT_PART).value)
        try:
            part(self.pil_code[1])
        except ConfigError as error:
            raise ConfigError(f"pil_part: {error}") from None
        both = sorted(set(self.sil) & set(self.pil))
        if both:
            raise ConfigError(f"pil: law {both[0]} is in sil too: a law runs as its C on this machine or on the "
                              "target, not both")
        laws, self.skipped = self.load_directory()
        for option, names in (("sil", self.sil), ("pil", self.pil)):
            for name in names:
                if name not in laws:
                    reason = self.skipped.get(name) or f"no coefficient file {self.directory / (name + '.yaml')}"
                    raise ConfigError(f"{option}: law {name}: {reason}")
                laws[name] = self.generated(name, laws[name])
        if law_name in self.skipped:
            raise ConfigError(f"law: {self.skipped[law_name]}")
        if law_name not in laws:
            raise ConfigError(f"law: no coefficient file {self.directory / (law_name + '.yaml')} "
                              f"(loaded: {', '.join(sorted(laws)) or 'none'})")
        for _, name in schedule:   # a scheduled law whose file was skipped: why, not "unknown law"
            if name in self.skipped:
                raise ConfigError(f"switch_schedule: law {name}: {self.skipped[name]}")
        self.controller = Controller(laws, reference, active=law_name, schedule=schedule,
                                     bumpless_time_constant=bumpless)
        qos = contract.LOCKSTEP_QOS
        self.command_publisher = self.create_publisher(ActuatorCommand, contract.COMMAND, qos)
        self.status_publisher = self.create_publisher(ControllerStatus, STATUS, 10)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, diagnostics.TOPIC, 10)
        self.measurement_subscription = None
        self.period_stats = {"saturated": 0, "compute_sum": 0.0, "compute_max": 0.0, "count": 0}
        self.saturated_samples = 0
        self.per_law = {}  # law -> [samples, compute time sum, compute time max], since start
        self.next_report = 0.0
        measurement = wire_format.joint_state_codec(JOINT_NAMES, contract.MEASUREMENT_SHAPE).fixed()
        self.measurement_shape = (measurement.template, measurement.constant, measurement.at, measurement.unpadded)
        self.commands = {}   # law -> (its command's buffer, value offsets): the law's name is a constant
        self.scratch = np.zeros(8, np.uint8)
        self.add_on_set_parameters_callback(self.on_parameters)

    def load_directory(self) -> tuple[dict, dict]:
        """({law: law} of every valid coefficient file of the directory, {law: reason} of the
        invalid ones, each logged in one line and skipped)."""
        laws, skipped = {}, {}
        for path in sorted(self.directory.glob("*.yaml")):
            try:
                laws[path.stem] = load_law_file(path)
            except ConfigError as error:
                skipped[path.stem] = str(error)
                self.get_logger().warning(f"skipped {error}")
        return laws, skipped

    def generated(self, name: str, law):
        """The law as its generated C when ``sil`` names it, on the target when ``pil`` does
        (ConfigError ``sil: law NAME: ...``, ``pil: law NAME: ...``)."""
        option = "sil" if name in self.sil else "pil" if name in self.pil else None
        if option is None:
            return law
        from wire_core.codegen.pil import TargetLaw   # the C compiler and the emulated core: only
        from wire_core.codegen.sil import GeneratedLaw   # a run with --sil or --pil loads them
        try:
            return GeneratedLaw(law, *self.sil_code) if option == "sil" else TargetLaw(law, *self.pil_code)
        except ConfigError as error:
            raise ConfigError(f"{option}: law {name}: {str(error).removeprefix(f'law {law.name}: ')}") from None

    def pil_figures(self) -> dict:
        """{"pil": JSON of {law: its step profile (``StepProfile.as_dict``) and "fault": why it
        failed, or null}} of the laws on the target; {} without any."""
        if not self.pil:
            return {}
        from wire_core.codegen.pil import TargetLaw
        profiles = {}
        for name, law in self.controller.laws.items():
            if isinstance(law, TargetLaw):
                profile = law.profile()
                profiles[name] = {**(profile.as_dict() if profile else {"steps": 0}),
                                  "fault": self.controller.failed.get(name)}
        return {"pil": json.dumps(profiles)} if profiles else {}

    def on_parameters(self, parameters) -> SetParametersResult:
        """Validate the whole change first; apply it only if every part is good."""
        refusal = self.fixed_refusal(parameters)
        if refusal:
            return refusal
        changes = {p.name: p.value for p in parameters}
        try:
            reloaded = None
            if changes.get("reload"):
                name = changes["reload"]
                reloaded = (name, self.generated(name, load_law_file(self.directory / f"{name}.yaml", reload_code=True)))
            if "law" in changes:
                name = changes["law"]
                if name not in self.controller.laws and not (reloaded and reloaded[0] == name):
                    if name in self.skipped:   # its file (or its plug-in) failed at start-up: say why
                        raise ConfigError(f"law: {self.skipped[name]}")
                    raise ConfigError(f"law: unknown law {name!r} (loaded: {', '.join(sorted(self.controller.laws))})")
                if not (reloaded and reloaded[0] == name):
                    self.controller.refuse_failed(name)
            reference_changes = {k.removeprefix("reference."): v for k, v in changes.items()
                                 if k.startswith("reference.")}
            reference = config_with(self.controller.reference, reference_changes, "reference.")
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if reloaded:
            self.controller.replace(reloaded[1], reloaded[0])
        if "law" in changes:
            self.controller.request(changes["law"])
        self.controller.reference = reference
        if changes:
            self.get_logger().info(f"parameters changed: {changes}")
        return SetParametersResult(successful=True)

    def required_peers(self):
        return [(self.command_publisher, 1 + self.observers)]

    def start(self):
        self.measurement_subscription = self.create_subscription(
            JointState, contract.MEASURED_JOINT_STATES, self.on_measurement, contract.LOCKSTEP_QOS, raw=True)

    def command_buffer(self, law: str) -> tuple:
        """(buffer, offsets) of controller/command messages of ``law``, made once per law."""
        entry = self.commands.get(law)
        if entry is None:
            message = wire_format.command_codec(law).fixed()
            entry = self.commands[law] = (message.buffer(), message.at)
        return entry

    def on_measurement(self, data: bytes):
        """A sample: a steady one of a LawForm law in one compiled call (``node_ticks``), any other (a
        switch, the first sample, SIL, a plug-in law in Python, another message shape) through
        ``Controller.sample``."""
        controller = self.controller
        steady = controller.steady()
        if steady is not None:
            buffer, offsets = self.command_buffer(controller.active)
            started = time.perf_counter()
            status = controller_tick(data, *self.measurement_shape, controller.io, controller.counts, *steady,
                                     buffer, offsets, self.scratch)
            if status == DONE:
                compute_time = time.perf_counter() - started
                self.send(self.command_publisher, buffer.tobytes())
                self.account(int(controller.counts[LAST_SAMPLE]), controller.active, bool(buffer[offsets[5]]),
                             compute_time)
                return
            if status == FOREIGN:
                now_ns = wire_format.decode_joint_state(data, JOINT_NAMES, contract.MEASUREMENT_SHAPE)[0]
                self.refuse_foreign("dsp/measured_joint_states", now_ns,
                                    f"after this run's sample at {controller.counts[LAST_SAMPLE] * 1e-9:.4f} s")
                return
        now_ns, positions, _, _ = wire_format.decode_joint_state(data, JOINT_NAMES, contract.MEASUREMENT_SHAPE)
        if now_ns <= controller.counts[LAST_SAMPLE]:
            self.refuse_foreign("dsp/measured_joint_states", now_ns,
                                f"after this run's sample at {controller.counts[LAST_SAMPLE] * 1e-9:.4f} s")
            return
        controller.counts[LAST_SAMPLE] = now_ns
        now = now_ns * 1e-9
        if self.controller.samples == 0 and now > 0.0:
            # joining a running loop: only after a fault, whose safe state holds the command at zero
            self.get_logger().info(f"joining the running loop at t = {now:.4f} s from command 0 (bumpless)")
            self.controller.resume(0.0)
        output = self.controller.sample(now, Measurement(positions[0], positions[1]))
        if output.failure:
            self.get_logger().error(output.failure)
        self.send(self.command_publisher, wire_format.encode_command(
            now_ns, output.command, output.reference, output.law, output.sample_period, output.saturated))
        self.account(now_ns, output.law, output.saturated, output.compute_time)

    def account(self, now_ns: int, law_name: str, saturated: bool, compute_time: float) -> None:
        """A sample answered by ``law_name``: the period's and the law's figures; a report when due."""
        now = now_ns * 1e-9
        stats = self.period_stats
        stats["count"] += 1
        stats["saturated"] += saturated
        stats["compute_sum"] += compute_time
        stats["compute_max"] = max(stats["compute_max"], compute_time)
        switched_in = law_name not in self.per_law and self.per_law
        law = self.per_law.setdefault(law_name, [0, 0.0, 0.0])
        law[0] += 1
        law[1] += compute_time
        law[2] = max(law[2], compute_time)
        if switched_in:   # a law switched in is reported soon, not up to a period later (or never)
            self.next_report = min(self.next_report, now + FIRST_REPORT)
        if now >= self.next_report:
            self.report(contract.stamp(now_ns))
            self.next_report = now + diagnostics.PERIOD

    def report(self, stamp):
        """controller/status and /diagnostics for the period that just ended."""
        stats = self.period_stats
        self.saturated_samples += stats["saturated"]
        mean = stats["compute_sum"] / max(stats["count"], 1)
        status = ControllerStatus(law=self.controller.active, samples=self.controller.samples,
                                  saturated_samples=self.saturated_samples, compute_time_mean=mean,
                                  compute_time_max=stats["compute_max"], laws=list(self.per_law),
                                  law_samples=[v[0] for v in self.per_law.values()],
                                  law_compute_time_mean=[v[1] / v[0] for v in self.per_law.values()],
                                  law_compute_time_max=[v[2] for v in self.per_law.values()])
        status.header.stamp = stamp
        self.status_publisher.publish(status)
        over_budget = stats["compute_max"] > DSP_BUDGET
        level = diagnostics.WARN if over_budget else diagnostics.OK
        message = "law update over the 200 us DSP budget" if over_budget else f"running {self.controller.active}"
        self.diagnostics_publisher.publish(diagnostics.report(
            stamp, self.NODE_NAME, level, message,
            {"law": self.controller.active, "samples": self.controller.samples,
             "saturated_in_period": stats["saturated"], "compute_time_mean_s": mean,
             "compute_time_max_s": stats["compute_max"], "publish_waits": self.publish_waits,
             "publish_wait_s": self.publish_wait_time, **self.pil_figures()}))
        self.period_stats = {"saturated": 0, "compute_sum": 0.0, "compute_max": 0.0, "count": 0}


def main(argv=None):
    run(WireControllerNode, argv)
