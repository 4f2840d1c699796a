"""Each law under each injected fault (faults.py), offline: docs/faults.md and docs/faults.png.

The runs use the step-by-step loop (``simulation.simulate``), the one with fault injection, on
the default plant and the paper's 0.5 Hz square wave, each law at its own sample period.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controller import Controller
from .dsp import Dsp, DspConfig
from .experiment import DIVERGED, TICK
from .faults import DspFaults, PlantFaults
from .laws import load_law_file
from .plant import PlantParameters, WirePlant
from .reference import Reference
from .report import in_parallel
from .simulation import simulate
from .sweep import DRIFT_TAIL, run_metrics

FAULT_TIME = 1.2  # s: inside the second plateau, after the loop has settled once

SCENARIOS = {
    "no fault": (DspFaults(), PlantFaults()),
    "load sensor stuck": (DspFaults(sensor="stuck", sensor_start=FAULT_TIME), PlantFaults()),
    "load sensor noise 10 mrad": (DspFaults(sensor="noise", noise=0.01), PlantFaults()),
    "load sensor drops out": (DspFaults(sensor="dropout", sensor_start=FAULT_TIME), PlantFaults()),
    "30 % of commands lost": (DspFaults(command_loss=0.3), PlantFaults()),
    "wire slack +0.5 mm": (DspFaults(), PlantFaults(extra_backlash=0.5e-3, start=FAULT_TIME)),
    # to the end (duration 0), over the step at 2 s: on a plateau where the motor is at rest,
    # more friction changes nothing until the next step; +6 N doubles it, still below F_max
    "friction spike +6 N from 1.2 s": (DspFaults(), PlantFaults(friction_spike=6.0, start=FAULT_TIME)),
}


@dataclass
class FaultResult:
    law: str
    scenario: str
    metrics: dict
    trace: object


def run_fault_case(law_file: str, scenario: str, duration: float) -> FaultResult:
    """One law under one scenario (picklable for a process pool)."""
    law = load_law_file(law_file)
    dsp_faults, plant_faults = SCENARIOS[scenario]
    trace = simulate(WirePlant(PlantParameters.identified(), tick=TICK, faults=plant_faults),
                     Dsp(DspConfig(sample_period=law.sample_period, faults=dsp_faults), TICK),
                     Controller(law, Reference()), round(duration / TICK))
    metrics = run_metrics(trace, Reference())
    after = np.abs(trace.reference - trace.load_angle)[trace.time >= FAULT_TIME]
    metrics["max_abs_error_after_fault"] = float(np.max(after)) if metrics["stable"] and len(after) else None
    return FaultResult(Path(law_file).stem, scenario, metrics, trace)


def study(law_files: dict, duration: float, progress=None, workers: int | None = None) -> list:
    """Every law under every scenario, in parallel (report.in_parallel)."""
    cases = {(name, scenario): (str(law_files[name]), scenario, duration)
             for scenario in SCENARIOS for name in law_files}
    results = in_parallel(run_fault_case, cases, progress, workers)
    return [results[case] for case in cases]


def _cell(value, scale=1.0):
    return "n/a" if value is None else f"{value * scale:.3g}"


def markdown(results: list, duration: float) -> str:
    laws = list(dict.fromkeys(r.law for r in results))
    force = PlantParameters.identified().force_constant
    lines = ["# The laws under injected faults", "",
             f"Offline runs of {duration:g} s, the default plant, the 0.5 Hz square wave (1 rad wide);",
             f"faults that start do so at t = {FAULT_TIME:g} s, inside the second plateau. The same faults",
             "are parameters of the running graph (`faults.*` of `dsp_bridge` and `wire_plant`,",
             "[contract](contract.md)); `tests/test_fault_injection.py` checks that the graph applies them",
             "exactly as these runs do. Lost commands are drawn at the bridge (seeded), as a best-effort link",
             "would lose them; the loop's own topics stay reliable, so that a run stays repeatable and the",
             "bridge can tell a lost command from a silent controller (its watchdog).",
             "Cells: steady-state error (mrad) / largest |r - y| after the fault",
             f"time (rad) / high-frequency command RMS (u; u = 1 is {force:g} N); **unstable** when the output",
             f"did not stay bounded: it left +-{DIVERGED:g} rad, or over the last {100 * DRIFT_TAIL:g} % of the run",
             "it was more than 1 rad outside the wave's 0 to 1 rad (a steady drift away, as with the loop open).", "",
             "Regenerate with `wire-sim faults`.", "",
             "| fault | " + " | ".join(laws) + " |", "|---|" + "---|" * len(laws)]
    for scenario in dict.fromkeys(r.scenario for r in results):
        cells = []
        for law in laws:
            m = next(r.metrics for r in results if r.law == law and r.scenario == scenario)
            cells.append("**unstable**" if not m["stable"] else
                         f"{_cell(m['steady_state_error'], 1e3)} / {_cell(m['max_abs_error_after_fault'])} / "
                         f"{_cell(m['hf_command_rms'])}")
        lines.append(f"| {scenario} | " + " | ".join(cells) + " |")
    lines += ["", "Reading it: a stuck or dropped-out output sensor opens the loop. Every law here acts",
              "on the output angle, so each one drives the actuator away (no end stops are modelled). The",
              "controller still answers every sample, so the bridge's watchdog, which guards against a",
              "silent controller, does not trip; a plausibility check of the sensor would be the guard.",
              "Noise, lost commands (the DAC holds), extra slack and a friction spike only degrade the",
              "tracking; the table gives how much. The friction spike lasts over the step at 2 s to the",
              "end: on a plateau where a law holds the motor at rest, extra friction changes nothing until",
              "the next step.", "",
              "![Each law under each fault](faults.png)", ""]
    return "\n".join(lines)


def figure(results: list):
    """One block per fault, one column per law: the output against the reference over the
    command, the fault's onset marked, the unstable runs (``sweep.bounded``) labelled."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    laws = list(dict.fromkeys(r.law for r in results))
    scenarios = list(dict.fromkeys(r.scenario for r in results))
    force = PlantParameters.identified().force_constant
    fig = Figure(figsize=(3.6 * len(laws), 2.5 * len(scenarios) + 0.6), layout="constrained")
    grid = fig.subplots(2 * len(scenarios), len(laws), sharex=True, squeeze=False,
                        height_ratios=[2, 1] * len(scenarios))
    for result in results:
        row, column, trace = 2 * scenarios.index(result.scenario), laws.index(result.law), result.trace
        response, command = grid[row][column], grid[row + 1][column]
        response.plot(trace.time, trace.reference, color="0.6", lw=0.9)
        response.plot(trace.time, np.clip(trace.load_angle, -0.5, 1.5), color="C0", lw=0.9)
        response.set_ylim(-0.5, 1.5)
        if not result.metrics["stable"]:
            response.text(0.5, 0.5, "unstable", transform=response.transAxes, ha="center", va="center",
                          color="C3", fontsize=12, fontweight="bold", bbox={"facecolor": "white", "alpha": 0.8})
        command.plot(trace.time, trace.command, color="C1", lw=0.6)
        for level in (-1.0, 1.0):
            command.axhline(level, color="black", lw=0.7, ls=":")
        command.set_ylim(-1.3, 1.3)
        if result.scenario != "no fault":
            for ax in (response, command):
                ax.axvline(FAULT_TIME, color="C3", lw=0.9, ls="--")
        if result.scenario == scenarios[0]:
            response.annotate(result.law, (0.5, 1.0), xycoords="axes fraction", xytext=(0, 22),
                              textcoords="offset points", ha="center", fontsize=12)   # above the fault's name
        if column == 0:
            response.set_title(result.scenario, loc="left", fontsize=11, fontweight="bold")
            response.set_ylabel("angle [rad]")
            command.set_ylabel("u")
        if result.scenario == scenarios[-1]:
            command.set_xlabel("time [s]")
    fig.legend(handles=[Line2D([], [], color="0.6", label="reference r"),
                        Line2D([], [], color="C0", label="output y (drawn within -0.5 to 1.5 rad)"),
                        Line2D([], [], color="C3", ls="--", label=f"fault onset, t = {FAULT_TIME:g} s"),
                        Line2D([], [], color="C1", lw=0.8, label=f"command u (u = 1 is {force:g} N)"),
                        Line2D([], [], color="black", ls=":", label=f"saturation u = \u00b11 (\u00b1{force:g} N)")],
               loc="outside upper center", ncols=5, fontsize=9)
    return fig
