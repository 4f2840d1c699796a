"""dsp_bridge node: the DSP's quantized I/O between the plant and the controller.

On a sample tick it converts the plant's true positions through the 14-bit ADC
(dsp/adc: raw codes; dsp/measured_joint_states: the same in SI units, the controller's
input), waits for the controller's answer, and writes it through the 12-bit DAC as
PWM duty + SIGN (dsp/pwm) taking effect after the conversion delay. Between samples
it holds the DAC.

Watchdog: when the controller's answer to a sample has not come within ``watchdog_timeout``
seconds of wall time, the bridge writes DAC zero for that very sample (PWM 0 from the
conversion delay on: well within 1 ms of simulated time), latches the fault, reports ERROR on
/diagnostics and keeps the plant's loop going in that safe state without asking the controller
again. ``~/clear_fault`` (std_srvs/Trigger) ends the fault, and the next sample goes to the
controller again: a restarted controller resumes from the command in effect, zero (bumpless);
if none answers, the watchdog trips again. (DDS keeps a killed process's endpoints matched until
their lease runs out, so the match count cannot tell a live controller from a dead one; it only
refuses a clear when no controller is matched at all.)
"""

import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from wire_interfaces.msg import ActuatorCommand, AdcSample, PwmCommand

from wire_core.dsp import Dsp, DspConfig
from wire_core.node_ticks import (DONE, HELD, NEXT_STATE, PENDING, SAMPLED, SAMPLES, bridge_command_tick,
                                  bridge_state_tick)
from wire_core.simulation import JOINT_NAMES
from wire_core.validation import ConfigError, positive
from wire_graph import contract, diagnostics, wire_format
from wire_graph.parameters import OneLineRefusals, config_with, declare_config
from wire_graph.runtime import LockstepNode, run


class DspBridgeNode(OneLineRefusals, LockstepNode):
    ROLE = "bridge"
    NODE_NAME = contract.NODE_NAMES[ROLE]
    RUN_TIME = ("faults.",)

    def __init__(self):
        super().__init__(self.NODE_NAME)
        config = declare_config(self, DspConfig())
        tick = self.declare_number("tick", 200e-6, positive)
        self.dsp = Dsp(config, tick)
        self.tick_ns = round(tick * 1e9)
        qos = contract.LOCKSTEP_QOS
        self.adc_publisher = self.create_publisher(AdcSample, contract.ADC, qos)
        self.measurement_publisher = self.create_publisher(JointState, contract.MEASURED_JOINT_STATES, qos)
        self.pwm_publisher = self.create_publisher(PwmCommand, contract.PWM, qos)
        self.command_subscription = self.create_subscription(ActuatorCommand, contract.COMMAND,
                                                             self.on_command, qos, raw=True)
        self.state_subscription = None
        self.pending_since = 0.0  # wall time (monotonic) the measurement of that sample went out
        self.watchdog_timeout = self.declare_number("watchdog_timeout", 3.0, positive)
        self.fault = None       # the latched fault's reason, or None
        self.periods = np.array([config.sample_period])   # the sample period of the last command
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, diagnostics.TOPIC, 10)
        self.ticks_per_report = max(1, round(diagnostics.PERIOD / tick))
        self.compiled_io(tick)
        self.create_service(Trigger, "~/clear_fault", self.on_clear_fault)
        self.add_on_set_parameters_callback(self.on_parameters)

    def compiled_io(self, tick: float) -> None:
        """The arguments of the compiled ticks (``node_ticks``): the input's shape, the DSP's channels,
        the output buffers (each message's constants in place)."""
        state = wire_format.joint_state_codec(JOINT_NAMES, contract.STATE_SHAPE).fixed()
        self.state_shape = (state.template, state.constant, state.at, state.unpadded)
        adc, pwm = wire_format.ADC.fixed(), wire_format.PWM.fixed()
        measured = wire_format.joint_state_codec(JOINT_NAMES, contract.MEASUREMENT_SHAPE).fixed()
        self.adc_buffer, self.measured_buffer, self.pwm_buffer = adc.buffer(), measured.buffer(), pwm.buffer()
        scratch, dac_zero, config = np.zeros(8, np.uint8), self.dsp._dac_zero, self.dsp.config
        self.sample_arguments = (*self.dsp.kernel_arguments(), self.tick_ns, self.ticks_per_report, dac_zero,
                                 self.adc_buffer, adc.at, self.measured_buffer, measured.at, self.pwm_buffer, pwm.at,
                                 scratch)
        self.write_arguments = (tick, dac_zero, (1 << config.dac_bits) - 1, config.output_delay, self.pwm_buffer,
                                pwm.at, self.periods, scratch)

    def on_parameters(self, parameters) -> SetParametersResult:
        """faults.* change at run time (from the next sample); the DSP's timing and converters
        and the watchdog are fixed once the node is up."""
        refusal = self.fixed_refusal(parameters)
        if refusal:
            return refusal
        faults = {p.name.removeprefix("faults."): p.value for p in parameters if p.name.startswith("faults.")}
        try:
            new = config_with(self.dsp.config.faults, faults, "faults.") if faults else None
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if new is not None:
            self.dsp.config = self.dsp.config.replace(faults=new)
            self.get_logger().warning(f"DSP faults set: {new}")
        return SetParametersResult(successful=True)

    def required_peers(self):
        return [(self.measurement_publisher, 1 + self.observers), (self.adc_publisher, self.observers),
                (self.pwm_publisher, 1 + self.observers), (self.command_subscription, 1)]

    @property
    def pending_ns(self) -> int | None:
        """The sample instant awaiting the controller's answer (ns), or None."""
        pending = int(self.dsp.counts[PENDING])
        return None if pending < 0 else pending

    @pending_ns.setter
    def pending_ns(self, stamp: int | None) -> None:
        self.dsp.counts[PENDING] = -1 if stamp is None else stamp

    @property
    def samples(self) -> int:
        """Commands written."""
        return int(self.dsp.counts[SAMPLES])

    @property
    def sample_period(self) -> float:
        return float(self.periods[0])

    def start(self):
        self.state_subscription = self.create_subscription(JointState, contract.JOINT_STATES, self.on_state,
                                                           contract.LOCKSTEP_QOS, raw=True)

    def on_state(self, data: bytes):
        """Sample or hold on the plant's state: in one compiled call (``node_ticks``), or, for a tick it
        does not take (faults, sensor noise, the safe state, a report, another message shape), here."""
        dsp = self.dsp
        if self.fault is None and dsp.compiled:
            status = bridge_state_tick(data, *self.state_shape, dsp.counts, *self.sample_arguments)
            if status == HELD:
                self.send(self.pwm_publisher, self.pwm_buffer.tobytes())
                return
            if status == SAMPLED:
                self.pending_since = time.monotonic()
                self.send(self.adc_publisher, self.adc_buffer.tobytes())
                self.send(self.measurement_publisher, self.measured_buffer.tobytes())
                return
        now_ns, positions, _, _ = wire_format.decode_joint_state(data, JOINT_NAMES, contract.STATE_SHAPE)
        next_state_ns = int(dsp.counts[NEXT_STATE])
        if now_ns != next_state_ns:
            self.refuse_foreign("wire/joint_states", now_ns, f"where this run is at {next_state_ns * 1e-9:.4f} s")
            return
        dsp.counts[NEXT_STATE] += self.tick_ns
        tick_index = now_ns // self.tick_ns
        if tick_index % self.ticks_per_report == 0:
            self.report(contract.stamp(now_ns))
        if not self.dsp.is_sample_tick(tick_index):
            self.publish_pwm(self.dsp.hold(), now_ns, sampled=False)
            return
        reading = self.dsp.sample(positions[0], positions[1])
        self.send(self.adc_publisher, wire_format.encode_adc(now_ns, reading.motor_counts, reading.load_counts))
        if self.fault:                          # safe state: DAC zero, the controller is not asked
            self.publish_pwm(self.dsp.write_zero(self.sample_period), now_ns, sampled=True)
            return
        self.pending_ns, self.pending_since = now_ns, time.monotonic()
        self.send(self.measurement_publisher, wire_format.encode_joint_state(
            now_ns, JOINT_NAMES, (reading.motor_position, reading.load_angle)))

    def check_timeouts(self):
        """The watchdog: no answer to the pending sample within watchdog_timeout of wall time."""
        if self.pending_ns is None or time.monotonic() - self.pending_since < self.watchdog_timeout:
            return
        now_ns, self.pending_ns = self.pending_ns, None
        self.fault = (f"controller silent for {self.watchdog_timeout:g} s at t = {now_ns * 1e-9:.4f} s: "
                      "PWM driven to zero")
        self.get_logger().error(f"watchdog: {self.fault}")
        self.publish_pwm(self.dsp.write_zero(self.sample_period), now_ns, sampled=True)
        self.report(contract.stamp(now_ns))

    def on_clear_fault(self, request, response):
        """Trigger: clear the latched fault, unless no controller is matched at all (then say so)."""
        if self.fault is None:
            response.success, response.message = True, "no fault"
        elif (self.measurement_publisher.get_subscription_count() < 1
              or self.command_subscription.get_publisher_count() < 1):
            response.success, response.message = False, "fault kept: no controller connected"
        else:
            self.get_logger().info(f"fault cleared: {self.fault}")
            self.fault = None
            response.success, response.message = True, "fault cleared: the controller takes over at the next sample"
        return response

    def on_command(self, data: bytes):
        """Write the controller's command through the DAC: in one compiled call, or here (faults, another
        message shape, a value refused in words)."""
        if self.dsp.compiled and bridge_command_tick(data, self.dsp.counts, *self.write_arguments) == DONE:
            self.send(self.pwm_publisher, self.pwm_buffer.tobytes())
            return
        now_ns, command, _, _, sample_period, _ = wire_format.decode_command(data)
        if now_ns != self.pending_ns:
            self.get_logger().warning("controller/command for another sample ignored")
            return
        self.pending_ns = None
        self.dsp.counts[SAMPLES] += 1
        self.periods[0] = sample_period
        self.publish_pwm(self.dsp.write(command, sample_period), now_ns, sampled=True)

    def report(self, stamp):
        held = self.dsp.held
        level, text = (diagnostics.ERROR, self.fault) if self.fault else (diagnostics.OK, "sampling")
        self.diagnostics_publisher.publish(diagnostics.report(
            stamp, self.NODE_NAME, level, text,
            {"fault": self.fault is not None, "samples": self.samples, "publish_waits": self.publish_waits, "publish_wait_s": self.publish_wait_time, "next_sample_tick": self.dsp.next_sample, "dac_counts": held.dac_counts,
             "duty": held.duty, "sign": held.sign, "output_delay_s": self.dsp.config.output_delay}))

    def publish_pwm(self, output, now_ns: int, sampled: bool):
        self.send(self.pwm_publisher, wire_format.encode_pwm(now_ns, output.dac_counts, output.duty, output.sign,
                                                             output.delay, sampled))


def main(argv=None):
    run(DspBridgeNode, argv)
