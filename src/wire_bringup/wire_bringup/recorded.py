"""A recorded run read from its bag in one pass: the contract's topics decoded a batch at a time, as
numpy columns (``RunReader``), and the command in effect at each tick carried from one batch to the
next (``HeldCommands``). Every tool that reads a run from a bag (rrd, replay --law, identify,
wire_sim.read_bag) reads it so: the reading holds a batch, whatever the bag's length (read_bag's
result, and the record identify fits, are arrays of the run's ticks).

A batch holds every message of the log times it covers (the reader releases equal log times
together), so a tick's state, command and PWM are in the same batch. Messages of the graph's own
shapes are decoded all at once by ``wire_format``'s codecs; any other (another publisher's) one by
one through rclpy, as the nodes do.
"""

from dataclasses import dataclass, field

import numpy as np

from wire_recorder_node.bagfile import BagError, bag_file, check, open_bag

STATES, COMMANDS, PWM, READINGS = "/wire/joint_states", "/controller/command", "/dsp/pwm", "/dsp/adc"
STATUS, EVENTS = "/controller/status", "/parameter_events"
EXPECTED_TYPES = {STATES: "sensor_msgs/msg/JointState", COMMANDS: "wire_interfaces/msg/ActuatorCommand",
                  PWM: "wire_interfaces/msg/PwmCommand", READINGS: "wire_interfaces/msg/AdcSample",
                  STATUS: "wire_interfaces/msg/ControllerStatus", EVENTS: "rcl_interfaces/msg/ParameterEvent"}


def _empty(*shape, kind=float) -> np.ndarray:
    return np.zeros((0, *shape), dtype=kind)


@dataclass
class RunBatch:
    """One batch of a recorded run, in log-time order, each topic's messages stamped by their log time.

    ``joints`` per state: motor position, load angle, motor velocity, load rate, motor force, load
    torque (a Trace's columns); ``laws`` per command: an index into ``RunReader.laws``."""
    state_stamps: np.ndarray = field(default_factory=lambda: _empty(kind=np.int64))
    joints: np.ndarray = field(default_factory=lambda: _empty(6))
    command_stamps: np.ndarray = field(default_factory=lambda: _empty(kind=np.int64))
    references: np.ndarray = field(default_factory=_empty)
    commands: np.ndarray = field(default_factory=_empty)
    laws: np.ndarray = field(default_factory=lambda: _empty(kind=np.int32))
    pwm_stamps: np.ndarray = field(default_factory=lambda: _empty(kind=np.int64))
    duties: np.ndarray = field(default_factory=_empty)
    signs: np.ndarray = field(default_factory=lambda: _empty(kind=bool))
    delays: np.ndarray = field(default_factory=_empty)
    reading_stamps: np.ndarray = field(default_factory=lambda: _empty(kind=np.int64))
    readings: np.ndarray = field(default_factory=lambda: _empty(2, kind=np.int64))   # the ADC's codes
    compute: tuple = ((), ())             # (times s, mean compute time s) of controller/status
    events: list = field(default_factory=list)   # (log time, node name, {parameter: value})

    def pwm_at_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(duty, sign) of the PWM stamped at each state's tick; (0, True) where none is."""
        index = np.searchsorted(self.pwm_stamps, self.state_stamps)
        found = index < len(self.pwm_stamps)
        found[found] = self.pwm_stamps[index[found]] == self.state_stamps[found]
        duty, sign = np.zeros(len(self.state_stamps)), np.ones(len(self.state_stamps), dtype=bool)
        duty[found], sign[found] = self.duties[index[found]], self.signs[index[found]]
        return duty, sign


class HeldCommands:
    """The command in effect at each tick (the last one stamped at or before it), carried across
    batches: (reference, command, law index); (0, 0, -1) before the first."""

    def __init__(self):
        self.last = (0.0, 0.0, -1)

    def at_states(self, batch: RunBatch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(reference, command, law index) in effect at each state of ``batch``."""
        index = np.searchsorted(batch.command_stamps, batch.state_stamps, side="right") - 1
        held = []
        for column, last in zip((batch.references, batch.commands, batch.laws), self.last):
            values = column[np.maximum(index, 0)] if len(column) else np.zeros(len(index), column.dtype)
            values[index < 0] = last
            held.append(values)
        if len(batch.command_stamps):
            self.last = (float(batch.references[-1]), float(batch.commands[-1]), int(batch.laws[-1]))
        return tuple(held)


class RunReader:
    """The contract's ``topics`` of a bag, a RunBatch at a time (``batches``); a topic of another
    type than the contract's is refused in one line. ``laws``: the law names met so far.
    ``progress``: the progress bar's label (or None)."""

    def __init__(self, bag, topics, progress: str | None = None):
        self.file = bag_file(bag)
        self.topics = list(topics)
        self.reader = open_bag(bag, self.topics, progress)
        self.laws = []

    def batches(self):
        for batch in self.reader.batches():
            try:
                yield self._decode(batch)
            except BagError as error:
                text = str(error)
                raise BagError(text if text.startswith(str(self.file)) else f"{self.file}: {text}") from None
        check(self.reader)

    def _decode(self, batch) -> RunBatch:
        run = RunBatch()
        for topic in self.topics:
            indexes = batch.of(topic)
            if not len(indexes):
                continue
            type_name = batch.topics[batch.topic[indexes[0]]][1]
            if type_name != EXPECTED_TYPES[topic]:
                raise BagError(f"{self.file}: {topic} has type {type_name or 'unknown'}, not {EXPECTED_TYPES[topic]}")
            times = batch.time[indexes]
            if topic == STATES:
                run.state_stamps, run.joints = times, _joint_states(batch, indexes)
            elif topic == COMMANDS:
                run.command_stamps = times
                run.references, run.commands, run.laws = self._commands(batch, indexes)
            elif topic == PWM:
                run.pwm_stamps = times
                run.duties, run.signs, run.delays = _pwm(batch, indexes)
            elif topic == READINGS:
                run.reading_stamps, run.readings = times, _readings(batch, indexes)
            elif topic == STATUS:
                run.compute = _compute_times(batch, indexes)
            else:
                run.events = _events(batch, indexes)
        return run

    def _commands(self, batch, indexes):
        """(references, commands, law indexes) of ActuatorCommand messages."""
        from wire_graph import wire_format
        references, commands = np.empty(len(indexes)), np.empty(len(indexes))
        laws = np.empty(len(indexes), np.int32)
        # the law's name (a string at byte 36) sets the shape: one codec per law
        lengths = batch.length[indexes]
        name_sizes = batch.rows(indexes, 40)[:, 36:40].copy().view("<u4")[:, 0].astype(np.int64)
        fits = lengths >= 40 + name_sizes
        names = {None: np.flatnonzero(~fits)}
        for size in np.unique(name_sizes[fits]).tolist():
            numbers = np.flatnonzero(fits & (name_sizes == size))
            width = max(size - 1, 0)     # the name without its NUL
            texts = batch.rows(indexes[numbers], 40 + width)[:, 40:]
            keys = texts.copy().view(f"V{width}")[:, 0] if width else np.zeros(len(numbers), "V1")
            kinds, which = np.unique(keys, return_inverse=True)
            for kind in range(len(kinds)):
                name = bytes(texts[which == kind][0]).decode(errors="replace")
                names[name] = np.concatenate([names.get(name, np.zeros(0, np.int64)), numbers[which == kind]])
        for name, numbers in names.items():
            if name is None:
                shaped = np.zeros(len(numbers), dtype=bool)
            else:
                codec = wire_format.command_codec(name)
                chosen = indexes[numbers]
                columns, shaped = codec.unpack_rows(batch.rows(chosen, codec.sizes[0]))
                shaped &= np.isin(batch.length[chosen], codec.sizes)
                commands[numbers], references[numbers] = columns[2], columns[3]
                laws[numbers] = self._law(name)
            for number in numbers[~shaped].tolist():
                _, command, reference, law, _, _ = wire_format.decode_command(batch.payload(indexes[number]))
                commands[number], references[number], laws[number] = command, reference, self._law(law)
        return references, commands, laws

    def _law(self, name: str) -> int:
        if name not in self.laws:
            self.laws.append(name)
        return self.laws.index(name)


def _decoded(batch, indexes, codec, one_by_one, width: int) -> np.ndarray:
    """(n, width) values of the messages of ``indexes``: ``codec``'s columns where a message has its
    shape, ``one_by_one(data)`` (a tuple of ``width`` values) for any other."""
    columns, shaped = codec.unpack_rows(batch.rows(indexes, codec.sizes[0]))
    shaped &= np.isin(batch.length[indexes], codec.sizes)
    values = np.column_stack(columns[-width:]).astype(float) if columns else np.empty((len(indexes), width))
    for number in np.flatnonzero(~shaped).tolist():
        values[number] = one_by_one(batch.payload(indexes[number]))
    return values


def _joint_states(batch, indexes) -> np.ndarray:
    """(n, 6) joints of JointState messages: the motor's and the load's position, velocity, effort."""
    from wire_core.simulation import JOINT_NAMES
    from wire_graph import contract, wire_format

    def one(data):
        _, positions, velocities, efforts = wire_format.decode_joint_state(data, JOINT_NAMES, contract.STATE_SHAPE)
        if len(positions) < 2:
            raise BagError(f"{STATES} holds a JointState of {len(positions)} joint(s), not the motor and the load")
        pad = (np.nan, np.nan)
        return (*positions[:2], *(tuple(velocities) + pad)[:2], *(tuple(efforts) + pad)[:2])
    return _decoded(batch, indexes, wire_format.joint_state_codec(JOINT_NAMES, contract.STATE_SHAPE), one, 6)


def _pwm(batch, indexes):
    """(duties, signs, delays) of PwmCommand messages."""
    from wire_graph import wire_format

    def one(data):
        _, dac, duty, sign, delay, sampled = wire_format.decode_pwm(data)
        return dac, duty, sign, delay, sampled
    values = _decoded(batch, indexes, wire_format.PWM, one, 5)
    return values[:, 1], values[:, 2].astype(bool), values[:, 3]


def _readings(batch, indexes) -> np.ndarray:
    """(n, 2) the ADC codes (motor, load) of AdcSample messages."""
    from wire_graph import wire_format
    return _decoded(batch, indexes, wire_format.ADC, lambda data: wire_format.decode_adc(data)[1:], 2).astype(np.int64)


def _compute_times(batch, indexes) -> tuple:
    from rclpy.serialization import deserialize_message
    from wire_interfaces.msg import ControllerStatus
    means = [deserialize_message(batch.payload(index), ControllerStatus).compute_time_mean for index in indexes]
    return batch.time[indexes] * 1e-9, np.asarray(means, dtype=float)


def _events(batch, indexes) -> list:
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import parameter_value_to_python
    from rclpy.serialization import deserialize_message
    events = []
    for index in indexes.tolist():
        event = deserialize_message(batch.payload(index), ParameterEvent)
        if event.changed_parameters:
            events.append((int(batch.time[index]), event.node.rsplit("/", 1)[-1],
                           {p.name: parameter_value_to_python(p.value) for p in event.changed_parameters}))
    return events


@dataclass
class RecordedTicks:
    """Every tick of a recorded run as arrays: ``trace`` (a Trace, the command held between samples),
    ``laws`` the law in effect at each tick (an index into ``law_names``; -1 before the first
    command), ``events`` the parameter changes (log time, node, {name: value}) and ``last_pwm`` the
    stamp of the last PWM (None: none)."""
    trace: object
    laws: np.ndarray
    law_names: list
    events: list
    last_pwm: int | None

    def switches(self) -> list[tuple[float, str]]:
        """(time s, law) of the first tick of each stretch of one law, in order (``LawSwitches``)."""
        switches = LawSwitches()
        switches.add(self.trace.time, self.laws, self.law_names)
        return switches.found


class LawSwitches:
    """(time s, law) of the first tick of each stretch of one law (``found``), given the laws in
    effect (indexes into ``names``; -1: none yet) a block of ticks at a time."""

    def __init__(self):
        self.found, self.last = [], -1

    def add(self, time, laws, names) -> None:
        known = np.flatnonzero(laws >= 0)
        if not len(known):
            return
        chosen = laws[known]
        starts = known[np.concatenate([[chosen[0] != self.last], chosen[1:] != chosen[:-1]])]
        self.found += [(float(time[k]), names[laws[k]]) for k in starts.tolist()]
        self.last = int(chosen[-1])


def read_ticks(bag, with_events: bool = False, progress: str | None = None) -> RecordedTicks:
    """The run of ``bag`` (split or not) in one pass: arrays of its ticks, allocated once from the
    bag's summary counts (the reading's overhead beyond them is a batch), refused in one line if it
    has no /wire/joint_states."""
    from wire_core.simulation import Trace
    from wire_recorder_node.bagfile import bag_info
    capacity = sum(topic.count for topic in bag_info(bag)["topics"] if topic.topic == STATES)
    columns = np.empty((9, capacity))
    laws = np.empty(capacity, np.int32)
    reader = RunReader(bag, [STATES, COMMANDS, PWM] + ([EVENTS] if with_events else []), progress)
    held, events, last_pwm, count = HeldCommands(), [], None, 0
    for batch in reader.batches():
        end = count + len(batch.state_stamps)
        if end > capacity:
            raise BagError(f"{reader.file}: more /wire/joint_states messages than its summary counts")
        reference, command, law = held.at_states(batch)
        columns[0, count:end] = batch.state_stamps * 1e-9
        columns[1:7, count:end] = batch.joints.T
        columns[7, count:end], columns[8, count:end], laws[count:end] = reference, command, law
        count = end
        events += batch.events
        if len(batch.pwm_stamps):
            last_pwm = int(batch.pwm_stamps[-1])
    if not count:
        raise BagError(f"{reader.file}: no /wire/joint_states messages")
    return RecordedTicks(Trace(*columns[:, :count]), laws[:count], reader.laws, events, last_pwm)
