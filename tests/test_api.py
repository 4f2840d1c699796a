"""The Python API (wire_sim) and the example scripts that use it (issue 16, part 2).

References: the ROS graph's recorded bag of the same run (a second implementation of the loop,
over DDS), the compiled loop's single-plant path against the sweep's many-plant path, the
committed coefficient file of the CLI's design, the plant node's parameter defaults.
"""

import doctest
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

import wire_sim as ws
from wire_core.plant import PlantParameters
from wire_core.simulation import Trace

from conftest import REPO

EXAMPLES = REPO / "examples"


def test_plant_defaults_files_and_changes(tmp_path):
    assert ws.plant() == PlantParameters.identified()
    changed = ws.plant(wire_stiffness=4000.0, backlash=0.5e-3)
    assert (changed.wire_stiffness, changed.backlash, changed.motor_mass) == (4000.0, 0.5e-3,
                                                                              PlantParameters.identified().motor_mass)
    file = tmp_path / "plant.yaml"
    file.write_text(yaml.safe_dump({"wire_plant": {"ros__parameters": {"coulomb_friction": 3.0, "duration": 2.0}}}))
    assert ws.plant(file, backlash=0.0).coulomb_friction == 3.0 and ws.plant(file, backlash=0.0).backlash == 0.0
    with pytest.raises(ws.ConfigError, match=r"^wire_stiffness: must be in \[1, 1e\+07\] \(got -1.0\)$"):
        ws.plant(wire_stiffness=-1.0)
    with pytest.raises(ws.ConfigError, match=r"^law: no coefficient file .*/fuzzy.yaml for law 'fuzzy'$"):
        ws.law("fuzzy")


def test_simulate_equals_the_graph_run_read_from_its_bag(tmp_path, ros_env):
    """The offline run and the composed graph's recorded run of the same law, reference and plant,
    read back with read_bag: the same trace, to the bit."""
    bag = tmp_path / "bag"
    plant = {"wire_stiffness": 4500.0, "coulomb_friction": 4.0}
    params = tmp_path / "graph.yaml"
    params.write_text(yaml.safe_dump({"wire_plant": {"ros__parameters": plant}}))
    ran = subprocess.run(["wire-sim", "run", "--law", "smc", "--reference", "sine", "--duration", "1",
                          "--params", str(params), "--bag", str(bag), "--json"], env=ros_env, capture_output=True,
                         text=True, timeout=300)
    assert ran.returncode == 0, ran.stderr
    recorded = ws.read_bag(bag)
    offline = ws.simulate(ws.law("smc"), ws.reference("sine"), duration=1.0, plant=ws.plant(**plant))
    assert recorded.law == "smc" and recorded.reference == offline.reference and recorded.plant == offline.plant
    for name, column in offline.arrays().items():
        assert np.array_equal(recorded.arrays()[name], column), name
    summary = json.loads(ran.stdout)
    assert recorded.metrics["steady_state_error"] == pytest.approx(summary["steady_state_error"], rel=1e-12)


def test_the_run_as_arrays_and_as_a_dataframe():
    run = ws.simulate("pd", duration=0.2)
    arrays = run.arrays()
    assert list(arrays) == [f for f in Trace.__dataclass_fields__] and len(arrays["time"]) == 1000
    assert np.array_equal(run.error, arrays["reference"] - arrays["load_angle"])
    frame = run.dataframe()
    assert frame.index.name == "time" and np.array_equal(frame.index.to_numpy(), arrays["time"])
    assert np.array_equal(frame["command"].to_numpy(), arrays["command"])


def test_sweep_in_process_and_on_a_pool_equal_single_runs():
    """The sweep's many-plant kernel against one ws.simulate per plant (the single-plant kernel)."""
    local = ws.sweep(["pd", "hinf"], vary={"wire_stiffness": (3000.0, 9000.0)}, n=3, seed=4, duration=1.0,
                     workers=1)
    pooled = ws.sweep(["pd", "hinf"], vary="kj=3000:9000", n=3, seed=4, duration=1.0, workers=2)
    assert local.runs == pooled.runs and local.summary == pooled.summary
    for name in ("pd", "hinf"):
        for stiffness, result in zip(local.samples[:, 0], local.runs[name]):
            single = ws.simulate(name, duration=1.0, plant=ws.plant(wire_stiffness=stiffness)).metrics
            assert result["stable"] == single["stable"]
            assert result["steady_state_error"] == pytest.approx(single["steady_state_error"], rel=1e-9, abs=1e-12)
    with pytest.raises(ws.ConfigError, match="^--vary: unknown plant parameter 'stiffness'"):
        ws.sweep(["pd"], vary="stiffness=1:2", n=2)


def test_design_hinf_is_the_committed_design_and_takes_changes(tmp_path):
    designed = ws.design_hinf()
    written = designed.write(tmp_path / "hinf.yaml")
    assert written.read_bytes() == (REPO / "config/controllers/hinf.yaml").read_bytes()
    softer = ws.design_hinf(rho=800.0)
    assert softer.document["provenance"]["weights"]["rho"] == 800.0 and softer.gamma < designed.gamma < 1.0
    assert ws.linear_loop(softer.law()).stable
    on_plant = ws.design_hinf(plant=ws.plant(wire_stiffness=4226.0))
    assert on_plant.document["provenance"]["plant"]["parameters"]["wire_stiffness"] == 4226.0
    assert on_plant.document["provenance"]["loop"]["plant"] == "linear plant of the given 2-mass parameters"
    with pytest.raises(ws.ConfigError, match="^rhoo: not a design input"):
        ws.design_hinf(rhoo=1.0)


def run_example(name, *args, cwd, env=None):
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_example_compare_laws(tmp_path):
    out = run_example("compare_laws.py", "--laws", "pd,hinf", cwd=tmp_path)
    assert (tmp_path / "compare_laws.png").stat().st_size > 10_000
    for name in ("pd", "hinf"):
        error = ws.simulate(name).metrics["steady_state_error"]
        assert f"{name:8s} steady-state error {1e3 * error:.2f} mrad" in out


def test_example_design_rho(tmp_path):
    out = run_example("design_rho.py", "--rho", "800", "--out", "rho.png", cwd=tmp_path)
    assert (tmp_path / "rho.png").stat().st_size > 10_000
    assert f"rho 800: gamma {ws.design_hinf(rho=800.0).gamma:.3f}" in out


def test_example_monte_carlo(tmp_path):
    out = run_example("monte_carlo.py", "--laws", "hinf", "--n", "6", cwd=tmp_path)
    assert (tmp_path / "monte_carlo.png").stat().st_size > 10_000
    assert "hinf     stable 6/6, tracks 6/6" in out


def test_example_bag_tracking_error(tmp_path, ros_env):
    bag = tmp_path / "bag"
    ran = subprocess.run(["wire-sim", "run", "--law", "observer", "--duration", "1", "--bag", str(bag)], env=ros_env,
                         capture_output=True, text=True, timeout=300)
    assert ran.returncode == 0, ran.stderr
    out = run_example("bag_tracking_error.py", bag, cwd=tmp_path, env=ros_env)
    assert (tmp_path / "bag_tracking_error.png").stat().st_size > 10_000
    rms = np.sqrt(np.mean(ws.read_bag(bag).error ** 2))
    assert out.startswith(f"{bag}: law observer, 5000 ticks, RMS error {rms:.4f} rad")


def test_the_api_reference_is_generated_from_the_current_docstrings_and_its_example_runs():
    done = subprocess.run([sys.executable, str(REPO / "tools/api_docs.py"), "--check"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    tried = doctest.testmod(ws)
    assert tried.attempted >= 3 and tried.failed == 0
    documented = (REPO / "docs/api.md").read_text()
    assert all(f"`{name}" in documented for name in ws.__all__)


def test_bad_arguments_are_one_line_before_any_work(tmp_path):
    with pytest.raises(ws.ConfigError, match="^wire_stiffnes: not a plant parameter"):
        ws.plant(wire_stiffnes=1.0)
    with pytest.raises(ws.ConfigError, match=r"^rho: must be > 0 \(got -1.0\)$"):
        ws.design_hinf(rho=-1.0)
    with pytest.raises(ws.ConfigError, match=r"^sample_period: must be > 0 \(got -0.0002\)$"):
        ws.design_hinf(sample_period=-2e-4)
    with pytest.raises(ws.ConfigError, match=r"^duration: must be in \[0.0002, 3600\] s: at least one 0.0002 s tick "
                                             r"\(got 0.0\)$"):
        ws.simulate("pd", duration=0.0)
    controllers = tmp_path / "controllers"
    controllers.mkdir()
    for name, folder in (("pd", REPO / "config/controllers"), ("example_adaptive", EXAMPLES / "wire_sim_example_laws/controllers")):
        (controllers / f"{name}.yaml").write_text((folder / f"{name}.yaml").read_text())
    calls = []
    with pytest.raises(ws.ConfigError, match="^--laws: law 'example_adaptive' has a Python update"):
        ws.sweep("pd,example_adaptive", n=2, controllers_dir=controllers, workers=1,
                 progress=lambda *done: calls.append(done))
    assert calls == []


@pytest.mark.parametrize("call, message", [
    (lambda: ws.simulate("pd", duration=1e12), r"^duration: must be in \[0.0002, 3600\] s"),
    (lambda: ws.simulate("pd", duration=float("nan")), r"^duration: must be finite \(got nan\)$"),
    (lambda: ws.simulate("pd", duration="4"), r"^duration: must be a number \(got '4'\)$"),
    (lambda: ws.simulate("pd", reference=3), r"^reference: must be a Reference \(wire_sim.reference\(\)\), a shape's name"),
    (lambda: ws.simulate("pd", reference="sawtooth"), r"^reference.shape: must be one of sine, square, step, triangle"),
    (lambda: ws.simulate(5), r"^control_law: must be a ControlLaw"),
    (lambda: ws.simulate("pd", plant=5), r"^plant: must be PlantParameters"),
    (lambda: ws.law(5), r"^source: must be a law's name, a coefficient file's path or a coefficient document \(got int 5\)$"),
    (lambda: ws.plant(5), r"^file: must be a path \(got int 5\)$"),
    (lambda: ws.plant("plant\x00.yaml"), r"^file: a path cannot hold a NUL byte"),
    (lambda: ws.plant(wire_stiffness="6000"), r"^wire_stiffness: must be a number \(got '6000'\)$"),
    (lambda: ws.reference(frequency=True), r"^reference.frequency: must be a number \(got True\)$"),
    (lambda: ws.sweep("pd", n=0), r"^--n: must be in 1..1000000 \(got 0\)$"),
    (lambda: ws.sweep("pd", seed=-1), r"^--seed: must be in 0..4294967295 \(got -1\)$"),
    (lambda: ws.sweep("pd", n=2.5), r"^--n: must be a whole number \(got 2.5\)$"),
    (lambda: ws.sweep("pd", duration=1e9), r"^--duration: must be in \[0.0002, 3600\] s"),
    (lambda: ws.sweep(5), r"^--laws: must be law names"),
    (lambda: ws.read_bag(5), r"^path: must be a path \(got int 5\)$"),
    (lambda: ws.read_bag("/nonexistent/bag"), r"^/nonexistent/bag: no such bag"),   # a BagError, a ConfigError
    (lambda: ws.sweep("pd", vary={"kj": 5}), r"^--vary: 'kj': must be a \(low, high\) pair \(got 5\)$"),
    (lambda: ws.design_hinf().write("x.yaml", overwrite="no"), r"^overwrite: must be True or False"),
    (lambda: ws.linear_loop("pd", plant="/nonexistent/plant.yaml"), r"^/nonexistent/plant.yaml: no such file$"),
])
def test_wrong_types_and_values_are_one_line(call, message):
    """Wrong types and out-of-range values in the API are one ConfigError line, the rule the CLI
    and the nodes apply (wire_core.validation), before any work."""
    with pytest.raises(ws.ConfigError, match=message) as error:
        call()
    assert "\n" not in str(error.value)


def test_a_shape_name_is_a_reference():
    """``reference="sine"`` is the paper's 0.5 Hz, 1 rad sine, as ws.reference("sine") is."""
    by_name, by_object = ws.simulate("pd", reference="sine", duration=0.2), ws.simulate(
        "pd", reference=ws.reference("sine"), duration=0.2)
    assert by_name.reference == by_object.reference
    assert np.array_equal(by_name.trace.load_angle, by_object.trace.load_angle)


def test_a_design_is_written_by_the_output_policy(tmp_path):
    """HinfDesign.write refuses a file that exists (one line, the file untouched), replaces it with
    overwrite=True atomically (no temporary file left), and refuses a folder."""
    design = ws.design_hinf()
    target = tmp_path / "mine.yaml"
    target.write_text("mine\n")
    with pytest.raises(ws.ConfigError, match=rf"^path: {target} exists already; name another, or give "
                                             r"overwrite=True to replace it$"):
        design.write(target)
    assert target.read_text() == "mine\n"
    design.write(target, overwrite=True)
    assert target.read_bytes() == (REPO / "config/controllers/hinf.yaml").read_bytes()
    assert sorted(path.name for path in tmp_path.iterdir()) == ["mine.yaml"]
    with pytest.raises(ws.ConfigError, match=rf"^path: {tmp_path} is a folder; name a file$"):
        design.write(tmp_path, overwrite=True)


def test_a_python_update_law_runs_step_by_step_and_keeps_its_state_to_itself():
    """The example adaptive law (no LawForm): ws.simulate runs a copy, so two runs of one law
    object are the same run, and the law object is left as it was loaded."""
    adaptive = ws.law(EXAMPLES / "wire_sim_example_laws/controllers/example_adaptive.yaml")
    first, second = (ws.simulate(adaptive, duration=0.5) for _ in range(2))
    for name, column in first.arrays().items():
        assert np.array_equal(second.arrays()[name], column), name
    assert np.max(np.abs(first.trace.command)) > 0.1
