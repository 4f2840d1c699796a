"""wire-sim sweep: Monte Carlo robustness of the laws over plant parameters (wire_core.sweep).

    wire-sim sweep --laws pd,observer,smc,hinf --vary kj=-30%:+30%,friction=0:12,backlash=0:0.001 --n 1000

Chunks of runs go to a pool of processes, one per core (``--workers``), or to a Dask cluster
(``--dask tcp://HOST:PORT``); a progress bar counts the runs. Writes DIR/sweep.json (settings,
samples, every run's metrics, the summary), DIR/sweep.md (a table), DIR/sweep-map.png
(steady-state error over two varied parameters, per law) and DIR/sweep-metrics.png
(distributions and stability rate).
"""

from concurrent.futures import ProcessPoolExecutor, as_completed
from datetime import datetime
import json
from multiprocessing import get_context
import os
from pathlib import Path
import sys

import numpy as np
from tqdm import tqdm

from wire_core.validation import ConfigError, read_yaml

# wire_core's compiled modules are imported by the functions that run a sweep, so that the CLI
# starts without them.

DEFAULT_LAWS = "pd,observer,smc,hinf"
DEFAULT_VARY = "kj=-30%:+30%,friction=0:12,backlash=0:0.001"
CHUNK = 20  # runs per task


def add_parser(commands, config_dir) -> None:
    parser = commands.add_parser("sweep", help="Monte Carlo robustness of the laws over plant parameters")
    parser.add_argument("--laws", default=DEFAULT_LAWS, help=f"comma-separated (default {DEFAULT_LAWS})")
    parser.add_argument("--vary", default=DEFAULT_VARY,
                        help="NAME=LOW:HIGH,... absolute (SI) or relative (-30%%:+30%%) "
                             f"(default {DEFAULT_VARY.replace('%', '%%')})")
    parser.add_argument("--n", type=int, default=1000, help="plants per law (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the samples (default 0)")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run (default 4)")
    parser.add_argument("--reference", default="square", help="reference shape: square, sine or step (default square)")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: one per core)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="run the chunks on a Dask distributed scheduler, e.g. tcp://127.0.0.1:8786")
    parser.add_argument("--map", default=None, metavar="X,Y",
                        help="the two varied parameters of the map (default friction,backlash when varied)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default sweeps/sweep-TIME)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=lambda args: run(args, config_dir()))


def _init_worker():
    import numba
    numba.set_num_threads(1)   # one process per core already


def _run_chunks(tasks, workers, address, total):
    """Evaluate (law, chunk) tasks; yields (task index, results) as they finish."""
    from wire_core.sweep import evaluate_chunk
    bar = tqdm(total=total, unit="run", desc="sweep", file=sys.stderr, dynamic_ncols=True)
    try:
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
                    results = future.result()
                    bar.update(len(results))
                    yield index[future.key], results
            return
        # spawn, not fork: a forked child of a process that runs DDS threads can hang
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=get_context("spawn"),
                                 initializer=_init_worker) as pool:
            futures = {pool.submit(evaluate_chunk, *task[1:]): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results = future.result()
                bar.update(len(results))
                yield futures[future], results
    finally:
        bar.close()


def run(args, config: Path) -> int:
    from wire_core.experiment import TICK
    from wire_core.laws import load_law_file
    from wire_core.plant import PlantParameters
    from wire_core.reference import Reference
    from wire_core.sweep import draw_samples, parse_variations, plants, summarize
    Reference(shape=args.reference)     # a bad shape is refused in one line before any work
    base = PlantParameters.identified()
    variations = parse_variations(args.vary, base)
    if not args.duration > 0.0:
        raise ConfigError(f"--duration: must be > 0 (got {args.duration})")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1 (got {args.workers})")
    laws = [name for name in args.laws.split(",") if name]
    documents = {}
    for name in laws:
        path = config / "controllers" / f"{name}.yaml"
        if not path.is_file():
            raise ConfigError(f"--laws: no coefficient file {path} for law {name!r}")
        load_law_file(path)                     # refuse a bad file before any work starts
        documents[name] = read_yaml(path)
    samples = draw_samples(variations, args.n, args.seed)
    plant_dicts = plants(base, variations, samples)
    reference = {"shape": args.reference}
    map_axes = _map_axes(args.map, variations)
    tasks = [(name, documents[name], reference, args.duration, plant_dicts[start:start + CHUNK])
             for name in laws for start in range(0, len(plant_dicts), CHUNK)]
    per_task = {}
    for index, results in _run_chunks(tasks, args.workers, args.dask, len(laws) * len(plant_dicts)):
        per_task[index] = results
    results = {name: [] for name in laws}
    for index, task in enumerate(tasks):
        results[task[0]].extend(per_task[index])
    summary = {name: summarize(results[name]) for name in laws}
    out = args.out or Path("sweeps") / f"sweep-{datetime.now():%Y%m%d-%H%M%S}"
    out.mkdir(parents=True, exist_ok=True)
    settings = {"laws": laws, "vary": [vars(v) for v in variations], "n": args.n, "seed": args.seed,
                "duration": args.duration, "reference": reference, "tick": TICK,
                "nominal_plant": vars(base)}
    (out / "sweep.json").write_text(json.dumps(
        {"settings": settings, "samples": samples.tolist(), "runs": results, "summary": summary}, indent=1))
    (out / "sweep.md").write_text(_markdown(settings, variations, summary))
    _map_figure(out / "sweep-map.png", variations, samples, results, map_axes)
    _metrics_figure(out / "sweep-metrics.png", summary, results)
    if args.json:
        print(json.dumps(summary))
    else:
        print((out / "sweep.md").read_text(), end="")
    print(f"wrote {out}/sweep.json, sweep.md, sweep-map.png, sweep-metrics.png", file=sys.stderr)
    return 0


def _map_axes(text, variations) -> tuple[int, int | None]:
    from wire_core.sweep import ALIASES
    names = [v.name for v in variations]
    if text:
        wanted = [ALIASES.get(n.strip(), n.strip()) for n in text.split(",")]
        if len(wanted) != 2 or not all(w in names for w in wanted):
            raise ConfigError(f"--map: expected two of the varied parameters {', '.join(names)} (got {text!r})")
        return names.index(wanted[0]), names.index(wanted[1])
    if "coulomb_friction" in names and "backlash" in names:
        return names.index("coulomb_friction"), names.index("backlash")
    return 0, (1 if len(names) > 1 else None)


def _cell(summary_metric, scale=1.0, digits=3):
    if summary_metric is None:
        return "n/a"
    return (f"{summary_metric['p50'] * scale:.{digits}g} "
            f"[{summary_metric['p5'] * scale:.{digits}g}, {summary_metric['p95'] * scale:.{digits}g}]")


def _markdown(settings, variations, summary) -> str:
    lines = [f"# Robustness sweep: {settings['n']} plants per law, {settings['duration']:g} s of "
             f"{settings['reference']['shape']} wave each (seed {settings['seed']})", "",
             "Varied uniformly: " + ", ".join(v.label() for v in variations) + ". Other parameters nominal.",
             "Metrics over the stable runs: median [5 %, 95 %].", "",
             "| law | stable | steady-state error (mrad) | overshoot (%) | settling (s) | HF command RMS |",
             "|---|---|---|---|---|---|"]
    for name, s in summary.items():
        lines.append(f"| {name} | {100 * s['stable_rate']:.1f} % | {_cell(s['steady_state_error'], 1e3)} | "
                     f"{_cell(s['overshoot_percent'])} | {_cell(s['settling_time'])} | {_cell(s['hf_command_rms'])} |")
    return "\n".join(lines) + "\n"


def _map_figure(path, variations, samples, results, axes):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    laws = list(results)
    fig, grid = plt.subplots(1, len(laws), figsize=(4.2 * len(laws), 3.8), squeeze=False, sharey=True,
                             layout="constrained")
    x_index, y_index = axes
    x = samples[:, x_index]
    y = samples[:, y_index] if y_index is not None else np.zeros(len(samples))
    def steady_state_error(run):
        value = run.get("steady_state_error") if run["stable"] else None
        return np.nan if value is None else value
    errors = {name: np.array([steady_state_error(r) for r in runs], dtype=float) for name, runs in results.items()}
    finite = np.concatenate([e[np.isfinite(e) & (e > 0)] for e in errors.values()])
    norm = LogNorm(vmin=max(finite.min(), 1e-5), vmax=max(finite.max(), 2e-5)) if len(finite) else None
    for ax, name in zip(grid[0], laws):
        stable = np.array([r["stable"] for r in results[name]])
        shown = stable & np.isfinite(errors[name])
        points = ax.scatter(x[shown], y[shown], c=np.clip(errors[name][shown], 1e-5, None), s=10,
                            cmap="viridis", norm=norm)
        ax.scatter(x[~stable], y[~stable], marker="x", color="red", s=14, label="unstable")
        ax.set_title(f"{name}: {100 * stable.mean():.0f} % stable")
        ax.set_xlabel(variations[x_index].label())
        if y_index is not None:
            ax.set_ylabel(variations[y_index].label())
        if (~stable).any():
            ax.legend(loc="upper right", fontsize=7)
    if norm is not None:
        fig.colorbar(points, ax=grid[0].tolist(), label="steady-state error (rad)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _metrics_figure(path, summary, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    laws = list(results)
    shown = ("steady_state_error", "overshoot_percent", "hf_command_rms")
    fig, grid = plt.subplots(1, len(shown) + 1, figsize=(4.0 * (len(shown) + 1), 3.6))
    grid[0].bar(laws, [100 * summary[name]["stable_rate"] for name in laws], color="tab:green")
    grid[0].set_ylabel("stable runs (%)")
    grid[0].set_ylim(0, 105)
    for ax, metric in zip(grid[1:], shown):
        data = [[r[metric] for r in results[name] if r["stable"] and r.get(metric) is not None] for name in laws]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=laws, whis=(5, 95), showfliers=False)
        ax.set_title(metric.replace("_", " "))
        if metric == "steady_state_error":
            ax.set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

