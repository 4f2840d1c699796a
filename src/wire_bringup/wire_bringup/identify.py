"""wire-sim identify BAG [--triangle BAG2] [--out FILE] [--readings]: the plant from a recorded
identification experiment (paper section 2; docs/identification.md).

The record is rebuilt from the bag alone: the positions every tick, the command the DSP applied
(/dsp/pwm: duty x SIGN, from stamp + delay) and, for the excitation record, the excitation r:
deterministic, from the run's law file (``laws.identify``, named on /controller/command, in the
run's controllers_dir) and the law's first tick. The positions are the plant's exact ones
(/wire/joint_states, which only a simulation publishes: the two-mass fit) or, for a bag without
them (a bag of hardware, or ``ros2 bag record`` of the DSP's topics) and with ``--readings``, the
DSP's readings (/dsp/adc codes through the run's converters: the output-error fit). The
triangle's and the sweep's timing come from the recorded reference. A bag recorded elsewhere has
no wire-sim run description: the plant's k_t and k_f and the DSP's converters are then the
defaults, the law files those of ``--controllers-dir``, and the triangle is read off the
reference samples on /controller/command.
Writes FILE (``wire_plant: ros__parameters:``, for ``wire-sim run --params``), FILE.md and its
PNGs next to it, all or nothing (wire_core.outputs: none of them may exist, unless --overwrite).
"""

from contextlib import closing
import json
import math
from pathlib import Path
import sys

import numpy as np

from wire_core.validation import ConfigError, argument, whole_number

from .bag_commands import law_file, recorded_dsp
from .recorded import RunReader
from .options import add_overwrite, outputs
from wire_recorder_node.bagfile import BagError, bag_file, bag_info, read_metadata

POSITIONS = "/wire/joint_states"   # the plant's exact positions: a simulation's bag only
READINGS = "/dsp/adc"              # what the DSP read: any bag of the contract's topics
TOPICS = (POSITIONS, "/dsp/pwm", "/controller/command")
TRIANGLE_RECORD = 60.0   # s: the most of a triangle run identify reads (15 periods of the documented 0.25 Hz one)
WRITTEN = ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping", "coulomb_friction",
           "load_coulomb_friction", "backlash", "force_constant", "load_pulley_radius")
UNITS = {"motor_mass": "kg", "load_mass": "kg", "motor_damping": "N s/m", "wire_stiffness": "N/m",
         "wire_damping": "N s/m", "coulomb_friction": "N", "load_coulomb_friction": "N", "backlash": "m",
         "resonance": "rad/s", "force_constant": "N per unit command", "load_pulley_radius": "m"}


def add_parser(commands, config_dir) -> None:
    parser = commands.add_parser("identify", help="identify the plant from a recorded experiment "
                                 "(a plant parameter file + a report)")
    parser.add_argument("bag", type=Path, help="the excitation run (wire-sim run --law identify ... --bag BAG)")
    parser.add_argument("--triangle", type=Path, help="the slow triangle run, for Coulomb friction and backlash "
                        "(default: the two-mass fit's own; from the readings it is fitted with the excitation run)")
    parser.add_argument("--out", type=Path, help="plant parameter file (default: BAG-plant.yaml next to the bag); "
                        "the report FILE.md and its PNGs next to it")
    parser.add_argument("--controllers-dir", type=Path, default=None,
                        help="where the run's law files are, instead of the controllers_dir the bag's run "
                             "description names (for a bag recorded elsewhere, without one: default the "
                             "project's config/controllers)")
    parser.add_argument("--readings", action="store_true",
                        help="identify from the DSP's readings (/dsp/adc: quantized, noisy, as hardware records "
                             "them; the output-error fit) even when the bag holds the plant's exact positions "
                             "(/wire/joint_states); without it the readings are used when the bag lacks those")
    # default None: identification.OUTPUT_ERROR_ITERATIONS (40; not imported here, the CLI starts without numba)
    parser.add_argument("--max-iterations", type=argument(whole_number, int, low=1, high=1000), default=None,
                        help="the output-error fit's iterations per stage before it is refused "
                             "(default 40)")
    add_overwrite(parser)
    parser.set_defaults(func=lambda args: run(args, config_dir()))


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
        steps = tuple(channel.resolution for channel in channels) if readings else None
        try:
            self.recording = Recording(stamps * 1e-9, applied[:, 0], position[:, 0], position[:, 1], excitation,
                                       command_delay=float(np.max(applied[:, 1])), k_t=self.plant.k_t,
                                       sensor_steps=steps)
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


def response_coefficients(params) -> np.ndarray:
    """(b1, b0, a2, a1, a0, c2) of eq. (1)-(2) for a plant (identification.COEFFICIENTS)."""
    num, den = params.transfer_function()
    return np.array([num[0], num[1], den[1], den[2], den[3], params.force_constant / params.motor_mass])


LAG_WINDOW = (-1.5 * np.pi, 0.5 * np.pi)   # rad: a measured point's phase against the model's, lag first


def measured_phase(measured: np.ndarray, model: np.ndarray) -> np.ndarray:
    """The measured points' phase (rad): the model's unwrapped phase plus each point's deviation
    from it, taken in LAG_WINDOW, -270 to +90 deg. Near the resonance the backlash makes the
    measurement lag the model by a little more than half a turn (about 190 deg on the default
    plant), which a deviation kept within +-180 deg would fold up by a whole turn; nothing here
    adds a lead beyond 90 deg. (Unwrapping the points along the frequencies instead would carry
    one noisy point's jump into every point after it.)"""
    deviation = np.angle(measured / model)
    deviation = np.where(deviation > LAG_WINDOW[1], deviation - 2.0 * np.pi, deviation)
    return np.unwrap(np.angle(model)) + deviation


def response_figure(result, truth_label: str):
    """Bode magnitude and phase of both channels (u -> y_p, u -> y_m) with the coherence: the
    measurement, the eq. (2)-structure fit, the identified plant and the paper's eq. (2)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wire_core.identification import _models
    from wire_core.plant import PlantParameters
    response = result.response
    omega = response.omega
    dense = np.geomspace(omega[0], omega[-1], 600)
    identified = f"identified plant ({result.estimator})"
    models = {identified: (response_coefficients(result.plant), "C1", "-")}
    if result.linear_fit.coefficients:       # (from readings the fit may find too little coherent response)
        models["eq. (2) structure fitted to the response"] = (np.array(list(result.linear_fit.coefficients.values())),
                                                               "C2", "--")
    models["eq. (2) as printed (paper)"] = (response_coefficients(PlantParameters.identified()), "k", ":")
    figure, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.2]})
    for column, (name, measured, coherence, channel) in enumerate((
            ("output y_p (m)", response.output, response.output_coherence, 0),
            ("motor y_m (m)", response.motor, response.motor_coherence, 1))):
        magnitude, phase, coherent = axes[0, column], axes[1, column], axes[2, column]
        magnitude.loglog(omega, np.abs(measured), ".", color="C0", markersize=4, label=f"measured ({response.estimator})")
        plant = _models(models[identified][0], 1j * omega)[channel]
        phase.semilogx(omega, np.degrees(measured_phase(measured, plant)), ".", color="C0", markersize=4)
        for label, (theta, color, style) in models.items():
            model = _models(theta, 1j * dense)[channel]
            magnitude.loglog(dense, np.abs(model), style, color=color, label=label)
            phase.semilogx(dense, np.degrees(np.unwrap(np.angle(model))), style, color=color)
        coherent.semilogx(omega, coherence, ".", color="C0", markersize=4)
        magnitude.set_title(f"command u -> {name}")
        magnitude.set_ylabel("|G| (m per unit command)")
        phase.set_ylabel("phase (deg)")
        coherent.set_ylabel("coherence")
        coherent.set_ylim(0, 1.05)
        coherent.set_xlabel("angular frequency (rad/s)")
        for axis in (magnitude, phase, coherent):
            axis.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="lower left")
    figure.suptitle(f"Frequency response of {truth_label}: measurement, fits and eq. (2)")
    figure.tight_layout()
    return figure


def paper_figure(result):
    """The paper's Figure 3 redrawn: the Bode diagram of u -> y_p (gain in dB, phase in degrees,
    rad/s on a log axis) of the measured points and the identified plant, with eq. (2) for the
    comparison, the resonance marked and the friction and backlash of section 2's sentence."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wire_core.identification import _models, resonance
    from wire_core.plant import PlantParameters
    response, plant = result.response, result.plant
    omega = response.omega
    dense = np.geomspace(10.0, 1e4, 800)
    db = lambda values: 20.0 * np.log10(np.abs(values))
    identified = _models(response_coefficients(plant), 1j * dense)[0]
    printed = _models(response_coefficients(PlantParameters.identified()), 1j * dense)[0]
    at_points = _models(response_coefficients(plant), 1j * omega)[0]
    figure, (gain, phase) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    gain.semilogx(omega, db(response.output), ".", color="C0", markersize=4, label="measured")
    gain.semilogx(dense, db(identified), "-", color="C1", label="identified 2-mass model")
    gain.semilogx(dense, db(printed), ":", color="k", label="eq. (2) as printed")
    unwrapped = np.unwrap(np.angle(identified))
    phase.semilogx(omega, np.degrees(measured_phase(response.output, at_points)), ".", color="C0", markersize=4)
    phase.semilogx(dense, np.degrees(unwrapped), "-", color="C1")
    phase.semilogx(dense, np.degrees(np.unwrap(np.angle(printed))), ":", color="k")
    peak = resonance(plant)
    for axis in (gain, phase):
        axis.axvline(peak, color="grey", linewidth=0.8, linestyle="--")
        axis.grid(True, which="both", alpha=0.3)
    gain.annotate(f"resonance {peak:.0f} rad/s", (peak, float(db(_models(response_coefficients(plant),
                  np.array([1j * peak]))[0])[0])), xytext=(12, 18), textcoords="offset points", fontsize=9)
    gain.set(ylabel="gain (dB, m per unit command)", xlim=(10.0, 1e4),
             title="Frequency response of the wire-driven system (paper's Figure 3), u -> y_p")
    phase.set(xlabel="frequency (rad/s)", ylabel="phase (deg)")
    gain.legend(fontsize=8, loc="lower left")
    friction = f"Coulomb friction {plant.coulomb_friction:.3g} N, backlash {plant.backlash * 1e3:.3g} mm"
    phase.text(0.02, 0.05, friction, transform=phase.transAxes, fontsize=9)
    figure.tight_layout()
    return figure


def friction_figure(experiment, result):
    """The triangle test: actuator force and wire stretch over time, each steady sweep's mean."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wire_core.identification import sweep_windows
    record, friction = experiment.recording, result.friction
    force = result.plant.force_constant * record.command
    stretch = (record.motor_position - record.load_position) * 1e3
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    top.plot(record.time, force, color="C0", linewidth=0.6, label="actuator force k_f u")
    bottom.plot(record.time, stretch, color="C1", linewidth=0.6, label="wire stretch y_m - y_p")
    for number, window in enumerate(sweep_windows(record, experiment.triangle)):
        t = record.time[window]
        top.plot([t[0], t[-1]], [friction.forces[number]] * 2, color="k", linewidth=2,
                 label="mean over each steady sweep" if number == 0 else None)
        bottom.plot([t[0], t[-1]], [friction.stretches[number] * 1e3] * 2, color="k", linewidth=2,
                    label="mean over each steady sweep" if number == 0 else None)
    top.set_ylabel("force (N)")
    top.set_title(f"Coulomb friction {friction.coulomb_friction:.3g} N (the force beyond damping and the load's "
                  f"friction at constant speed)")
    bottom.set_ylabel("stretch (mm)")
    bottom.set_xlabel("time (s)")
    bottom.set_title(f"backlash {friction.backlash * 1e3:.3g} mm (the jump of the stretch between sweeps, "
                     "less the load friction's share)")
    for axis in (top, bottom):
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8, loc="upper right")
    figure.tight_layout()
    return figure


def plant_document(plant, sources: list[Path]) -> str:
    lines = ["# Plant identified by wire-sim identify (docs/identification.md) from",
             *(f"#   {source}" for source in sources),
             "#   wire-sim run --params THIS_FILE",
             "wire_plant:", "  ros__parameters:"]
    for name in WRITTEN:
        lines.append(f"    {name}: {float(getattr(plant, name))!r}   # {UNITS[name]}")
    return "\n".join(lines) + "\n"


def readings_figure(experiment, result):
    """The output-error fit on the excitation record: the recorded readings (/dsp/adc) against the
    identified model's simulated readings (its positions plus the sensors' zeros, through the
    sensors' quantization), over the whole record and over 60 ms about a turn, and the residuals
    (reading - model position - zero) with the quantization step (+- half a sensor step) and the
    residuals' rms marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    record, replayed = experiment.recording, result.output_error.records[0]
    time = record.time
    # 60 ms about the sweep's turn nearest the middle (the output's 50 ms mean turns): slow there,
    # the sensors' steps show
    window = max(1, round(0.05 / record.sample_period))
    slow = np.convolve(replayed.simulated[:, 1], np.ones(window) / window, mode="valid")
    turns = np.nonzero(np.diff(np.sign(np.diff(slow))) != 0)[0] + window // 2
    middle = turns[np.argmin(np.abs(time[turns] - 0.5 * time[-1]))] if len(turns) else len(time) // 2
    zoom = np.abs(time - time[middle]) <= 0.03
    channels = ((experiment.dsp.motor_sensor, record.motor_position, 1e3, "motor position y_m", "mm"),
                (experiment.dsp.load_sensor, record.output_angle, 1e3, "output angle y", "mrad"))
    figure, axes = plt.subplots(3, 2, figsize=(12, 9), gridspec_kw={"height_ratios": [2, 2, 1.6]})
    for column, (channel, readings, scale, name, unit) in enumerate(channels):
        model = replayed.simulated[:, column] + replayed.offsets[column]
        model_readings = np.array([channel.value(channel.counts(value)) for value in model])
        whole, close, residual = axes[:, column]
        whole.plot(time, readings * scale, ".", color="C0", markersize=1, label="recorded readings (/dsp/adc)")
        whole.plot(time, model * scale, "-", color="C1", linewidth=0.7, label="identified model (replayed)")
        close.step(time[zoom], readings[zoom] * scale, where="post", color="C0", label="recorded readings")
        close.step(time[zoom], model_readings[zoom] * scale, where="post", color="C1", linestyle="--",
                   label="the model's readings (its position through the sensor)")
        close.plot(time[zoom], model[zoom] * scale, "-", color="k", linewidth=0.7, label="the model's position")
        error = (readings - model) * scale
        step = channel.resolution * scale
        residual.plot(time, error, "-", color="C2", linewidth=0.3, label="residual")
        window = max(1, round(0.02 / record.sample_period))
        residual.plot(time, np.convolve(error, np.ones(window) / window, mode="same"), "-", color="k",
                      linewidth=0.8, label="its mean over 20 ms")
        for level, style, label in ((step / 2, "--", f"+- half the sensor's {step:g} {unit} step"),
                                    (replayed.residual_rms[column] * scale, ":",
                                     f"residual rms {replayed.residual_rms[column] * scale:.3g} {unit}")):
            residual.axhline(level, color="k", linestyle=style, linewidth=0.9, label=label)
            residual.axhline(-level, color="k", linestyle=style, linewidth=0.9)
        whole.set_title(f"{name}: recorded against the identified model")
        close.set_title(f"{name} at the turn at {time[middle]:.3g} s: the sensor's {step:g} {unit} steps")
        residual.set_title(f"residual: reading - model ({unit})")
        whole.set_ylabel(unit)
        close.set_ylabel(unit)
        residual.set_ylabel(unit)
        residual.set_xlabel("time (s)")
        for axis in (whole, close, residual):
            axis.grid(True, alpha=0.3)
            axis.legend(fontsize=7, loc="best")
    figure.suptitle(f"Output-error fit on the DSP's readings of {experiment.file.parent.name}")
    figure.tight_layout()
    return figure


def report(result, experiment, triangle, out: Path, figures: dict) -> str:
    from wire_core.identification import resonance
    from wire_core.plant import PlantParameters
    plant, recorded = result.plant, experiment.plant
    errors = result.standard_errors
    fit = result.output_error
    naive = fit.naive_errors if fit is not None else {}
    rows = []
    for name in (*WRITTEN[:8], "resonance"):
        value = resonance(plant) if name == "resonance" else getattr(plant, name)
        run = resonance(recorded) if name == "resonance" else getattr(recorded, name)
        paper = resonance(PlantParameters.identified()) if name == "resonance" else getattr(PlantParameters.identified(), name)
        error = errors.get(name, math.nan)
        also = f" {naive[name]:.2g} |" if fit is not None else ""
        rows.append(f"| {name} | {UNITS[name]} | {value:.5g} | {error:.2g} |{also} {run:.5g} | "
                    f"{100 * (value / run - 1) if run else math.nan:+.2f} % | {paper:.5g} |")
    linear = result.linear_fit
    record = experiment.recording
    def of(run) -> str:
        return f" of the bag's {run.recorded:g} s: {run.bound}" if run.cut else ""
    source = (f"From the excitation run `{experiment.file.parent}` (law `{experiment.law_name}`, "
              f"{record.duration:g} s{of(experiment)}, {len(record.time)} ticks)"
              + (f" and the triangle run `{triangle.file.parent}` ({triangle.recording.duration:g} s{of(triangle)})."
                 if triangle
                 else "." if fit is not None else "; no triangle run: friction and backlash are the two-mass fit's."))
    if fit is not None:
        steps = record.sensor_steps
        estimator = [f"Estimator: **output error on the DSP's readings** (/dsp/adc: motor steps {steps[0] * 1e3:g} mm, "
                     f"output steps {steps[1] * 1e3:g} mrad), the compiled plant replaying the applied command "
                     f"(/dsp/pwm){' of both runs together' if triangle else ''}, started from a guess of the "
                     f"records' own; {fit.iterations} iterations, {fit.simulations} replays"
                     + (" (the bag's /wire/joint_states, the simulator's exact positions, were not used)."
                        if has_positions(experiment.file) else " (the bag holds no /wire/joint_states).")]
        header = ["| parameter | unit | identified | standard error | naive | recorded run's plant | difference | eq. (2) |",
                  "|---|---|---|---|---|---|---|---|"]
        note = ("Standard errors: block sandwich over 0.1 s blocks of the output-error fit's residuals (they stay "
                "correlated where a quantized reading moves slowly); naive: (J^T J)^-1 s^2. The recorded run's plant "
                "is what the bag says the simulation ran on (on hardware: unknown).")
        start = fit.start
        started = ("Started from: " + ", ".join(f"{name} {getattr(start, name):.4g} {UNITS[name]}" for name in WRITTEN[:8])
                   + f" (resonance {resonance(start):.4g} rad/s): the rigid-body fit of the low-passed readings and the "
                   "best of a grid of resonances, mass splits and wire dampings.")
        residuals = ["## The readings against the identified model", "", f"![readings]({figures['readings']})", "",
                     "| run | channel | residual rms | readings' noise (third differences) | quantization alone (step/sqrt 12) |",
                     "|---|---|---|---|---|"]
        for run_name, replayed in zip(("excitation", "triangle"), fit.records):
            for column, (label, scale, unit) in enumerate((("motor", 1e3, "mm"), ("output", 1e3, "mrad"))):
                residuals.append(f"| {run_name} | {label} | {replayed.residual_rms[column] * scale:.4g} {unit} | "
                                 f"{replayed.noise_floor[column] * scale:.4g} {unit} | "
                                 f"{steps[column] * scale / math.sqrt(12):.4g} {unit} |")
        estimator += ["", started]
        residuals.append("")
    else:
        estimator = ["Estimator: **the two-mass fit on the plant's exact positions** (/wire/joint_states, which only "
                     "a simulation publishes; `--readings` identifies from the DSP's readings instead)."]
        header = ["| parameter | unit | identified | standard error | recorded run's plant | difference | eq. (2) |",
                  "|---|---|---|---|---|---|---|"]
        note = ("Standard errors: block bootstrap of the two-mass fit; friction and backlash: spread over the "
                "triangle's sweeps. The recorded run's plant is what the bag says the simulation ran on "
                "(on hardware: unknown).")
        residuals = []
    lines = [f"# Identified plant: {out.name}", "", source, "", *estimator, "",
             "k_f is the free scale (docs/plant-model.md): the recorded plant's "
             f"{plant.force_constant:g} N per unit command.", "",
             *header, *rows, "", note, "", *residuals,
             f"## Frequency response ({result.response.estimator}, {result.response.averages} averages)", "",
             f"![frequency response]({figures['response']})", "",
             "The eq. (2)-structure fit to the response alone: "
             + (", ".join(f"{n} {getattr(linear.parameters, n):.4g} +- {linear.standard_errors[n]:.2g} {UNITS[n]}"
                          for n in WRITTEN[:5])
                + f", resonance {resonance(linear.parameters):.4g} +- {linear.standard_errors['resonance']:.2g} rad/s"
                if linear.parameters else linear.problem)
             + f" (chi^2 per degree of freedom {linear.chi_square:.3g}). Coulomb friction and the backlash bias it "
             f"on the load side; the plant written is the {result.estimator} fit's.", "",
             "## The paper's Figure 3, redrawn", "", f"![Figure 3]({figures['figure3']})", ""]
    if result.friction is not None:
        lines += ["## Friction and backlash (triangle run)", "", f"![friction and backlash]({figures['friction']})", "",
                  "| sweep | motor speed (mm/s) | mean force (N) | mean stretch (mm) |", "|---|---|---|---|",
                  *(f"| {i + 1} | {1e3 * v:.4g} | {f:.4g} | {1e3 * s:.4g} |" for i, (v, f, s) in enumerate(
                      zip(result.friction.speeds, result.friction.forces, result.friction.stretches))), ""]
    return "\n".join(lines)


def default_plant_file(bag) -> Path:
    """BAG-plant.yaml beside a bag folder, NAME-plant.yaml beside a lone file NAME.mcap."""
    file = bag_file(bag).absolute()
    if Path(bag).is_file():
        return file.with_name(f"{file.stem}-plant.yaml")
    return file.parent.with_name(f"{file.parent.name}-plant.yaml")


def run(args, config: Path) -> int:
    from wire_core import identification
    progress = sys.stderr.isatty()
    readings = args.readings or not has_positions(args.bag)
    files = outputs(args)   # claimed before the bags are read: a target that exists is refused at once
    out = files.file("--out", args.out or default_plant_file(args.bag))
    if out.suffix == ".md":
        raise ConfigError(f"--out: {out}: name the plant parameter file (.yaml); its report goes next to it as .md")
    roles = ("response", "figure3") + (("readings",) if readings else ("friction",) if args.triangle else ())
    figures = {role: files.file("--out", out.with_name(f"{out.stem}-{role}.png")) for role in roles}
    report_file = files.file("--out", out.with_suffix(".md"))
    experiment = Experiment(args.bag, config, progress, args.controllers_dir, readings)
    triangle = (Experiment(args.triangle, config, progress, args.controllers_dir, readings, "triangle", args.bag)
                if args.triangle else None)
    for run_read in (experiment, triangle):
        if run_read is not None and run_read.cut:
            print(f"wire-sim identify: {run_read.file.parent}: read the {run_read.role} run's first "
                  f"{run_read.recording.duration:g} s of {run_read.recorded:g} s ({run_read.bound})", file=sys.stderr)
    estimator = "output error on the DSP's readings" if readings else "the two-mass fit on the plant's positions"
    if progress:
        print(f"wire-sim identify: identifying {experiment.recording.duration:g} s"
              + (f" and {triangle.recording.duration:g} s" if triangle else "") + f" of record ({estimator})",
              file=sys.stderr)
    options = {} if args.max_iterations is None else {"max_iterations": args.max_iterations}
    try:
        result = identification.identify(experiment.recording, experiment.law.signal,
                                         triangle.recording if triangle else None,
                                         triangle.triangle if triangle else None, sweep=experiment.triangle,
                                         force_constant=experiment.plant.force_constant, base=experiment.plant,
                                         **options)
    except ConfigError as error:
        raise BagError(f"{experiment.file.parent}: {str(error).removeprefix('identification: ')}") from None
    sources = [run.file.parent.absolute() for run in (experiment, triangle) if run is not None]
    written = {out: plant_document(result.plant, sources),
               report_file: report(result, experiment, triangle, out, {role: path.name for role, path in figures.items()}),
               figures["response"]: response_figure(result, experiment.file.parent.name),
               figures["figure3"]: paper_figure(result)}
    if "friction" in figures:
        written[figures["friction"]] = friction_figure(triangle, result)
    if "readings" in figures:
        written[figures["readings"]] = readings_figure(experiment, result)
    with files:
        for path, content in written.items():
            files.write(path, content, **({} if isinstance(content, str) else {"dpi": 110}))
    print(f"wrote {out} (resonance {identification.resonance(result.plant):.2f} rad/s; {estimator}), {report_file}, "
          + ", ".join(str(path) for path in written if path.suffix == ".png"))
    return 0
