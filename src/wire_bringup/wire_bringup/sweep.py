"""wire-sim sweep: Monte Carlo robustness of the laws over plant parameters (wire_core.sweep).

    wire-sim sweep --laws pd,observer,smc,hinf --vary kj=-30%:+30%,friction=0:12,backlash=0:0.001 --n 1000

Chunks of runs go to a pool of processes, one per core (``--workers``), or to a Dask cluster
(``--dask tcp://HOST:PORT``); a progress bar counts the runs. Writes DIR/sweep.json (settings,
samples, every run's findings and metrics, the summary), DIR/sweep.md (the findings "stable"
and "tracks" with their definitions, and the metric distributions with their n),
DIR/sweep-map.png (steady-state error over two varied parameters, per law) and
DIR/sweep-metrics.png (the findings and the distributions).
"""

from datetime import datetime
import json
from pathlib import Path
import sys

import numpy as np

from wire_core.validation import ConfigError, argument, positive, seed, whole_number

from .options import add_duration, add_overwrite, outputs

# wire_core's compiled modules are imported by the functions that run a sweep, so that the CLI
# starts without them.

DEFAULT_LAWS = "pd,observer,smc,hinf"
DEFAULT_VARY = "kj=-30%:+30%,friction=0:12,backlash=0:0.001"


def add_parser(commands, config_dir) -> None:
    parser = commands.add_parser("sweep", help="Monte Carlo robustness of the laws over plant parameters")
    parser.add_argument("--laws", default=DEFAULT_LAWS, help=f"comma-separated (default {DEFAULT_LAWS})")
    parser.add_argument("--vary", default=DEFAULT_VARY,
                        help="NAME=LOW:HIGH,... absolute (SI) or relative (-30%%:+30%%) "
                             f"(default {DEFAULT_VARY.replace('%', '%%')})")
    parser.add_argument("--n", type=argument(whole_number, int, low=1, high=1_000_000), default=1000,
                        help="plants per law (default 1000)")
    parser.add_argument("--seed", type=argument(seed, int), default=0, help="random seed of the samples (default 0)")
    add_duration(parser, 4.0)
    parser.add_argument("--reference", default="square",
                        help="reference shape: square, sine, step or triangle (default square)")
    parser.add_argument("--tolerance", type=argument(positive), default=None, metavar="RAD",
                        help="a stable law tracks when its steady-state error is at most this many rad "
                             "(default 0.05: 5%% of the 1 rad wave)")
    parser.add_argument("--workers", type=argument(whole_number, int, low=1, high=1024), default=None,
                        help="local processes (default: one per core)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="run the chunks on a Dask distributed scheduler, e.g. tcp://127.0.0.1:8786")
    parser.add_argument("--map", default=None, metavar="X,Y",
                        help="the two varied parameters of the map (default friction,backlash when varied)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default sweeps/sweep-TIME)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_overwrite(parser)
    parser.set_defaults(func=lambda args: run(args, config_dir()))


def run(args, config: Path) -> int:
    from tqdm import tqdm
    import wire_sim
    from wire_core.experiment import TICK
    from wire_core.plant import PlantParameters
    from wire_core.sweep import parse_variations
    base = PlantParameters.identified()
    map_axes = _map_axes(args.map, parse_variations(args.vary, base))   # refused before any work
    laws = [name for name in args.laws.split(",") if name]
    files = outputs(args)
    out = files.folder("--out", args.out or Path("sweeps") / f"sweep-{datetime.now():%Y%m%d-%H%M%S}")
    names = {name: files.file("--out", out / name)
             for name in ("sweep.json", "sweep.md", "sweep-map.png", "sweep-metrics.png")}
    bars = []

    def progress(done, total):      # the first call comes once every input is checked
        if not bars:
            bars.append(tqdm(total=total, unit="run", desc="sweep", file=sys.stderr, dynamic_ncols=True))
        bars[0].update(done - bars[0].n)
    try:
        result = wire_sim.sweep(laws, args.vary, args.n, args.seed, args.duration, args.reference, args.tolerance,
                                args.workers, args.dask, progress, config / "controllers")
    finally:
        for bar in bars:
            bar.close()
    settings = {"laws": laws, "vary": [vars(v) for v in result.variations], "n": args.n, "seed": args.seed,
                "duration": args.duration, "reference": {"shape": args.reference}, "tolerance": result.tolerance,
                "tick": TICK, "nominal_plant": vars(base)}
    report = markdown(settings, result.variations, result.summary)
    with files:
        files.write(names["sweep.json"], json.dumps({"settings": settings, "samples": result.samples.tolist(),
                                                     "runs": result.runs, "summary": result.summary}, indent=1))
        files.write(names["sweep.md"], report)
        files.write(names["sweep-map.png"], map_figure(result.variations, result.samples, result.runs, map_axes,
                                                       result.tolerance), dpi=110)
        files.write(names["sweep-metrics.png"], metrics_figure(result.summary, result.runs, base), dpi=110)
    if args.json:
        print(json.dumps(result.summary))
    else:
        print(report, end="")
    print(f"wrote {out}/sweep.json, sweep.md, sweep-map.png, sweep-metrics.png", file=sys.stderr)
    return 0


def _map_axes(text, variations) -> tuple[int, int | None]:
    from wire_core.sweep import ALIASES
    names = [v.name for v in variations]
    if text:
        wanted = [ALIASES.get(n.strip(), n.strip()) for n in text.split(",")]
        if len(wanted) != 2 or not all(w in names for w in wanted) or wanted[0] == wanted[1]:
            raise ConfigError(f"--map: expected two different ones of the varied parameters {', '.join(names)} "
                              f"(got {text!r})")
        return names.index(wanted[0]), names.index(wanted[1])
    if "coulomb_friction" in names and "backlash" in names:
        return names.index("coulomb_friction"), names.index("backlash")
    return 0, (1 if len(names) > 1 else None)


# How each metric is shown, the same in sweep.md and sweep-metrics.png: words, unit, display value per SI value.
METRIC_DISPLAY = {"steady_state_error": ("steady-state error", "mrad", 1e3),
                  "overshoot_percent": ("overshoot", "%", 1.0),
                  "settling_time": ("settling time", "s", 1.0),
                  "hf_command_rms": ("HF command RMS", "u", 1.0)}
WHISKERS = "box: 25th to 75th percentile, line: median, whiskers: 5th to 95th percentile"


def _cell(summary_metric, runs, scale):
    """'162 [26.9, 500], n = 100 of 100': median [5th, 95th percentile] over the n plants where it is defined."""
    n = summary_metric["n"]
    if n == 0:
        return f"n/a, n = 0 of {runs}"
    p5, p50, p95 = (summary_metric[f"p{p}"] * scale for p in (5, 50, 95))
    return f"{p50:.3g} [{p5:.3g}, {p95:.3g}], n = {n} of {runs}"


def markdown(settings, variations, summary) -> str:
    """sweep.md: the findings per law with their definitions, and the metric distributions with their n."""
    from wire_core.experiment import DIVERGED, HIGH_FREQUENCY
    from wire_core.metrics import SETTLING_BAND, STEADY_STATE_TAIL
    from wire_core.plant import PlantParameters
    from wire_core.sweep import DRIFT_TAIL
    tolerance = settings["tolerance"]
    k_f = PlantParameters(**settings["nominal_plant"]).force_constant
    lines = [f"# Robustness sweep: {settings['n']} plants per law, {settings['duration']:g} s of "
             f"{settings['reference']['shape']} wave each (seed {settings['seed']})", "",
             "Varied uniformly: " + ", ".join(v.describe() for v in variations) + ". Other parameters nominal.",
             "", "Two findings per plant:", "",
             f"- **stable**: the output stayed bounded: finite, within +-{DIVERGED:g} rad, and over the last "
             f"{100 * DRIFT_TAIL:g} % of the run within one reference width of the range of the reference and the "
             "start (-1 to 2 rad for the paper's 0 to 1 rad waves). A law that never moves the load is stable.",
             f"- **tracks**: stable, and the steady-state error is at most {1e3 * tolerance:g} mrad (`--tolerance "
             f"{tolerance:g}`). Steady-state error: square and step, mean |r - y| over the last "
             f"{100 * STEADY_STATE_TAIL:g} % of each plateau; sine, peak |r - y| over the last period.", "",
             "Metric cells: median [5th, 95th percentile] over the n plants where the metric is defined: the stable "
             f"ones, and for the settling time (to within {100 * SETTLING_BAND:g} % of each step, worst step) only "
             "those where every step settled. Overshoot: worst step. HF command RMS: RMS of the command u "
             f"above {HIGH_FREQUENCY:g} Hz; u is in [-1, 1] and u = 1 is {k_f:g} N.", "",
             "| law | stable | tracks | "
             + " | ".join(f"{words} ({unit})" for words, unit, _ in METRIC_DISPLAY.values()) + " |", "|---|---|---|" + "---|" * len(METRIC_DISPLAY)]
    for name, s in summary.items():
        cells = [_cell(s[metric], s["runs"], scale) for metric, (_, _, scale) in METRIC_DISPLAY.items()]
        lines.append(f"| {name} | {s['stable']} of {s['runs']} | {s['tracks']} of {s['runs']} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def map_figure(variations, samples, results, axes, tolerance):
    """Per law, the steady-state error of each plant over two varied parameters; the findings as markers."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    laws = list(results)
    fig = Figure(figsize=(4.2 * len(laws) + 1.0, 4.2), layout="constrained")
    grid = fig.subplots(1, len(laws), squeeze=False, sharey=True)[0]
    x_index, y_index = axes
    x = samples[:, x_index] * variations[x_index].scale
    y = samples[:, y_index] * variations[y_index].scale if y_index is not None else np.zeros(len(samples))
    errors = {name: np.array([r["steady_state_error"] if r["stable"] else np.nan for r in runs], dtype=float)
              for name, runs in results.items()}
    floor = 1e-5   # rad: a zero error is drawn at 0.01 mrad on the log scale
    finite = np.concatenate([e[np.isfinite(e)] for e in errors.values()])
    low = 1e3 * max(finite.min(), floor) if len(finite) else None
    norm = LogNorm(vmin=low, vmax=max(1e3 * finite.max(), 2.0 * low)) if len(finite) else None   # a decade at least
    points = None
    for ax, name in zip(grid, laws):
        stable = np.array([r["stable"] for r in results[name]])
        tracks = np.array([r["tracks"] for r in results[name]])
        shown = 1e3 * np.clip(errors[name], floor, None)
        for subset, marker in ((tracks, "o"), (stable & ~tracks, "^")):
            if subset.any():
                points = ax.scatter(x[subset], y[subset], c=shown[subset], s=14, marker=marker, cmap="viridis",
                                    norm=norm)
        ax.scatter(x[~stable], y[~stable], marker="x", color="red", s=18)
        ax.set_title(f"{name}: {stable.sum()} of {len(stable)} stable, {tracks.sum()} track", fontsize=10)
        ax.set_xlabel(variations[x_index].label())
        if y_index is not None and ax is grid[0]:
            ax.set_ylabel(variations[y_index].label())
    handles = [Line2D([], [], ls="", marker="o", color="0.4",
                      label=f"tracks (error \u2264 {1e3 * tolerance:g} mrad)"),
               Line2D([], [], ls="", marker="^", color="0.4", label="stable, does not track"),
               Line2D([], [], ls="", marker="x", color="red", label="unstable")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=9)
    if points is not None:
        bar = fig.colorbar(points, ax=grid.tolist(), label="steady-state error [mrad]", fraction=0.03, pad=0.01)
        if norm.vmin <= 1e3 * tolerance <= norm.vmax:    # the tolerance marked where the scale reaches it
            bar.ax.axhline(1e3 * tolerance, color="red", lw=2)
            bar.ax.text(-0.3, 1e3 * tolerance, "tolerance", color="red", ha="right", va="center", fontsize=8,
                        transform=bar.ax.get_yaxis_transform())
    return fig


def metrics_figure(summary, results, base):
    """The findings per law, and the distribution of each metric over the plants where it is defined."""
    from matplotlib.figure import Figure
    from wire_core.sweep import defined_values

    laws = list(results)
    fig = Figure(figsize=(4.0 * (len(METRIC_DISPLAY) + 1), 4.0), layout="constrained")
    grid = fig.subplots(1, len(METRIC_DISPLAY) + 1)
    runs = {name: summary[name]["runs"] for name in laws}
    where = np.arange(len(laws))
    for offset, finding, color in ((-0.2, "stable", "tab:green"), (0.2, "tracks", "tab:blue")):
        grid[0].bar(where + offset, [100 * summary[name][finding] / runs[name] for name in laws], width=0.4,
                    color=color, label=finding)
    grid[0].set_xticks(where, [f"{name}\nN = {runs[name]}" for name in laws])
    grid[0].set_ylabel("plants [% of N]")
    grid[0].set_ylim(0, 119)
    grid[0].set_title("findings")
    grid[0].legend(loc="upper right", ncols=2, fontsize=8)
    for ax, (metric, (words, unit, scale)) in zip(grid[1:], METRIC_DISPLAY.items()):
        data = [scale * np.array(defined_values(results[name], metric), dtype=float) for name in laws]
        boxes = [(position, np.percentile(d, (5, 25, 50, 75, 95))) for position, d in zip(where, data) if len(d)]
        if boxes:   # none for a metric no plant defines (the overshoot of a sine or a triangle)
            ax.bxp([{"whislo": p[0], "q1": p[1], "med": p[2], "q3": p[3], "whishi": p[4]} for _, p in boxes],
                   positions=[position for position, _ in boxes], showfliers=False)  # whiskers: the summary's p5, p95
        ax.set_xticks(where, [f"{name}\nn = {len(d)}" for name, d in zip(laws, data)])
        ax.set_title(f"{words} [{unit}]")
        if metric == "steady_state_error":
            ax.set_yscale("log")
    fig.suptitle(f"{WHISKERS}, over the n stable plants where the metric is defined (settling time: those that "
                 f"settled); u = 1 is {base.force_constant:g} N", fontsize=9)
    return fig
