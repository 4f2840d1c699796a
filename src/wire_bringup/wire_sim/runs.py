"""Running the closed loop offline, analysing it on the linear plant, reading a recorded run."""

from dataclasses import dataclass, fields

import numpy as np

from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import duration as checked_duration, filesystem_path, instance

from .models import as_law, as_plant, as_reference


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


def simulate(control_law, reference=None, duration: float = 4.0, plant=None, dsp=None,
             precision: str = "double") -> Run:
    """The closed loop on the nonlinear plant, compiled in one piece (``wire_core.closed_loop``);
    a law with a Python update only (a plug-in without a LawForm, docs/plugins.md, or a law run
    as its generated C, ``generated_law``) step by step, with the same samples, slower.

    Parameters
    ----------
    control_law : ControlLaw or str
        A law (``law()``) or its name.
    reference : Reference or str, optional
        A reference (``reference()``) or a shape's name; default: the paper's 0.5 Hz square wave
        from 0 to 1 rad.
    duration : float
        Simulated seconds (ticks of 200 us): at least one tick, at most an hour (the trace is kept
        in memory).
    plant : PlantParameters, str or Path, optional
        The plant or a plant parameter file (``plant(file)``); default ``plant()``.
    dsp : wire_core.dsp.DspConfig, optional
        The DSP emulation (14-bit ADC, 12-bit DAC, PWM + SIGN, delays); default the paper's.
    precision : str
        The law's arithmetic in the compiled loop: ``"double"``, or ``"float"``, the TMS320C30's
        32-bit floating point (its measurements, state and command rounded to float32; the plant
        stays in double). A law with a Python update runs in double (its generated C in float:
        ``generated_law(law, "float")``).

    Returns
    -------
    Run
    """
    from wire_core.dsp import DspConfig
    from wire_core.experiment import offline_run
    duration = checked_duration("duration", duration)
    control_law, reference, plant = as_law(control_law), as_reference(reference), as_plant(plant)
    if dsp is not None:
        instance("dsp", dsp, DspConfig, "a wire_core.dsp.DspConfig or None")
    return Run(control_law.name, reference, plant,
               offline_run(control_law, reference, duration, plant, dsp, precision=precision))


def linear_loop(control_law, plant=None):
    """The law's loop on the linear plant of eq. (1), sampled as the DSP samples it.

    Returns
    -------
    wire_core.experiment.LoopAnalysis
        ``pole_radius`` (largest closed-loop |z|), ``gain_margin_db``, ``phase_margin_deg``,
        ``crossover`` (rad/s), ``stable``.
    """
    from wire_core.experiment import linear_loop as analyse
    return analyse(as_law(control_law), as_plant(plant))


def read_bag(path) -> Run:
    """A run recorded by ``wire-sim run --bag`` (either graph, or any bag of the contract's
    topics), read as a Run: the ticks the loop answered (a stopped run's last state, published
    before its command came, is left out, as in the run's summary), commands held between samples.

    Parameters
    ----------
    path : str or Path
        The bag folder (metadata.yaml read with rosbag2's rules; a split bag's files read as one)
        or its .mcap file. Read in one pass into the Run's arrays, allocated once.

    Returns
    -------
    Run
        ``law`` is the first law of the run. The reference and the plant are the run
        description's; a bag without one (recorded elsewhere) gets the paper's square wave and
        the default plant, which ``Run.metrics`` then assumes.

    Raises
    ------
    ConfigError
        One line naming the file and what is wrong with it (a
        ``wire_recorder_node.errors.BagError``, a ConfigError of bags).
    """
    import json
    from wire_bringup.recorded import read_ticks
    from wire_core.simulation import Trace
    from wire_recorder_node.bagfile import bag_file, read_metadata
    filesystem_path("path", path)
    recorded = read_ticks(path, progress="read_bag")
    description = read_metadata(bag_file(path))
    run_reference = (Reference(**json.loads(description["reference"])) if "reference" in description
                     else Reference("square"))
    recorded_plant = json.loads(description.get("parameters", "{}")).get("plant", {})
    trace = recorded.trace
    if recorded.last_pwm is not None:   # the ticks the loop answered: stamped at or before the last PWM
        answered = int(np.searchsorted(trace.time, recorded.last_pwm * 1e-9, side="right"))
        trace = Trace(*(getattr(trace, spec.name)[:answered] for spec in fields(Trace)))
    first = next(iter(recorded.switches()), (0.0, ""))
    return Run(first[1], run_reference, PlantParameters.with_fields(recorded_plant), trace)
