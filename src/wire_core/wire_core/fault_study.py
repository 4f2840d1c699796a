"""Each law under each injected fault (faults.py), offline: docs/faults.md and docs/faults.png.

The runs use the step-by-step loop (``simulation.simulate``), the one with fault injection, on
the default plant and the paper's 0.5 Hz square wave, each law at its own sample period.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controller import Controller
from .dsp import Dsp, DspConfig
from .experiment import TICK
from .faults import DspFaults, PlantFaults
from .laws import load_law_file
from .plant import PlantParameters, WirePlant
from .reference import Reference
from .report import in_parallel
from .simulation import simulate
from .sweep import run_metrics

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
    lines = ["# The laws under injected faults", "",
             f"Offline runs of {duration:g} s, the default plant, the 0.5 Hz square wave (1 rad wide);",
             f"faults that start do so at t = {FAULT_TIME:g} s, inside the second plateau. The same faults",
             "are parameters of the running graph (`faults.*` of `dsp_bridge` and `wire_plant`,",
             "[contract](contract.md)); `tests/test_fault_injection.py` checks that the graph applies them",
             "exactly as these runs do. Lost commands are drawn at the bridge (seeded), as a best-effort link",
             "would lose them; the loop's own topics stay reliable, so that a run stays repeatable and the",
             "bridge can tell a lost command from a silent controller (its watchdog).",
             "Cells: steady-state error (mrad) / largest |r - y| after the fault",
             "time (rad) / high-frequency command RMS; **unstable** when the output left +-20 rad.", "",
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


def figure(results: list, path: Path) -> None:
    """One row per fault, one column per law: output and reference, the fault time marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    laws = list(dict.fromkeys(r.law for r in results))
    scenarios = list(dict.fromkeys(r.scenario for r in results))
    fig, axes = plt.subplots(len(scenarios), len(laws), figsize=(3.6 * len(laws), 1.9 * len(scenarios)),
                             sharex=True, sharey=True, squeeze=False)
    for result in results:
        ax = axes[scenarios.index(result.scenario)][laws.index(result.law)]
        trace = result.trace
        ax.plot(trace.time, trace.reference, color="0.6", lw=0.8)
        ax.plot(trace.time, np.clip(trace.load_angle, -0.5, 1.5), color="C0", lw=0.8)
        if result.scenario != "no fault":
            ax.axvline(FAULT_TIME, color="C3", lw=0.6, ls="--")
        ax.set_ylim(-0.5, 1.5)
        if result.scenario == scenarios[0]:
            ax.set_title(result.law)
        if result.law == laws[0]:
            ax.set_ylabel(result.scenario, fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=85)
    plt.close(fig)
