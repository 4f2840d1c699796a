"""wire_sim: the testbed offline, from Python (a notebook, a script, a study).

The functions here are what ``wire-sim compare``, ``sweep``, ``design`` and ``bag`` do, without
the command line: build a plant, load a law, run the closed loop on the nonlinear plant with the
DSP's quantized I/O, read the trace as numpy arrays, analyse the loop on the linear plant, sweep
plant parameters, design the H-infinity controller, read a recorded bag. Everything is in SI
units (rad, m, s, N); the command u is normalized (1 = 17 N).

>>> import wire_sim as ws
>>> run = ws.simulate(ws.law("hinf"), ws.reference("square"), duration=4.0)
>>> round(run.metrics["steady_state_error"], 4) < 0.01
True

The physics and the laws are ``wire_core``'s (no ROS); the graph runs the same core, so a run
here equals the graph's run of the same parameters sample for sample (docs/contract.md).
"""

from dataclasses import dataclass, fields
import hashlib
from pathlib import Path

import numpy as np

from wire_core.laws import ControlLaw, build_law, load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import ConfigError

__all__ = ["plant", "law", "coefficient_file", "reference", "simulate", "Run", "linear_loop", "sweep", "Sweep",
           "design_hinf", "HinfDesign", "read_bag", "ConfigError"]

DEFAULT_VARY = "kj=-30%:+30%,friction=0:12,backlash=0:0.001"
SWEEP_CHUNK = 20  # runs per task of a sweep


def plant(file=None, **changes) -> PlantParameters:
    """The 2-mass plant (paper eqs. 1-2, Table 1, section 2.2's friction and backlash).

    Parameters
    ----------
    file : str or Path, optional
        A ROS parameter file with a ``wire_plant: ros__parameters:`` section (as ``wire-sim
        identify`` writes); its 2-mass fields replace the defaults, as ``wire-sim run --params``
        runs it.
    **changes
        Fields of ``wire_core.plant.PlantParameters`` to change, e.g. ``wire_stiffness=4200.0``
        (N/m), ``coulomb_friction=3.0`` (N), ``backlash=0.5e-3`` (m).

    Returns
    -------
    PlantParameters
        Validated against ``wire_core.plant.RANGES``; the default is eq. (2) inverted.

    Raises
    ------
    ConfigError
        One line naming the file or the field and the reason.
    """
    from wire_bringup.parameter_files import plant_file
    unknown = sorted(set(changes) - {f.name for f in fields(PlantParameters)})
    if unknown:
        raise ConfigError(f"{unknown[0]}: not a plant parameter (expected one of "
                          f"{', '.join(f.name for f in fields(PlantParameters))})")
    base = plant_file(file) if file is not None else PlantParameters.identified()
    return base.replace(**changes)


def law(source, controllers_dir=None) -> ControlLaw:
    """A configured control law (ros2_control's *configure*: every coefficient validated).

    Parameters
    ----------
    source : str, Path or dict
        A law's name (``"pd"``, ``"observer"``, ``"smc"``, ``"hinf"``, ``"hinf_paper"``,
        ``"identify"``: the coefficient file ``NAME.yaml`` of ``controllers_dir``), the path of a
        coefficient file, or a coefficient document as a mapping (``law``, ``sample_period``,
        ``coefficients``).
    controllers_dir : str or Path, optional
        Folder of coefficient files (default: the project's ``config/controllers``).

    Returns
    -------
    ControlLaw
        Its ``form`` (``LawForm``) is the discrete system the compiled loop runs.
    """
    if isinstance(source, dict):
        return build_law(source)
    path = Path(source)
    return load_law_file(path if path.suffix in (".yaml", ".yml") else coefficient_file(source, controllers_dir))


def coefficient_file(name: str, controllers_dir=None, argument: str = "law") -> Path:
    """The coefficient file ``NAME.yaml`` of ``controllers_dir`` (default the project's
    ``config/controllers``); ConfigError "ARGUMENT: no coefficient file PATH for law 'NAME'"."""
    from wire_graph.parameters import config_dir
    path = Path(controllers_dir or config_dir() / "controllers") / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"{argument}: no coefficient file {path} for law {name!r}")
    return path


def reference(shape: str = "square", frequency: float = 0.5, amplitude: float = 0.5,
              offset: float = 0.5) -> Reference:
    """The reference r(t) (rad): the paper's experiments are ``square`` and ``sine`` at 0.5 Hz,
    1 rad wide (offset 0.5, amplitude 0.5); also ``step`` and ``triangle``.

    Returns
    -------
    Reference
        Validated: offset +- amplitude within the load sensor's range, frequency below Nyquist.
    """
    return Reference(shape, frequency, amplitude, offset)


@dataclass
class Run:
    """One closed-loop run: the law's name, the reference, the plant and the trace.

    Attributes
    ----------
    law : str
        The law's name (a recorded run's first law).
    reference : Reference
        The reference the run followed.
    plant : PlantParameters
        The plant it ran on.
    trace : wire_core.simulation.Trace
        One row per plant tick (200 us): ``time`` (s), ``motor_position`` (m), ``load_angle``
        (rad, the output y), ``motor_velocity`` (m/s), ``load_rate`` (rad/s), ``motor_force``
        (N), ``load_torque`` (N m), ``reference`` (rad), ``command`` (u, normalized).
    """

    law: str
    reference: Reference
    plant: PlantParameters
    trace: object

    @property
    def time(self) -> np.ndarray:
        """Simulated time of each tick (s)."""
        return self.trace.time

    @property
    def output(self) -> np.ndarray:
        """The output angle y (rad), what the laws control."""
        return self.trace.load_angle

    @property
    def error(self) -> np.ndarray:
        """The tracking error r - y (rad)."""
        return self.trace.reference - self.trace.load_angle

    @property
    def metrics(self) -> dict:
        """``stable``, ``tracks`` and, when stable, ``rms_error``, ``max_abs_error``,
        ``overshoot_percent``, ``settling_time`` (2 %), ``steady_state_error`` (rad) and
        ``hf_command_rms`` (command content above 100 Hz): ``wire_core.sweep.run_metrics``."""
        from wire_core.sweep import run_metrics
        return run_metrics(self.trace, self.reference)

    def arrays(self) -> dict:
        """The trace's columns, {name: numpy array}."""
        return {f.name: getattr(self.trace, f.name) for f in fields(self.trace)}

    def dataframe(self):
        """The trace as a pandas DataFrame indexed by time (s); needs pandas."""
        try:
            import pandas
        except ImportError:
            raise ImportError("Run.dataframe needs pandas (pip install pandas); Run.arrays() gives numpy arrays")
        columns = self.arrays()
        return pandas.DataFrame(columns, index=pandas.Index(columns.pop("time"), name="time"))


def simulate(control_law, reference=None, duration: float = 4.0, plant=None, dsp=None) -> Run:
    """The closed loop on the nonlinear plant, compiled in one piece (``wire_core.closed_loop``);
    a law with a Python update only (a plug-in without a LawForm, docs/plugins.md) step by step,
    with the same samples, slower.

    Parameters
    ----------
    control_law : ControlLaw or str
        A law (``law()``) or its name.
    reference : Reference, optional
        Default: the paper's 0.5 Hz square wave from 0 to 1 rad.
    duration : float
        Simulated seconds (ticks of 200 us).
    plant : PlantParameters, str or Path, optional
        The plant or a plant parameter file (``plant(file)``); default ``plant()``.
    dsp : wire_core.dsp.DspConfig, optional
        The DSP emulation (14-bit ADC, 12-bit DAC, PWM + SIGN, delays); default the paper's.

    Returns
    -------
    Run
    """
    from wire_core.experiment import offline_run
    from wire_core.validation import positive
    positive("duration", duration)
    control_law = law(control_law) if isinstance(control_law, str) else control_law
    reference = reference or Reference("square")
    if isinstance(plant, (str, Path)):
        from wire_bringup.parameter_files import plant_file
        plant = plant_file(plant)
    plant = plant or PlantParameters.identified()
    return Run(control_law.name, reference, plant, offline_run(control_law, reference, duration, plant, dsp))


def linear_loop(control_law, plant=None):
    """The law's loop on the linear plant of eq. (1), sampled as the DSP samples it.

    Returns
    -------
    wire_core.experiment.LoopAnalysis
        ``pole_radius`` (largest closed-loop |z|), ``gain_margin_db``, ``phase_margin_deg``,
        ``crossover`` (rad/s), ``stable``.
    """
    from wire_core.experiment import linear_loop as analyse
    control_law = law(control_law) if isinstance(control_law, str) else control_law
    return analyse(control_law, plant)


@dataclass
class Sweep:
    """A Monte Carlo sweep's data.

    Attributes
    ----------
    variations : list of wire_core.sweep.Variation
        The varied parameters, uniform on [low, high] (SI).
    samples : numpy.ndarray
        (n, len(variations)): the plants' varied values, the same for every law.
    tolerance : float
        The steady-state error (rad) up to which a stable run tracks.
    runs : dict
        {law: [findings and metrics of each plant]} (``Run.metrics``'s keys).
    summary : dict
        {law: {"runs", "stable", "tracks", metric: {"n", "p5", "p50", "p95"}}}.
    """

    variations: list
    samples: np.ndarray
    tolerance: float
    runs: dict
    summary: dict


def sweep(laws, vary=DEFAULT_VARY, n: int = 100, seed: int = 0, duration: float = 4.0, shape: str = "square",
          tolerance: float | None = None, workers: int | None = None, dask: str | None = None,
          progress=None, controllers_dir=None) -> Sweep:
    """Robustness of laws over random plants (``wire_core.sweep``), in chunks on a process pool.

    Parameters
    ----------
    laws : list of str, or str
        Law names (or "pd,hinf"): coefficient files ``NAME.yaml`` of ``controllers_dir`` (default
        the project's ``config/controllers``); each must run compiled (a LawForm).
    vary : str or dict
        ``"kj=-30%:+30%,friction=0:12"`` (relative or absolute SI bounds) or
        ``{"wire_stiffness": (4000.0, 8000.0)}``.
    n, seed : int
        Plants per law and the seed they are drawn with.
    duration : float
        Simulated seconds per run.
    shape : str
        Reference shape of the paper's 0.5 Hz, 1 rad wave.
    tolerance : float, optional
        A stable run *tracks* when its steady-state error is at most this (rad; default 0.05).
    workers : int, optional
        Local processes (default one per core); 1 runs the chunks in this process. A script
        that uses more needs its work under ``if __name__ == "__main__":`` (the pool spawns).
    dask : str, optional
        Address of a Dask scheduler to run the chunks on instead.
    progress : callable, optional
        ``progress(runs_done, runs_in_all)``: once when every input is checked, then after each
        chunk of runs.

    Returns
    -------
    Sweep

    Raises
    ------
    ConfigError
        Before any run, one line naming the argument as the ``wire-sim sweep`` option of the
        same name (``--vary: ...``, ``--laws: ...``).
    """
    from wire_core.sweep import TOLERANCE, draw_samples, parse_variations, plants, summarize
    from wire_core.validation import positive, read_yaml
    Reference(shape=shape)     # a bad shape is refused in one line before any work
    if not duration > 0.0:
        raise ConfigError(f"--duration: must be > 0 (got {duration})")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers: must be >= 1 (got {workers})")
    base = PlantParameters.identified()
    laws = [name for name in laws.split(",") if name] if isinstance(laws, str) else list(laws)
    text = vary if isinstance(vary, str) else ",".join(f"{name}={float(low)!r}:{float(high)!r}"
                                                       for name, (low, high) in vary.items())
    variations = parse_variations(text, base)
    tolerance = TOLERANCE if tolerance is None else positive("--tolerance", tolerance)
    documents = {}
    for name in laws:
        path = coefficient_file(name, controllers_dir, "--laws")
        if not load_law_file(path).compiled:    # refuse a bad file or law before any work starts
            raise ConfigError(f"--laws: law {name!r} has a Python update: a sweep runs compiled laws only "
                              "(docs/plugins.md)")
        documents[name] = read_yaml(path)
    samples = draw_samples(variations, n, seed)
    plant_dicts = plants(base, variations, samples)
    tasks = [(name, documents[name], {"shape": shape}, duration, plant_dicts[start:start + SWEEP_CHUNK], tolerance)
             for name in laws for start in range(0, len(plant_dicts), SWEEP_CHUNK)]
    per_task, done = {}, 0
    if progress:
        progress(0, len(laws) * len(plant_dicts))
    for index, results in _run_chunks(tasks, workers, dask):
        per_task[index] = results
        done += len(results)
        if progress:
            progress(done, len(laws) * len(plant_dicts))
    runs = {name: [] for name in laws}
    for index, task in enumerate(tasks):
        runs[task[0]].extend(per_task[index])
    return Sweep(variations, samples, tolerance, runs, {name: summarize(runs[name]) for name in laws})


def _init_worker():
    import numba
    numba.set_num_threads(1)   # one process per core already


def _run_chunks(tasks, workers, address):
    """Evaluate (law, chunk...) tasks with ``wire_core.sweep.evaluate_chunk`` on a local process
    pool or a Dask scheduler; yields (task index, results) as they finish."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context
    import os
    from wire_core.sweep import evaluate_chunk
    if workers == 1 and not address:
        for index, task in enumerate(tasks):
            yield index, evaluate_chunk(*task[1:])
        return
    if address:
        from distributed import Client, as_completed as dask_completed
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as error:
            raise ConfigError(f"--dask: cannot reach the scheduler at {address} ({error})") from None
        with client:
            futures = [client.submit(evaluate_chunk, *task[1:], pure=False) for task in tasks]
            index = {future.key: i for i, future in enumerate(futures)}
            for future in dask_completed(futures):
                yield index[future.key], future.result()
        return
    # spawn, not fork: a forked child of a process that runs DDS threads can hang
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=get_context("spawn"),
                             initializer=_init_worker) as pool:
        futures = {pool.submit(evaluate_chunk, *task[1:]): i for i, task in enumerate(tasks)}
        for future in as_completed(futures):
            yield futures[future], future.result()


@dataclass
class HinfDesign:
    """A section-4 H-infinity design (``wire_core.hinf.design``).

    Attributes
    ----------
    result : wire_core.hinf.DesignResult
        gamma, the full-order and reduced controllers, the discrete one, the loop analysis.
    document : dict
        The lti coefficient file, with its provenance.
    source : str
        What was designed on: the design file, and the plant's file when one was given.
    """

    result: object
    document: dict
    source: str

    @property
    def header(self) -> str:
        """The coefficient file's comment header."""
        from wire_core.hinf_files import HEADER
        return HEADER.format(source=self.source)

    @property
    def gamma(self) -> float:
        """The achieved H-infinity norm; below 1 the specification (4) holds."""
        return self.result.gamma

    def law(self) -> ControlLaw:
        """The designed controller as a law (lti), ready for ``simulate``."""
        return build_law(self.document)

    def write(self, path) -> Path:
        """Write the coefficient file (deterministic YAML) and return its path."""
        from wire_core.hinf_files import write_document
        return write_document(self.document, path, self.header)


def design_hinf(plant=None, weights=None, **changes) -> HinfDesign:
    """Run the H-infinity mixed-sensitivity design of section 4 (eqs. 4-21).

    Parameters
    ----------
    plant : str, Path or PlantParameters, optional
        The plant designed on: a plant parameter file (its provenance records the file and its
        sha256) or parameters; default the design file's eq. (2).
    weights : str or Path, optional
        Design inputs (default the project's ``config/design/hinf.yaml``).
    **changes
        Fields of ``wire_core.hinf.DesignInputs`` to change, e.g. ``rho=3000.0``,
        ``control_weight=1e-3``.

    Returns
    -------
    HinfDesign
    """
    from wire_core import hinf
    from wire_core.hinf_files import controller_document
    from wire_graph.parameters import config_dir
    weights = Path(weights) if weights is not None else config_dir() / "design" / "hinf.yaml"
    hinf.load_design(weights, **changes)     # every change checked as the file's values are
    source, plant_source = label(weights), None
    if plant is not None:
        from wire_bringup.parameter_files import plant_file
        parameters = plant if isinstance(plant, PlantParameters) else plant_file(Path(plant))
        plant_source = {"parameters": {name: float(value) for name, value in vars(parameters).items()}}
        where = "the given 2-mass parameters"
        if not isinstance(plant, PlantParameters):
            where = label(Path(plant))
            plant_source = {"file": where, "sha256": hashlib.sha256(Path(plant).read_bytes()).hexdigest(),
                            **plant_source}
        numerator, denominator = parameters.transfer_function()
        changes = {"plant_numerator": tuple(float(c) for c in numerator),
                   "plant_denominator": tuple(float(c) for c in denominator), "output_gain": parameters.k_t,
                   **changes}
        source = f"{source} on the plant of {where}"
    try:
        result = hinf.design(hinf.load_design(weights, **changes))
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    return HinfDesign(result, controller_document(result, label(weights), plant_source), source)


def label(path: Path) -> str:
    """A path as provenance records it: relative to the repository root inside it, else absolute."""
    from wire_graph.parameters import config_dir
    try:
        return path.resolve().relative_to(config_dir().parent).as_posix()
    except ValueError:
        return str(path.resolve())


def read_bag(path) -> Run:
    """A run recorded by ``wire-sim run --bag`` (either graph, or any bag of the contract's
    topics), read as a Run: the ticks the loop answered (a stopped run's last state, published
    before its command came, is left out, as in the run's summary), commands held between samples.

    Parameters
    ----------
    path : str or Path
        The bag folder (metadata.yaml read with rosbag2's rules) or its .mcap file.

    Returns
    -------
    Run
        ``law`` is the first law of the run. The reference and the plant are the run
        description's; a bag without one (recorded elsewhere) gets the paper's square wave and
        the default plant, which ``Run.metrics`` then assumes.

    Raises
    ------
    wire_recorder_node.errors.BagError
        One line naming the file and what is wrong with it.
    """
    import json
    from wire_bringup.bag_commands import read_run
    from wire_recorder_node.bagfile import bag_file, read_metadata
    from wire_core.simulation import Trace
    recorded = read_run(path, with_dsp=True)
    description = read_metadata(bag_file(path))
    run_reference = (Reference(**json.loads(description["reference"])) if "reference" in description
                     else Reference("square"))
    recorded_plant = json.loads(description.get("parameters", "{}")).get("plant", {})
    last_answered = max(recorded["pwm"], default=None)
    states = [state for state in recorded["states"] if last_answered is None or state[0] <= last_answered]
    first = next(iter(recorded["commands"].values()), (0.0, 0.0, ""))
    return Run(first[2], run_reference, PlantParameters.with_fields(recorded_plant),
               Trace.from_messages(states, recorded["commands"]))
