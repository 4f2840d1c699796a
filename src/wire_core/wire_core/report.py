"""The comparison of the laws (the paper's section 5.2 and Figure 12), as a table and a plot grid."""

from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
import math
from multiprocessing import get_context
import os
from pathlib import Path

import numpy as np

from .experiment import linear_loop, offline_run
from .laws import load_law_file
from .reference import Reference
from .sweep import run_metrics


@dataclass
class LawResult:
    law: str
    reference: str
    stable: bool
    metrics: dict
    trace: object  # simulation.Trace


def run_case(law_file: str, shape: str, duration: float) -> LawResult:
    """One law on one reference (the paper's 0.5 Hz, 1 rad wide wave); picklable for a process pool."""
    law = load_law_file(law_file)
    reference = Reference(shape)
    loop = linear_loop(law)
    trace = offline_run(law, reference, duration)
    run = run_metrics(trace, reference)
    stable = loop.stable and run.pop("stable")
    metrics = {"pole_radius": loop.pole_radius, "gain_margin_db": loop.gain_margin_db,
               "phase_margin_deg": loop.phase_margin_deg, "crossover": loop.crossover}
    if stable:
        metrics.update(run)
    return LawResult(Path(law_file).stem, shape, stable, metrics, trace)


def in_parallel(function, cases: dict, progress=None, workers: int | None = None) -> dict:
    """{key: function(*arguments)} for cases {key: arguments} on a process pool, one process per
    core; ``progress(done, total, result)`` after each."""
    results = {}
    # spawn, not fork: a forked child of a process that runs DDS threads (tests, tools) can hang or die
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(function, *arguments): key for key, arguments in cases.items()}
        for done, future in enumerate(as_completed(futures), start=1):
            results[futures[future]] = future.result()
            if progress:
                progress(done, len(cases), results[futures[future]])
    return results


def compare(law_files: dict, shapes: list, duration: float, progress=None, workers: int | None = None):
    """Every law on every reference, in parallel; ``progress(done, total, result)`` after each."""
    cases = {(name, shape): (str(law_files[name]), shape, duration) for name in law_files for shape in shapes}
    results = in_parallel(run_case, cases, progress, workers)
    return [results[case] for case in cases]


def _cell(value, digits=3, unit=""):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return f"{value:.{digits}g}{unit}"


def markdown(results: list, duration: float) -> str:
    """docs/results.md: one table per reference."""
    lines = ["# Comparison of the control laws", "",
             f"Offline runs of {duration:g} s on the nonlinear plant (backlash 0.3 mm, Coulomb friction 6 N,",
             "17 N saturation) through the emulated DSP (14-bit ADC, 12-bit DAC, PWM + SIGN, 10 us",
             "conversion delay), each law at its own sample period; the reference is the paper's",
             "0.5 Hz wave, 1 rad wide. Margins and the closed-loop pole radius are those of the",
             "discrete loop on the linear plant of eq. (2), broken at the actuator input.", "",
             "Columns: overshoot of the worst step (%); settling time to 2 % of the step (s; n/a: never",
             "within 2 %); steady-state error (rad; square: mean over the last 10 % of each plateau,",
             "sine: peak over the last period); RMS tracking error (rad); high-frequency control",
             "activity: RMS of the command above 100 Hz (full scale = 1), the paper's \"noisy sound\".",
             "", "Regenerate with `wire-sim compare`.", ""]
    for shape in dict.fromkeys(result.reference for result in results):
        lines += [f"## {shape.capitalize()} wave", "",
                  "| law | overshoot % | settling s | steady-state error rad | RMS error rad "
                  "| HF command RMS | gain margin dB | phase margin deg | crossover rad/s | pole radius |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for result in (r for r in results if r.reference == shape):
            m = result.metrics
            margins = (f"{_cell(m['gain_margin_db'])} | {_cell(m['phase_margin_deg'])} | "
                       f"{_cell(m['crossover'])} | {m['pole_radius']:.6f}")
            if not result.stable:
                lines.append(f"| {result.law} | **unstable on the plant** | | | | | {margins} |")
                continue
            lines.append(f"| {result.law} | {_cell(m['overshoot_percent'])} | {_cell(m['settling_time'])} | "
                         f"{_cell(m['steady_state_error'])} | {_cell(m['rms_error'])} | "
                         f"{_cell(m['hf_command_rms'])} | {margins} |")
        lines.append("")
    lines += ["![Responses and commands](results.png)", ""]
    return "\n".join(lines)


def figure(results: list, path: Path) -> None:
    """Figure-12-style grid: per law a response row and a command row, one column per reference."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    laws = list(dict.fromkeys(r.law for r in results))
    shapes = list(dict.fromkeys(r.reference for r in results))
    fig, axes = plt.subplots(2 * len(laws), len(shapes), figsize=(6 * len(shapes), 2.6 * len(laws)),
                             sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1] * len(laws)})
    for result in results:
        row, column = 2 * laws.index(result.law), shapes.index(result.reference)
        trace, response, command = result.trace, axes[row][column], axes[row + 1][column]
        response.plot(trace.time, trace.reference, color="0.6", lw=1, label="reference")
        if result.stable:
            response.plot(trace.time, trace.load_angle, color="C0", lw=1, label="output y")
        else:
            response.text(0.5, 0.5, "unstable on the plant", transform=response.transAxes, ha="center",
                          color="C3")
        response.set_ylim(-0.3, 1.3)
        response.set_ylabel(f"{result.law}\nangle (rad)")
        response.set_title(f"{result.law}, {result.reference}", fontsize=9)
        command.plot(trace.time, np.clip(trace.command, -1, 1), color="C1", lw=0.6)
        command.set_ylim(-1.1, 1.1)
        command.set_ylabel("u")
    axes[0][0].legend(loc="lower right", fontsize=8)
    for column in range(len(shapes)):
        axes[-1][column].set_xlabel("time (s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
