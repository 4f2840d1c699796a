"""Offline closed loop: the same plant, DSP emulation and controller as the ROS graph, in one loop.

Per plant tick k (t_k = k * tick), exactly as the three nodes do it:
  1. the plant state x_k is published;
  2. on a sample tick the DSP samples x_k (ADC), the controller answers, the DSP
     writes the DAC (new output after the conversion delay); otherwise it holds;
  3. the plant integrates [t_k, t_k+1] with that output.
"""

from array import array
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


class RunLog:
    """A run's messages kept as array columns (about 100 bytes a tick, against about 800 as Python
    tuples and dicts): the state of every tick, the controller output of every sample and the DSP
    output of every tick, each in arrival order."""

    def __init__(self):
        self.state_stamps = array("q")                 # ns
        self.joints = [array("d") for _ in range(6)]   # positions, velocities, efforts of motor and load
        self.command_stamps = array("q")
        self.references = array("d")
        self.commands = array("d")
        self.command_laws = array("H")                 # index into law_names
        self.law_names = []
        self.pwm_stamps = array("q")
        self.duties = array("d")
        self.signs = array("b")

    def __len__(self) -> int:
        return len(self.state_stamps)

    @property
    def nbytes(self) -> int:
        columns = [self.state_stamps, *self.joints, self.command_stamps, self.references, self.commands,
                   self.command_laws, self.pwm_stamps, self.duties, self.signs]
        return sum(column.itemsize * len(column) for column in columns)

    def last_stamp(self) -> int:
        """The stamp (ns) of the last state added, 0 before the first."""
        return self.state_stamps[-1] if self.state_stamps else 0

    def add_state(self, stamp: int, positions, velocities, efforts) -> None:
        self.state_stamps.append(stamp)
        for column, value in zip(self.joints, (*positions, *velocities, *efforts)):
            column.append(value)

    def add_states(self, stamps, columns) -> None:
        """``add_state`` of many: stamps (int64) and the six joint columns (float64 arrays)."""
        self.state_stamps.frombytes(np.ascontiguousarray(stamps, dtype=np.int64).tobytes())
        for column, values in zip(self.joints, columns):
            column.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())

    def add_commands(self, stamps, references, commands, law: str) -> None:
        """``add_command`` of many of one law."""
        if law not in self.law_names:
            self.law_names.append(law)
        self.command_stamps.frombytes(np.ascontiguousarray(stamps, dtype=np.int64).tobytes())
        self.references.frombytes(np.ascontiguousarray(references, dtype=np.float64).tobytes())
        self.commands.frombytes(np.ascontiguousarray(commands, dtype=np.float64).tobytes())
        self.command_laws.extend([self.law_names.index(law)] * len(stamps))

    def add_pwms(self, stamps, duties, signs) -> None:
        """``add_pwm`` of many."""
        self.pwm_stamps.frombytes(np.ascontiguousarray(stamps, dtype=np.int64).tobytes())
        self.duties.frombytes(np.ascontiguousarray(duties, dtype=np.float64).tobytes())
        self.signs.frombytes(np.ascontiguousarray(signs, dtype=np.int8).tobytes())

    def add_command(self, stamp: int, reference: float, command: float, law: str) -> None:
        if law not in self.law_names:
            self.law_names.append(law)
        self.command_stamps.append(stamp)
        self.references.append(reference)
        self.commands.append(command)
        self.command_laws.append(self.law_names.index(law))

    def add_pwm(self, stamp: int, duty: float, sign: bool) -> None:
        self.pwm_stamps.append(stamp)
        self.duties.append(duty)
        self.signs.append(sign)

    def complete(self) -> int:
        """The ticks the loop answered: those up to the last the DSP's output is in for. A run
        stopped in the middle (Ctrl-C) has published the state of a tick whose command and PWM
        had not come yet; it is not part of the run's trace."""
        if not len(self.pwm_stamps):
            return len(self.state_stamps)
        return int(np.searchsorted(np.frombuffer(self.state_stamps, dtype=np.int64), self.pwm_stamps[-1], side="right"))

    def held(self, start: int = 0, end: int | None = None) -> np.ndarray:
        """For the ticks [start, end): the index of the command in effect (the last one stamped at
        or before the tick; commands arrive in stamp order), -1 before the first."""
        stamps = np.frombuffer(self.state_stamps, dtype=np.int64)[start:end]
        return np.searchsorted(np.frombuffer(self.command_stamps, dtype=np.int64), stamps, side="right") - 1

    def trace(self) -> "Trace":
        """One row per answered tick (``complete``); reference and command held between samples
        (0 before the first)."""
        end = self.complete()
        index = self.held(0, end)
        known = index >= 0

        def held_column(column):
            values = np.frombuffer(column, dtype=np.float64)
            return np.where(known, values[np.maximum(index, 0)] if len(values) else 0.0, 0.0)
        joints = [np.frombuffer(column, dtype=np.float64)[:end].copy() for column in self.joints]
        time = np.frombuffer(self.state_stamps, dtype=np.int64)[:end] * 1e-9
        return Trace(time, joints[0], joints[1], joints[2], joints[3], joints[4], joints[5],
                     held_column(self.references), held_column(self.commands))

    def law_per_tick(self) -> list[str]:
        """The law in charge at each answered tick (the one that answered the last sample; "" before)."""
        names = [*self.law_names, ""]
        laws = np.frombuffer(self.command_laws, dtype=np.uint16)
        index = self.held(0, self.complete())
        return [names[laws[i]] if i >= 0 else "" for i in index]


def tick_row(time, joints, reference, command) -> tuple:
    """One Trace row from a tick's time, joint state and the last controller output."""
    positions, velocities, efforts = joints
    return (time, positions[0], positions[1], velocities[0], velocities[1], efforts[0], efforts[1],
            reference, command)


class Loop:
    """The closed loop, run a stretch of ticks at a time (``run``), each stretch going on from where
    the last ended: a long run in memory bounded by the stretch."""

    def __init__(self, plant: WirePlant, dsp: Dsp, controller: Controller):
        self.plant, self.dsp, self.controller = plant, dsp, controller
        self.ticks, self.reference, self.command = 0, 0.0, 0.0
        self.tick_ns = round(plant.tick * 1e9)

    def run(self, ticks: int) -> Trace:
        """The next ``ticks`` plant ticks."""
        plant, dsp, controller, rows = self.plant, self.dsp, self.controller, []
        reference, command = self.reference, self.command
        for k in range(self.ticks, self.ticks + ticks):
            time = k * self.tick_ns * 1e-9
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
        self.ticks += ticks
        self.reference, self.command = reference, command
        return Trace.from_rows(rows)


def simulate(plant: WirePlant, dsp: Dsp, controller: Controller, ticks: int) -> Trace:
    """Run the closed loop for ``ticks`` plant ticks."""
    return Loop(plant, dsp, controller).run(ticks)
