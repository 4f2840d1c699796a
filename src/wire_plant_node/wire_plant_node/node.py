"""wire_plant node: integrates the actuator and owns simulated time.

Publishes /clock and the true state (wire/joint_states) at t_k, then waits for the
DSP output belonging to t_k (dsp/pwm) before integrating to t_k+1: a lockstep loop
whose samples do not depend on the machine's speed. ``real_time_factor`` > 0 paces
the loop to the wall clock for a person watching. When no dsp/pwm comes within
``peer_timeout`` seconds of wall time (the bridge is gone), the plant reports ERROR on
/diagnostics and ends the run instead of waiting forever.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import PwmCommand

from wire_core.faults import PlantFaults
from wire_core.node_ticks import DONE, FOREIGN, ZENO, plant_encode, plant_node_tick
from wire_core.plant import MAX_EVENTS_PER_SUBSTEP, RANGES, PlantParameters, WirePlant
from wire_core.simulation import JOINT_NAMES
from wire_core.validation import MAX_RATE, ConfigError, positive, within
from wire_core.validation import duration as run_duration
from wire_graph import contract, diagnostics, wire_format
from wire_graph.parameters import OneLineRefusals, config_with, declare_config
from wire_graph.runtime import LockstepNode, run

FINAL_ACK_TIMEOUT = 60.0  # s of wall time the plant waits for every reader to acknowledge its last messages


class WirePlantNode(OneLineRefusals, LockstepNode):
    ROLE = "plant"
    NODE_NAME = contract.NODE_NAMES[ROLE]
    RUN_TIME = (*RANGES, "faults.")

    def __init__(self):
        super().__init__(self.NODE_NAME)
        params = declare_config(self, PlantParameters.identified(), ranges=RANGES)
        tick = self.declare_number("tick", 200e-6, positive)
        duration = self.declare_number("duration", 4.0, lambda name, value: run_duration(
            name, value, until_stopped=True, tick=tick))
        self.real_time_factor = self.declare_number("real_time_factor", 0.0, lambda name, value: within(
            name, value, 0.0, MAX_RATE))
        self.peer_timeout = self.declare_number("peer_timeout", 10.0, positive)
        self.waiting_since = None  # wall time (monotonic) the state of the current tick went out
        faults = declare_config(self, PlantFaults(), "faults.")
        self.plant = WirePlant(params, tick=tick, faults=faults)
        self.k_t = params.k_t
        self.tick_ns = round(tick * 1e9)
        pwm = wire_format.PWM.fixed()
        self.pwm_shape = (pwm.template, pwm.constant, pwm.at, pwm.unpadded)
        state, clock = wire_format.joint_state_codec(JOINT_NAMES, contract.STATE_SHAPE).fixed(), wire_format.CLOCK.fixed()
        self.state_buffer, self.clock_buffer = state.buffer(), clock.buffer()
        self.outputs = (self.state_buffer, state.at, self.clock_buffer, clock.at, np.zeros(8, np.uint8))
        self.total_ticks = round(duration / tick)  # 0: run until stopped
        self.clock_publisher = self.create_publisher(Clock, contract.CLOCK, contract.LOCKSTEP_QOS)
        self.state_publisher = self.create_publisher(JointState, contract.JOINT_STATES, contract.LOCKSTEP_QOS)
        self.pwm_subscription = self.create_subscription(PwmCommand, contract.PWM, self.on_pwm,
                                                         contract.LOCKSTEP_QOS, raw=True)
        self.wall_start = None
        self.late_ticks = 0      # ticks published more than one tick (of wall time) behind the pace
        self.worst_lag = 0.0     # s of wall time
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, diagnostics.TOPIC, 10)
        self.ticks_per_report = max(1, round(diagnostics.PERIOD / tick))
        self.add_on_set_parameters_callback(self.on_parameters)

    def on_parameters(self, parameters) -> SetParametersResult:
        """Plant parameters change between two ticks; a bad value is refused and changes nothing."""
        refusal = self.fixed_refusal(parameters)
        if refusal:
            return refusal
        changes = {p.name: p.value for p in parameters if p.name in RANGES}
        fault_changes = {p.name.removeprefix("faults."): p.value for p in parameters if p.name.startswith("faults.")}
        try:
            params = config_with(self.plant.params, changes)
            faults = config_with(self.plant.faults, fault_changes, "faults.")
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if changes:
            self.plant.params = params
            self.k_t = params.k_t
            self.get_logger().info(f"plant parameters changed: {changes}")
        if fault_changes:
            self.plant.faults = faults
            self.get_logger().warning(f"plant faults set: {faults}")
        return SetParametersResult(successful=True)

    def required_peers(self):
        return [(self.state_publisher, 1 + self.observers), (self.clock_publisher, self.observers),
                (self.pwm_subscription, 1)]

    def start(self):
        self.wall_start = time.monotonic()
        self.encode_state()
        self.publish_state()

    def encode_state(self):
        """/clock and the joint state at t_k into their buffers, as the tick's kernel does."""
        plant = self.plant
        plant_encode(plant.io, plant.counts[0], plant.vector, self.tick_ns, self.k_t, *self.outputs)

    def publish_state(self):
        """/clock and the joint state at t_k, from their buffers."""
        ticks = int(self.plant.counts[0])
        if self.real_time_factor > 0.0:
            self.keep_pace(ticks * self.tick_ns)
        self.send(self.clock_publisher, self.clock_buffer.tobytes())
        self.send(self.state_publisher, self.state_buffer.tobytes())
        self.waiting_since = time.monotonic()
        if ticks % self.ticks_per_report == 0:
            now_ns = ticks * self.tick_ns
            p = self.plant.params
            self.diagnostics_publisher.publish(diagnostics.report(
                contract.stamp(now_ns), self.NODE_NAME, diagnostics.OK, "integrating",
                {**self.pace_figures(), "wire_force_N": self.plant.wire_force(),
                 "coulomb_friction_N": p.coulomb_friction, "backlash_m": p.backlash,
                 "wire_stiffness_N_per_m": p.wire_stiffness}))

    def keep_pace(self, now_ns: int) -> None:
        """Publish t_k at wall_start + t_k / real_time_factor: sleep until then, or count the lag."""
        delay = self.wall_start + now_ns * 1e-9 / self.real_time_factor - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
            return
        self.worst_lag = max(self.worst_lag, -delay)
        if -delay > self.tick_ns * 1e-9 / self.real_time_factor:
            self.late_ticks += 1

    def pace_figures(self) -> dict:
        return {"ticks": self.plant.ticks, "late_ticks": self.late_ticks, "worst_lag_s": self.worst_lag,
                "publish_waits": self.publish_waits, "publish_wait_s": self.publish_wait_time}

    def check_timeouts(self):
        """No dsp/pwm for this tick within peer_timeout of wall time: report, and end the run."""
        if self.finished or self.waiting_since is None or time.monotonic() - self.waiting_since < self.peer_timeout:
            return
        reason = (f"no dsp/pwm for {self.peer_timeout:g} s at t = {self.plant.time:.4f} s: "
                  "the DSP bridge is gone; run stopped")
        self.get_logger().error(reason)
        self.diagnostics_publisher.publish(diagnostics.report(
            contract.stamp(self.plant.ticks * self.tick_ns), self.NODE_NAME, diagnostics.ERROR, reason,
            {"ticks": self.plant.ticks}))
        self.finished = True

    def on_pwm(self, data: bytes):
        """Step the plant with the DSP's output of this tick: in one compiled call (``node_ticks``),
        or, for a tick it does not take (faults, another message shape), through ``WirePlant.step``."""
        plant = self.plant
        status = (plant_node_tick(data, *self.pwm_shape, plant.io, plant.counts, plant.vector, plant.table_pair,
                                  plant.pair_delays, plant.tick, self.tick_ns, plant.substeps, MAX_EVENTS_PER_SUBSTEP,
                                  self.k_t, *self.outputs)
                  if not plant.integrates_faults else None)
        if status == ZENO:
            plant.zeno()
        if status == FOREIGN:
            self.refuse_foreign("dsp/pwm", wire_format.decode_pwm(data)[0], f"where this run is at {plant.time:.4f} s")
            return
        if status != DONE:
            stamp, _, duty, sign, delay, _ = wire_format.decode_pwm(data)
            if stamp != plant.ticks * self.tick_ns:
                self.refuse_foreign("dsp/pwm", stamp, f"where this run is at {plant.time:.4f} s")
                return
            plant.step(duty if sign else -duty, delay=delay)
            self.encode_state()
        if self.total_ticks and self.plant.ticks >= self.total_ticks:
            self.diagnostics_publisher.publish(diagnostics.report(
                contract.stamp(self.plant.ticks * self.tick_ns), self.NODE_NAME, diagnostics.OK, "run complete",
                self.pace_figures()))
            deadline = time.monotonic() + FINAL_ACK_TIMEOUT  # readers elsewhere get the last messages
            for publisher in (self.clock_publisher, self.state_publisher, self.diagnostics_publisher):
                publisher.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
            self.get_logger().info(f"run complete: {self.plant.ticks} ticks")
            self.finished = True
        else:
            self.publish_state()


def main(argv=None):
    run(WirePlantNode, argv)
