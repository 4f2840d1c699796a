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

import math
from pathlib import Path
import sys

import numpy as np

from wire_core.validation import ConfigError, argument, whole_number

from .options import InputPath, add_overwrite, outputs
from wire_recorder_node.bagfile import BagError, beside_bag

WRITTEN = ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping", "coulomb_friction",
           "load_coulomb_friction", "backlash", "force_constant", "load_pulley_radius")
UNITS = {"motor_mass": "kg", "load_mass": "kg", "motor_damping": "N s/m", "wire_stiffness": "N/m",
         "wire_damping": "N s/m", "coulomb_friction": "N", "load_coulomb_friction": "N", "backlash": "m",
         "resonance": "rad/s", "force_constant": "N per unit command", "load_pulley_radius": "m"}


def add_parser(commands, config_dir) -> None:
    parser = commands.add_parser("identify", help="identify the plant from a recorded experiment "
                                 "(a plant parameter file + a report)")
    parser.add_argument("bag", type=InputPath, help="the excitation run (wire-sim run --law identify ... --bag BAG)")
    parser.add_argument("--triangle", type=InputPath, help="the slow triangle run, for Coulomb friction and backlash "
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
    # default None: identification.OUTPUT_ERROR_ITERATIONS (60; not imported here, the CLI starts without numba)
    parser.add_argument("--max-iterations", type=argument(whole_number, int, low=1, high=1000), default=None,
                        help="the output-error fit's iterations per stage (default 60): the final stage is "
                             "refused after them")
    add_overwrite(parser)
    parser.set_defaults(func=lambda args: run(args, config_dir()))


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


def sensor_paragraph(result, fit) -> str:
    """What the readings' fit did with the sensors' imperfections: the zero offsets estimated, the
    gains not identifiable, the outliers left out."""
    offsets = "; ".join(f"{run} run: motor {replayed.offsets[0] * 1e3:+.4g} mm, output {replayed.offsets[1] * 1e3:+.4g} mrad"
                        for run, replayed in zip(("excitation", "triangle"), fit.records))
    counts = "; ".join(f"{run} run: {motor} motor, {output} output" for run, (motor, output) in result.outliers.items())
    from wire_core.identification.output_error import DRIFT_KNOTS
    drifting = any(replayed.zeros is not None for replayed in fit.records)
    return ("Sensors. Their **zero offsets are estimated** with the plant, each channel's per run (" + offsets + (
            "; on average: the readings drift, and the zeros were fitted as piecewise-linear functions of time, "
            f"knots {DRIFT_KNOTS:g} s apart, which leaves the slowest part of the replay out of the fit" if drifting
            else "") + "). "
            "Their **gains are not identifiable** from these records against the force constant k_f, which is fixed: "
            "a gain error g common to both sensors scales M, L, k_a, k_j and d_j by 1/(1 + g) and the backlash by "
            "(1 + g), and leaves F_c and the resonance; calibrate the sensors against a known displacement (1 % of "
            "gain error is 1 % on those parameters). **Wild readings** (outliers: a reading further from the median of "
            "its neighbours than 8 robust standard deviations and 3 steps) are left out before the fits, each replaced "
            "by the line between its neighbours: " + (counts or "none") + ".")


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
    figure, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.2]}, layout="constrained")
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
    figure, (gain, phase) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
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
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, layout="constrained")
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
    dsp = experiment.dsp
    models = [replayed.simulated[:, column] + (replayed.offsets[column] if replayed.zeros is None
                                               else replayed.zeros[:, column]) for column in (0, 1)]
    quantized = dsp.replace(motor_sensor=dsp.motor_sensor.exact(), load_sensor=dsp.load_sensor.exact()).readings(*models)
    channels = ((dsp.motor_sensor, record.motor_position, 1e3, "motor position y_m", "mm"),
                (dsp.load_sensor, record.output_angle, 1e3, "output angle y", "mrad"))
    figure, axes = plt.subplots(3, 2, figsize=(12, 9), gridspec_kw={"height_ratios": [2, 2, 1.6]}, layout="constrained")
    for column, (channel, readings, scale, name, unit) in enumerate(channels):
        model, model_readings = models[column], quantized[column]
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
            axis.legend(fontsize=7, loc="upper right")
    figure.suptitle(f"Output-error fit on the DSP's readings of {experiment.file.parent.name}")
    return figure


def report(result, experiment, triangle, out: Path, figures: dict) -> str:
    from .experiment import has_positions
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
        estimator += ["", started, "", sensor_paragraph(result, fit)]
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


def run(args, config: Path) -> int:
    from wire_core import identification
    from .experiment import Experiment, has_positions
    progress = sys.stderr.isatty()
    readings = args.readings or not has_positions(args.bag)
    files = outputs(args)   # claimed before the bags are read: a target that exists is refused at once
    out = files.file("--out", args.out or beside_bag(args.bag, "-plant.yaml"))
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
