"""Offline closed loop: the same plant, DSP emulation and controller as the ROS graph, in one loop.

Per plant tick k (t_k = k * tick), exactly as the three nodes do it:
  1. the plant state x_k is published;
  2. on a sample tick the DSP samples x_k (ADC), the controller answers, the DSP
     writes the DAC (new output after the conversion delay); otherwise it holds;
  3. the plant integrates [t_k, t_k+1] with that output.
"""

from dataclasses import dataclass, fields

import numpy as np

from .controller import Controller
from .dsp import Dsp, PwmOutput
from .laws import Measurement
from .plant import WirePlant

JOINT_NAMES = ("motor", "load")


def joint_state(plant: WirePlant) -> tuple[tuple, tuple, tuple]:
    """(positions, velocities, efforts) of the joints motor (m, m/s, N) and load (rad, rad/s, N m).

    Motor effort: the actuator force now applied; load effort: the wire torque on the output pulley.
    """
    state, k_t = plant.state, plant.params.k_t
    return ((state.motor_position, state.load_position * k_t),
            (state.motor_velocity, state.load_velocity * k_t),
            (plant.motor_force(), plant.wire_force() / k_t))


@dataclass
class Trace:
    """One run, one row per plant tick."""

    time: np.ndarray
    motor_position: np.ndarray
    load_angle: np.ndarray
    motor_velocity: np.ndarray
    load_rate: np.ndarray
    motor_force: np.ndarray
    load_torque: np.ndarray
    reference: np.ndarray
    command: np.ndarray

    @classmethod
    def from_rows(cls, rows) -> "Trace":
        columns = np.asarray(rows, dtype=float).reshape(-1, len(fields(cls)))
        return cls(*columns.T)

    @classmethod
    def from_messages(cls, states, commands: dict) -> "Trace":
        """From recorded messages: ``states`` [(stamp ns, positions, velocities, efforts)] in tick
        order and ``commands`` {stamp ns: (reference, command, ...)}, held between samples."""
        rows, held = [], (0.0, 0.0)
        for stamp, positions, velocities, efforts in states:
            held = commands.get(stamp, held)
            rows.append(tick_row(stamp * 1e-9, (positions, velocities, efforts), *held[:2]))
        return cls.from_rows(rows)

    def __len__(self):
        return len(self.time)


def tick_row(time, joints, reference, command) -> tuple:
    """One Trace row from a tick's time, joint state and the last controller output."""
    positions, velocities, efforts = joints
    return (time, positions[0], positions[1], velocities[0], velocities[1], efforts[0], efforts[1],
            reference, command)


def simulate(plant: WirePlant, dsp: Dsp, controller: Controller, ticks: int) -> Trace:
    """Run the closed loop for ``ticks`` plant ticks."""
    rows = []
    reference = command = 0.0
    tick_ns = round(plant.tick * 1e9)
    for k in range(ticks):
        time = k * tick_ns * 1e-9
        joints = joint_state(plant)
        if dsp.is_sample_tick(k):
            reading = dsp.sample(joints[0][0], joints[0][1])
            output = controller.sample(time, Measurement(reading.motor_position, reading.load_angle))
            reference, command = output.reference, output.command
            pwm: PwmOutput = dsp.write(command, output.sample_period)
        else:
            pwm = dsp.hold()
        rows.append(tick_row(time, joints, reference, command))
        plant.step(pwm.command, delay=pwm.delay)
    return Trace.from_rows(rows)
