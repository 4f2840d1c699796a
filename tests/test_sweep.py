"""Robustness sweep: parsing, the findings "stable" and "tracks", agreement with single offline
runs, the summary's n, the figures' labels, the CLI, a Dask LocalCluster."""

import json
import re
import subprocess

import numpy as np
import pytest

from wire_bringup.sweep import map_figure, markdown, metrics_figure
from wire_core.experiment import offline_run
from wire_core.laws import load_law_file
from wire_core.plant import RANGES, PlantParameters
from wire_core.reference import Reference
from wire_core.simulation import Trace
from wire_core.sweep import (ALIASES, TOLERANCE, Variation, bounded, draw_samples, evaluate_chunk, parse_variations,
                             plants, run_metrics, summarize)
from wire_core.validation import ConfigError, read_yaml

from conftest import REPO

BASE = PlantParameters.identified()


def test_variations_relative_absolute_and_aliases():
    kj, friction, backlash = parse_variations("kj=-30%:+30%, friction=0:12,backlash=0:0.001", BASE)
    assert kj.name == "wire_stiffness"
    assert (kj.low, kj.high) == pytest.approx((0.7 * BASE.wire_stiffness, 1.3 * BASE.wire_stiffness), rel=1e-12)
    assert (friction.name, friction.low, friction.high) == ("coulomb_friction", 0.0, 12.0)
    assert (backlash.name, backlash.high) == ("backlash", 0.001)
    samples = draw_samples([kj, friction, backlash], 500, seed=3)
    assert np.all((samples >= [kj.low, 0, 0]) & (samples <= [kj.high, 12, 0.001]))
    assert np.array_equal(samples, draw_samples([kj, friction, backlash], 500, seed=3))   # reproducible
    assert samples[:, 1].std() == pytest.approx(12 / np.sqrt(12), rel=0.1)                  # uniform


@pytest.mark.parametrize("text, reason", [
    ("stiffness=0:1", "unknown plant parameter 'stiffness'"),
    ("kj=1:0", "low bound 1 is above high bound 0"),
    ("friction=-1:2", "coulomb_friction: must be in"),
    ("friction=0:many", "bounds must be numbers or percentages"),
    ("friction=0", "expected NAME=LOW:HIGH"),
    ("kj=1:2,kj=2:3", "'kj' is given twice"),
    ("", "no parameter to vary"),
])
def test_bad_variations_are_refused(text, reason):
    with pytest.raises(ConfigError, match=reason):
        parse_variations(text, BASE)


def _out_of_range(field, nominal):
    """--vary items whose bounds leave RANGES[field]: absolute above it, relative above it, relative below it."""
    low, high = RANGES[field]
    alias = next(short for short, full in ALIASES.items() if full == field)
    above = 100.0 * (2.0 * high / nominal - 1.0)     # nominal (1 + above / 100) = 2 high
    items = [f"{alias}=0:{10 * high:g}", f"{alias}=-10%:+{above:.0f}%"]
    if low > 0.0:
        below = 100.0 * (0.5 * low / nominal - 1.0)  # nominal (1 + below / 100) = low / 2
        items.append(f"{alias}={below:.6f}%:+10%")
    return [(item, f"--vary: {item!r}: {field}: must be in [{low:g}, {high:g}] (got ") for item in items]


@pytest.mark.parametrize("item, reason", [case for field in ("wire_stiffness", "coulomb_friction", "backlash",
                                                             "load_mass")
                                          for case in _out_of_range(field, getattr(BASE, field))])
def test_bounds_outside_the_plant_ranges_are_refused(item, reason):
    """The sweep's bounds are the plant's own ranges (plant.RANGES), absolute or relative."""
    with pytest.raises(ConfigError) as error:
        parse_variations(item, BASE)
    assert str(error.value).startswith(reason)


def _trace(output, reference):
    time = np.arange(len(output)) * 2e-4
    zeros = np.zeros(len(output))
    return Trace(time, zeros, np.asarray(output, dtype=float), zeros, zeros, zeros, zeros,
                 np.asarray(reference, dtype=float), zeros)


def test_bounded_means_no_divergence_and_no_drift_away():
    """Stable = bounded: a resting output is; a decaying 30 % overshoot is; a steady drift to 5 rad
    (an open loop, well inside the 20 rad limit) is not, nor is an output beyond 20 rad."""
    t = np.arange(20000) * 2e-4
    square = np.where((t % 2.0) < 1.0, 1.0, 0.0)
    assert bounded(_trace(np.zeros_like(t), square))
    assert bounded(_trace(square + 0.3 * np.exp(-t / 0.05), square))
    assert not bounded(_trace(5.0 * t / t[-1], square))
    assert not bounded(_trace(np.where(t > 3.0, 25.0, 0.5), square))
    assert not bounded(_trace(np.where(t > 3.0, np.nan, 0.5), square))


def test_a_plant_that_cannot_move_is_stable_but_does_not_track():
    """Motor friction of 20 N above the 17 N the actuator can push: the load never moves. Stable
    (bounded) but not tracking: the error is 1 rad on the first plateau and 0 on the second, 0.5 rad
    mean. The nominal plant under H-infinity tracks (paper 5.2: no steady-state error)."""
    stuck = {**vars(BASE), "coulomb_friction": 20.0}
    assert stuck["coulomb_friction"] > BASE.max_force
    for law in ("smc", "hinf"):
        document = read_yaml(REPO / f"config/controllers/{law}.yaml")
        nominal, blocked = evaluate_chunk(document, {"shape": "square"}, 2.0, [vars(BASE), stuck])
        assert blocked["stable"] and not blocked["tracks"], law
        assert blocked["steady_state_error"] == pytest.approx(0.5, abs=1e-12)
        assert blocked["overshoot_percent"] == 0.0 and blocked["settling_time"] is None
        if law == "hinf":
            assert nominal["stable"] and nominal["tracks"] and nominal["steady_state_error"] < 0.0015
    summary = summarize([nominal, blocked])
    assert (summary["runs"], summary["stable"], summary["tracks"]) == (2, 2, 1)


def test_tracks_is_the_steady_state_error_within_the_tolerance():
    trace = offline_run(load_law_file(REPO / "config/controllers/pd.yaml"), Reference(), 2.0)
    error = run_metrics(trace, Reference())["steady_state_error"]
    assert run_metrics(trace, Reference(), tolerance=1.01 * error)["tracks"]
    assert not run_metrics(trace, Reference(), tolerance=0.99 * error)["tracks"]


def _runs(settling_times, errors):
    """Synthetic runs: None in errors marks an unstable run."""
    return [{"stable": False, "tracks": False} if error is None else
            {"stable": True, "tracks": error <= TOLERANCE, "steady_state_error": error, "overshoot_percent": 5.0,
             "settling_time": settling, "rms_error": error, "hf_command_rms": 0.02}
            for settling, error in zip(settling_times, errors)]


def test_the_summary_gives_each_metric_its_n():
    """Settling time: over the stable runs that settled only, and the text says how many of all."""
    runs = _runs([0.1, None, 0.3, None, None], [0.01, 0.5, 0.02, None, 0.04])
    summary = summarize(runs)
    assert (summary["runs"], summary["stable"], summary["tracks"]) == (5, 4, 3)
    assert summary["settling_time"]["n"] == 2 and summary["steady_state_error"]["n"] == 4
    assert summary["settling_time"]["p50"] == pytest.approx(np.median([0.1, 0.3]))
    assert summary["steady_state_error"]["p95"] == pytest.approx(np.percentile([0.01, 0.5, 0.02, 0.04], 95))
    settings = {"n": 5, "duration": 4.0, "reference": {"shape": "square"}, "seed": 0, "tolerance": TOLERANCE,
                "nominal_plant": vars(BASE)}
    text = markdown(settings, [Variation("coulomb_friction", 0.0, 12.0)], {"pd": summary})
    row = next(line for line in text.splitlines() if line.startswith("| pd |"))
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert cells[1:3] == ["4 of 5", "3 of 5"]
    p5, p50, p95 = 1e3 * np.percentile([0.01, 0.5, 0.02, 0.04], [5, 50, 95])
    assert cells[3] == f"{p50:.3g} [{p5:.3g}, {p95:.3g}], n = 4 of 5"
    assert cells[5].endswith("n = 2 of 5")
    assert "**stable**" in text and "**tracks**" in text and "at most 50 mrad" in text
    assert "motor Coulomb friction F_c in [0, 12] N" in text


def test_the_figures_name_their_axes_units_and_whiskers():
    variations = [Variation("coulomb_friction", 0.0, 12.0), Variation("backlash", 0.0, 1e-3)]
    samples = np.array([[1.0, 1e-4], [6.0, 5e-4], [11.0, 9e-4], [3.0, 2e-4], [9.0, 7e-4]])
    runs = _runs([0.1, None, 0.3, None, None], [0.01, 0.5, 0.02, None, 0.04])
    figure = map_figure(variations, samples, {"pd": runs}, (0, 1), TOLERANCE)
    ax = figure.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("motor Coulomb friction F_c [N]", "backlash b [mm]")
    assert figure.axes[-1].get_ylabel() == "steady-state error [mrad]"          # the colorbar
    assert max(max(c.get_offsets()[:, 1]) for c in ax.collections) == pytest.approx(0.9)   # mm
    assert [t.get_text() for t in figure.legends[0].get_texts()] == [
        "tracks (error \u2264 50 mrad)", "stable, does not track", "unstable"]
    assert ax.get_title() == "pd: 4 of 5 stable, 3 track"
    summary = {"pd": summarize(runs)}
    figure = metrics_figure(summary, {"pd": runs}, BASE)
    titles = [ax.get_title() for ax in figure.axes]
    assert titles == ["findings", "steady-state error [mrad]", "overshoot [%]", "settling time [s]",
                      "HF command RMS [u]"]
    text = markdown({"n": 5, "duration": 4.0, "reference": {"shape": "square"}, "seed": 0, "tolerance": TOLERANCE,
                     "nominal_plant": vars(BASE)}, variations, summary)
    header = next(line for line in text.splitlines() if line.startswith("| law |"))
    units = re.findall(r"\| ([a-zA-Z -]+) \(([^)]+)\)", header)
    assert [f"{words} [{unit}]" for words, unit in units] == titles[1:]        # one unit per metric
    assert "whiskers: 5th to 95th percentile" in figure.get_suptitle()
    assert "u = 1 is 17 N" in figure.get_suptitle()
    settling = figure.axes[3]
    assert [t.get_text() for t in settling.get_xticklabels()] == ["pd\nn = 2"]
    drawn = np.concatenate([line.get_ydata() for line in settling.lines])   # box, whiskers, caps, median
    points = summary["pd"]["settling_time"]
    assert (drawn.min(), drawn.max()) == pytest.approx((points["p5"], points["p95"]))   # the whiskers
    assert (points["p5"], points["p95"]) == pytest.approx((0.11, 0.29))      # 5th, 95th percentile of 0.1, 0.3


def test_chunk_metrics_equal_single_offline_runs():
    """Each run of a chunk (batch loop over the cores) == run_metrics of its own offline_run."""
    variations = parse_variations("kj=-30%:+30%,friction=0:12,backlash=0:0.001", BASE)
    samples = draw_samples(variations, 4, seed=11)
    dicts = plants(BASE, variations, samples)
    for law in ("observer", "hinf"):
        document = read_yaml(REPO / f"config/controllers/{law}.yaml")
        chunk = evaluate_chunk(document, {"shape": "square"}, 1.2, dicts)
        for params, result in zip(dicts, chunk):
            single = run_metrics(offline_run(load_law_file(REPO / f"config/controllers/{law}.yaml"), Reference(),
                                             1.2, PlantParameters(**params)), Reference())
            assert result == single
    summary = summarize(chunk)
    assert summary["runs"] == 4 and summary["stable"] == 4
    errors = sorted(r["steady_state_error"] for r in chunk)
    assert summary["steady_state_error"]["p50"] == pytest.approx(np.median(errors))


def test_an_unstable_plant_counts_as_unstable():
    """A much stiffer wire with no damping destabilizes the high-gain H-infinity loop."""
    document = read_yaml(REPO / "config/controllers/hinf.yaml")
    stiff = {**plants(BASE, [], np.zeros((1, 0)))[0], "wire_damping": 0.0, "motor_damping": 0.0}
    result = evaluate_chunk(document, {"shape": "square"}, 1.0, [stiff])[0]
    single = run_metrics(offline_run(load_law_file(REPO / "config/controllers/hinf.yaml"), Reference(), 1.0,
                                     PlantParameters(**stiff)), Reference())
    assert result == single


def sweep(*arguments, tmp_path):
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / "out"
    result = subprocess.run(["wire-sim", "sweep", "--laws", "pd,hinf", "--n", "6", "--duration", "0.8",
                             "--out", str(out), "--json", *arguments],
                            capture_output=True, text=True, timeout=600, cwd=tmp_path)
    return result, out


def test_sweep_command_writes_results_plots_and_progress(tmp_path):
    result, out = sweep("--workers", "2", tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert set(summary) == {"pd", "hinf"} and summary["pd"]["runs"] == 6
    assert "sweep: 100%" in result.stderr and "12/12" in result.stderr        # the progress bar
    data = json.loads((out / "sweep.json").read_text())
    assert len(data["samples"]) == 6 and len(data["runs"]["hinf"]) == 6
    for name in ("sweep-map.png", "sweep-metrics.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "sweep.md").read_text()
    for law, runs in data["runs"].items():     # the counts of sweep.md, from the runs themselves
        settled = sum(r["stable"] and r.get("settling_time") is not None for r in runs)
        row = next(line for line in text.splitlines() if line.startswith(f"| {law} |"))
        assert f"| {sum(r['stable'] for r in runs)} of 6 | {sum(r['tracks'] for r in runs)} of 6 |" in row
        assert re.search(rf"n = {settled} of 6 \| [^|]+ \|$", row), row
    # the first sample again, alone and offline: the same metrics
    params = PlantParameters(**{**vars(BASE), **{v["name"]: s for v, s in zip(data["settings"]["vary"],
                                                                                 data["samples"][0])}})
    single = run_metrics(offline_run(load_law_file(REPO / "config/controllers/pd.yaml"), Reference(), 0.8,
                                     params), Reference())
    assert data["runs"]["pd"][0] == json.loads(json.dumps(single))


@pytest.mark.parametrize("arguments, reason", [
    (["--vary", "kj=2:1"], "wire-sim: --vary: 'kj=2:1': low bound 2 is above high bound 1"),
    (["--vary", "friction=0:1e9"], "wire-sim: --vary: 'friction=0:1e9': coulomb_friction: must be in "
                                   f"[{RANGES['coulomb_friction'][0]:g}, {RANGES['coulomb_friction'][1]:g}] "
                                   "(got 1000000000.0)"),
    (["--tolerance", "-0.01"], "wire-sim sweep: argument --tolerance: must be > 0 (got -0.01)"),
    (["--seed", "-1"], "wire-sim sweep: argument --seed: must be in 0..4294967295 (got -1)"),
    (["--n", "0"], "wire-sim sweep: argument --n: must be in 1..1000000 (got 0)"),
    (["--duration", "1e9"], "wire-sim sweep: argument --duration: must be in [0.0002, 3600] s"),
    (["--duration", "nan"], "wire-sim sweep: argument --duration: must be finite (got nan)"),
    (["--reference", "sawtooth"], "wire-sim: --reference: must be one of sine, square, step, triangle (got 'sawtooth')"),
    (["--laws", "nolaw"], "wire-sim: --laws: no coefficient file"),
    (["--map", "kj,mass"], "wire-sim: --map: expected two different ones of the varied parameters"),
    # nothing listens at port 9: refused at once (Client itself would wait its 10 s, "Timed out ...")
    (["--dask", "tcp://127.0.0.1:9"], "wire-sim: --dask: cannot reach the scheduler at tcp://127.0.0.1:9 "
                                      "(Connection refused)"),
    (["--dask", "tcp://no-such-host.invalid:8786"], "wire-sim: --dask: cannot reach the scheduler at "
                                                    "tcp://no-such-host.invalid:8786 ("),
])
def test_bad_sweep_arguments_give_one_line(tmp_path, arguments, reason):
    result, out = sweep(*arguments, tmp_path=tmp_path)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.startswith("wire-sim")]
    assert len(lines) == 1 and lines[0].startswith(reason), result.stderr
    assert not (out / "sweep.json").exists()


def test_sweep_on_a_dask_local_cluster_equals_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None, processes=True) as cluster:
        remote, remote_out = sweep("--dask", cluster.scheduler_address, tmp_path=tmp_path / "dask")
    local, local_out = sweep(tmp_path=tmp_path / "local")
    assert remote.returncode == 0, remote.stderr
    assert local.returncode == 0, local.stderr
    assert json.loads((remote_out / "sweep.json").read_text())["runs"] == \
        json.loads((local_out / "sweep.json").read_text())["runs"]
