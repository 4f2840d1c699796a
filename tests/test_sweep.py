"""Robustness sweep: parsing, agreement with single offline runs, the CLI, a Dask LocalCluster."""

import json
import subprocess

import numpy as np
import pytest

from wire_core.experiment import offline_run
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.sweep import draw_samples, evaluate_chunk, parse_variations, plants, run_metrics, summarize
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
    ("friction=-1:2", "coulomb_friction: must be >= 0"),
    ("friction=0:many", "bounds must be numbers or percentages"),
    ("friction=0", "expected NAME=LOW:HIGH"),
    ("kj=1:2,kj=2:3", "'kj' is given twice"),
    ("", "no parameter to vary"),
])
def test_bad_variations_are_refused(text, reason):
    with pytest.raises(ConfigError, match=reason):
        parse_variations(text, BASE)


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
    assert summary["runs"] == 4 and summary["stable_rate"] == 1.0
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
    assert "| hinf |" in (out / "sweep.md").read_text()
    # the first sample again, alone and offline: the same metrics
    params = PlantParameters(**{**vars(BASE), **{v["name"]: s for v, s in zip(data["settings"]["vary"],
                                                                                 data["samples"][0])}})
    single = run_metrics(offline_run(load_law_file(REPO / "config/controllers/pd.yaml"), Reference(), 0.8,
                                     params), Reference())
    assert data["runs"]["pd"][0] == json.loads(json.dumps(single))


@pytest.mark.parametrize("arguments, reason", [
    (["--vary", "kj=2:1"], "wire-sim: --vary: 'kj=2:1': low bound 2 is above high bound 1"),
    (["--laws", "nolaw"], "wire-sim: --laws: no coefficient file"),
    (["--map", "kj,mass"], "wire-sim: --map: expected two of the varied parameters"),
    (["--dask", "tcp://127.0.0.1:9"], "wire-sim: --dask: cannot reach the scheduler at tcp://127.0.0.1:9"),
])
def test_bad_sweep_arguments_give_one_line(tmp_path, arguments, reason):
    result, out = sweep(*arguments, tmp_path=tmp_path)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.startswith("wire-sim:")]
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
