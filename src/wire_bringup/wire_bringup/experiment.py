"""A recorded identification experiment read back as an identification.Recording (``Experiment``):
the record of an excitation run or of a triangle run, read in one pass up to the experiment's end,
so that its memory is the record's and not the bag's (docs/identification.md).
"""

from contextlib import closing
import json
import math
from pathlib import Path

import numpy as np

from wire_core.validation import ConfigError

from .bag_commands import law_file, recorded_dsp
from .recorded import RunReader
from wire_recorder_node.bagfile import BagError, bag_file, bag_info, read_metadata

POSITIONS = "/wire/joint_states"   # the plant's exact positions: a simulation's bag only
READINGS = "/dsp/adc"              # what the DSP read: any bag of the contract's topics
TOPICS = (POSITIONS, "/dsp/pwm", "/controller/command")
TRIANGLE_RECORD = 60.0   # s: the most of a triangle run identify reads (15 periods of the documented 0.25 Hz one)


def has_positions(bag: Path) -> bool:
    """Whether the bag holds the plant's exact positions (messages on /wire/joint_states)."""
    return any(topic.topic == POSITIONS and topic.count > 0 for topic in bag_info(bag)["topics"])


class Experiment:
    """One recorded run rebuilt as an identification.Recording: ``law`` (the controller's law
    object), ``reference`` (wire_core Reference), ``plant`` (the run's PlantParameters, for k_t and
    k_f), ``dsp`` (the run's DspConfig), ``recording``: the plant's positions, or with
    ``readings`` the DSP's (every tick: the experiment's laws sample at 200 us).

    The bag is read in one pass up to the end of the experiment, so that identify's memory does not
    grow with the bag: an excitation run (``role`` "excitation") up to its excitation's last sample,
    a triangle run up to TRIANGLE_RECORD s (of the bag's ``recorded`` s; ``cut``: the bag goes on
    past them). A run whose law does not fit its role is refused at its first tick;
    ``excitation_file`` names the excitation run when this is its triangle run."""

    def __init__(self, bag: Path, config: Path, progress: bool, controllers_dir: Path | None = None,
                 readings: bool = False, role: str = "excitation", excitation_file: Path | None = None):
        # here, not at the top: the CLI starts without numba
        from wire_core.identification import Recording
        from wire_core.plant import PlantParameters
        from wire_core.reference import Reference
        self.file = file = bag_file(bag)
        description = read_metadata(file)
        parameters = json.loads(description["parameters"]) if "parameters" in description else {}
        if controllers_dir is not None or "parameters" not in description:
            parameters.setdefault("controller", {})["controllers_dir"] = str(controllers_dir or config / "controllers")
        self.parameters, self.config, self.role = parameters, config, role
        self.excitation_file = excitation_file
        recorded = parameters.get("plant", {})
        self.plant = PlantParameters.with_fields(recorded)
        self.dsp = dsp = recorded_dsp(parameters.get("bridge", {}))
        self.reference = Reference(**json.loads(description["reference"])) if "reference" in description else None
        if role == "triangle" and self.reference is not None:   # else read off the commands below
            self._check_triangle()
        tick = float(recorded.get("tick", 200e-6))
        topics = ((READINGS,) if readings else (POSITIONS,)) + TOPICS[1:]
        channels = (dsp.motor_sensor, dsp.load_sensor)
        self.recorded = bag_info(bag)["duration_ns"] * 1e-9
        states, pwm, commands = Columns(), Columns(), Columns()
        reader = RunReader(bag, topics, progress="identify" if progress else None)
        self.law, limit, self.cut = None, None, False
        with closing(reader.batches()) as batches:
            for batch in batches:   # one pass, up to the experiment's end
                if readings:
                    states.add(batch.reading_stamps, *(channel.value(batch.readings[:, k])
                                                       for k, channel in enumerate(channels)))
                else:
                    states.add(batch.state_stamps, batch.joints[:, 0], batch.joints[:, 1])
                pwm.add(batch.pwm_stamps, np.where(batch.signs, batch.duties, -batch.duties), batch.delays)
                commands.add(batch.command_stamps, batch.references, batch.laws)
                if self.law is None and states.count and commands.count:
                    first_tick, first_command = states.stamps()[0], commands.stamps()[0]
                    self._load_law(reader.laws[int(commands.values()[0, 1])] if first_command == first_tick
                                   else description.get("law", ""))
                    limit = first_tick + self._length(tick)
                if limit is not None and states.stamps()[-1] >= limit:
                    self.cut = True   # the bag goes on past the experiment: not read
                    break
        columns = {"states": states.stamps(), "pwm": pwm.stamps(), "commands": commands.stamps(),
                   "positions": states.values(), "applied": pwm.values(), "references": commands.values()[:, 0],
                   "laws": commands.values()[:, 1]}
        needs = "identify from the DSP's readings needs" if readings else "identify needs"
        for topic, name in zip(topics, ("states", "pwm", "commands")):
            if not len(columns[name]):
                raise BagError(f"{file}: no {topic} messages: {needs} {', '.join(topics)}")
        stamps, position = columns["states"], columns["positions"]
        within = int(np.searchsorted(stamps, limit))   # the experiment's ticks: before the limit
        stamps, position = stamps[:within], position[:within]
        at = np.minimum(np.searchsorted(columns["pwm"], stamps), len(columns["pwm"]) - 1)
        missing = stamps[columns["pwm"][at] != stamps]
        if len(missing):
            raise BagError(f"{file}: /dsp/pwm is missing at {len(missing)} of {len(stamps)} ticks "
                           f"(first at {missing[0] * 1e-9:.4f} s): the applied command is unknown there")
        applied = columns["applied"][at]
        if readings and np.any(np.diff(stamps) != round(tick * 1e9)):
            raise BagError(f"{file}: {READINGS} does not hold a sample at every tick (a law sampled every "
                           f"{tick * 1e6:g} us): identify from the readings needs them all")
        if self.reference is None:
            self.reference = recorded_triangle(columns["commands"], columns["references"])
            if role == "triangle":
                self._check_triangle()
        # the law of each tick that has a command (-1 where none is stamped at it)
        where = np.minimum(np.searchsorted(columns["commands"], stamps), len(columns["commands"]) - 1)
        commanded = columns["commands"][where] == stamps
        tick_laws = np.where(commanded, columns["laws"][where], -1)   # index into reader.laws
        stretch = tick_laws == (reader.laws.index(self.law_name) if self.law_name in reader.laws else -2)
        end = len(stamps) if stretch.all() else int(np.argmin(stretch))   # up to the first switch away
        stamps, position, applied = stamps[:end], position[:end], applied[:end]
        excitation = getattr(self.law, "excitation", None)
        if excitation is not None:
            excitation = np.concatenate([excitation, np.zeros(max(0, len(stamps) - len(excitation)))])[:len(stamps)]
        steps, ranges = ((tuple(channel.resolution for channel in channels),
                          tuple(channel.limits for channel in channels)) if readings else (None, None))
        try:
            self.recording = Recording(stamps * 1e-9, applied[:, 0], position[:, 0], position[:, 1], excitation,
                                       command_delay=float(np.max(applied[:, 1])), k_t=self.plant.k_t,
                                       sensor_steps=steps, sensor_ranges=ranges)
        except ConfigError as error:
            raise BagError(f"{file}: {error}") from None

    def _load_law(self, name: str) -> None:
        """The run's law ``name`` from its coefficient file, refused if it does not fit the role."""
        from wire_core.laws import load_law_file
        self.law_name = name
        try:
            path = law_file(self.parameters, name, self.config)
        except ConfigError:
            directory = self.parameters.get("controller", {}).get("controllers_dir") or self.config / "controllers"
            raise BagError(f"{self.file}: the run's law {name}: no coefficient file {name}.yaml in "
                           f"{directory} (--controllers-dir)") from None
        self.law = load_law_file(path)
        excited = getattr(self.law, "excitation", None) is not None
        if self.role == "excitation" and not excited:
            raise BagError(f"{self.file}: the run's law {name} adds no excitation at the actuator "
                           "input (record the experiment with --law identify: docs/identification.md)")
        if self.role == "triangle" and excited:
            itself = (self.excitation_file is not None
                      and self.file.resolve() == bag_file(self.excitation_file).resolve())
            raise BagError(f"{self.file}: the triangle run{' (the excitation run itself)' if itself else ''} has law "
                           f"{name}, which adds an excitation at the actuator input: the friction test needs the "
                           "slow triangle alone (record it with --law identify_triangle: docs/identification.md)")

    @property
    def bound(self) -> str:
        """What ends the record: the excitation, or TRIANGLE_RECORD."""
        return ("the excitation ends there" if self.role == "excitation"
                else f"a triangle run is read for at most {TRIANGLE_RECORD:g} s")

    def _length(self, tick: float) -> int:
        """ns of the run the record holds from its first tick (the ticks before it): the
        excitation's, up to its last sample, or TRIANGLE_RECORD."""
        if self.role == "excitation":
            return len(self.law.excitation) * round(tick * 1e9)
        return round(TRIANGLE_RECORD * 1e9)

    def _check_triangle(self) -> None:
        if not is_triangle(self.reference):
            shape = self.reference.shape if self.reference else "not one (read off /controller/command)"
            raise BagError(f"{self.file}: the triangle run's reference is {shape}, not a triangle "
                           "(--reference triangle)")

    @property
    def triangle(self):
        """The recorded triangle reference over the record's periods, as an excitation.Triangle, or None."""
        from wire_core.excitation import Triangle
        reference = self.reference
        if not is_triangle(reference):
            return None
        periods = max(1, math.ceil(self.recording.duration / (1.0 / reference.frequency)))
        return Triangle(reference.amplitude, 4.0 * reference.amplitude * reference.frequency, reference.offset,
                        periods)


def is_triangle(reference) -> bool:
    """Whether ``reference`` (wire_core Reference or None) is a triangle wave of some amplitude."""
    return reference is not None and reference.shape == "triangle" and reference.amplitude > 0.0


class Columns:
    """A topic's stamps and two values per message, in arrays that double as they fill (at most
    twice what was read: the record, not the bag)."""

    def __init__(self):
        self.times, self.columns, self.count = np.empty(1024, np.int64), np.empty((1024, 2)), 0

    def add(self, stamps, first, second) -> None:
        end = self.count + len(stamps)
        if end > len(self.times):
            size = max(end, 2 * len(self.times))
            self.times = np.concatenate([self.times[:self.count], np.empty(size - self.count, np.int64)])
            self.columns = np.concatenate([self.columns[:self.count], np.empty((size - self.count, 2))])
        self.times[self.count:end] = stamps
        self.columns[self.count:end, 0], self.columns[self.count:end, 1] = first, second
        self.count = end

    def stamps(self) -> np.ndarray:
        return self.times[:self.count]

    def values(self) -> np.ndarray:
        return self.columns[:self.count]


def recorded_triangle(stamps: np.ndarray, values: np.ndarray):
    """The triangle reference (wire_core Reference) that the samples r (``values``) at ``stamps``
    (ns, in order) are, or None.
    wire-sim's triangle starts at its offset and rises at |dr/dt| = 4 A f: the offset is the
    first sample (at t = 0), the speed the samples' slope, and A = (r + speed t - offset) / 2 on
    the first way down. The samples must turn at least twice and equal that reference at every
    one (a square or a step jumps and stands still; a sine has no one speed)."""
    from wire_core.reference import Reference
    if len(values) < 3 or stamps[0] != 0 or np.ptp(values) <= 0.0:
        return None
    times = stamps * 1e-9
    slopes = np.diff(values) / np.diff(times)
    speed = float(np.median(np.abs(slopes)))
    regular = np.nonzero(np.isclose(np.abs(slopes), speed, rtol=1e-6))[0]
    directions = np.sign(slopes[regular])
    if speed <= 0.0 or np.count_nonzero(directions[1:] != directions[:-1]) < 2 or directions[0] < 0:
        return None
    down = regular[np.argmax(directions < 0)]          # the first interval on the way down
    offset = float(values[0])
    amplitude = (float(values[down]) + speed * float(times[down]) - offset) / 2.0
    try:
        reference = Reference("triangle", speed / (4.0 * amplitude), amplitude, offset)
    except ConfigError:
        return None
    if np.max(np.abs(np.array([reference(t) for t in times]) - values)) > 1e-6 * amplitude:
        return None
    return reference
