"""Laws from other packages (entry points of the group wire_sim.laws, docs/plugins.md): the
example package's two laws (examples/wire_sim_example_laws, installed by make setup) offline and
in the graph, switched to and from at run time; broken plug-ins refused in one line each."""

import json
import shutil
import signal
import subprocess
import time
from dataclasses import fields

import numpy as np
import pytest
import yaml

from wire_bringup.parameters_client import ParameterClient
from wire_recorder_node.bagfile import read_messages_list
from wire_core import closed_loop
from wire_core.closed_loop import LoopSetup
from wire_core.controller import Controller, parse_schedule
from wire_core.dsp import Dsp, DspConfig
from wire_core.experiment import offline_run
from wire_core.laws import Measurement, build_law, known_laws, load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_core.validation import ConfigError
from wire_graph import wire_format

from conftest import REPO, LiveRun, SimulatedClock, node_logs

TICK = 200e-6
EXAMPLE_LAWS = REPO / "examples/wire_sim_example_laws/controllers"
PLUG_INS = ("example_pid", "example_adaptive")
BROKEN = {   # law -> (entry point, what the one line says)
    "broken_import": ("wire_sim_broken_laws.imports:MissingLaw",
                      "does not import: ModuleNotFoundError: No module named 'wire_sim_no_such_module'"),
    "broken_schema": ("wire_sim_broken_laws.laws:NoSchemaLaw", "has no schema"),
    "broken_update": ("wire_sim_broken_laws.laws:RaisingLaw", "update raised RuntimeError: estimate diverged"),
    "broken_kind": ("wire_sim_broken_laws.laws:design", "wire_sim_broken_laws.laws:design is not a ControlLaw subclass"),
    "broken_name": ("wire_sim_broken_laws.laws:RaisingLaw", "the class's name is 'broken_update', not the entry point's"),
    "broken_configure": ("wire_sim_broken_laws.laws:FailingDesignLaw", "configure raised ValueError: no solution"),
}
BROKEN_LAWS = '''
from wire_core.laws import ControlLaw
from wire_core.laws.pd import PdLaw


class NoSchemaLaw(ControlLaw):
    name = "broken_schema"

    def configure(self):
        pass


class RaisingLaw(PdLaw):
    name = "broken_update"

    def update(self, measurement, reference):
        raise RuntimeError("estimate\\ndiverged")


class LateRaisingLaw(PdLaw):
    """Runs well for 1000 samples (0.2 s), then raises: a failure in the middle of a run."""
    name = "broken_later"

    def update(self, measurement, reference):
        self.updates = getattr(self, "updates", 0) + 1
        if self.updates > 1000:
            raise RuntimeError("estimate diverged")
        return super().update(measurement, reference)


class FailingDesignLaw(PdLaw):
    name = "broken_configure"

    def configure(self, **coefficients):
        raise ValueError("no solution")


def design():
    return PdLaw
'''


def law_files(directory, *names):
    """``names`` (built-in or example laws) copied into ``directory``: a controllers_dir."""
    directory.mkdir(exist_ok=True)
    for name in names:
        source = EXAMPLE_LAWS if name in PLUG_INS else REPO / "config/controllers"
        shutil.copy(source / f"{name}.yaml", directory / f"{name}.yaml")
    return directory


@pytest.fixture
def broken_package(tmp_path, monkeypatch):
    """A package wire-sim-broken-laws on sys.path (a .dist-info importlib.metadata reads, as pip
    writes it) declaring the broken laws, and a coefficient file for each."""
    site = tmp_path / "site"
    (site / "wire_sim_broken_laws").mkdir(parents=True)
    (site / "wire_sim_broken_laws/__init__.py").write_text("")
    (site / "wire_sim_broken_laws/imports.py").write_text("import wire_sim_no_such_module\n")
    (site / "wire_sim_broken_laws/laws.py").write_text(BROKEN_LAWS)
    info = site / "wire_sim_broken_laws-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: wire-sim-broken-laws\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[wire_sim.laws]\n" + "".join(f"{law} = {point}\n" for law, (point, _) in BROKEN.items())
        + "broken_later = wire_sim_broken_laws.laws:LateRaisingLaw\n")
    files = tmp_path / "broken"
    files.mkdir()
    pd = yaml.safe_load((REPO / "config/controllers/pd.yaml").read_text())
    for law in (*BROKEN, "broken_later"):
        (files / f"{law}.yaml").write_text(yaml.safe_dump({"law": law, "sample_period": TICK,
                                                           "coefficients": pd["coefficients"]}))
    monkeypatch.syspath_prepend(str(site))
    return site, files


def stepwise(laws, ticks, active=None, schedule=""):
    controller = Controller(laws, Reference(), active=active, schedule=parse_schedule(schedule))
    return simulate(WirePlant(PlantParameters.identified(), tick=TICK), Dsp(DspConfig(), TICK), controller, ticks)


def assert_same_trace(trace, expected):
    for field in fields(expected):
        assert np.array_equal(trace[field.name] if isinstance(trace, np.ndarray) else getattr(trace, field.name),
                              getattr(expected, field.name)), field.name


def graph_files(tmp_path, *names, extra=None):
    laws = law_files(tmp_path / "controllers", *names)
    for path in (extra.glob("*.yaml") if extra else []):
        shutil.copy(path, laws / path.name)
    params = tmp_path / "graph.yaml"
    params.write_text(yaml.safe_dump({"wire_controller": {"ros__parameters": {"controllers_dir": str(laws)}}}))
    return params


def graph_run(env, tmp_path, params, *args, stderr=None):
    """The summary and the trace of a run (its stderr lines appended to ``stderr``, if given)."""
    trace = tmp_path / "trace.csv"
    result = subprocess.run(["wire-sim", "run", "--json", "--params", str(params), "--trace", str(trace), *args],
                            env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    if stderr is not None:
        stderr.extend(result.stderr.splitlines())
    return json.loads(result.stdout), np.genfromtxt(trace, delimiter=",", names=True)


def test_the_example_package_is_installed_as_plug_ins():
    assert {"example_pid", "example_adaptive", "pd", "observer"} <= set(known_laws())
    with pytest.raises(ConfigError, match="unknown law 'fuzzy' .*example_adaptive, example_pid"):
        build_law({"law": "fuzzy", "sample_period": TICK, "coefficients": {}})
    with pytest.raises(ConfigError, match="coefficients.ki: must be > 0"):
        build_law({"law": "example_pid", "sample_period": TICK, "coefficients": {
            "kp": 1.0, "ki": 0.0, "kd": 0.0, "derivative_time_constant": 1e-3, "tracking_time_constant": 0.1}})
    with pytest.raises(ConfigError, match="coefficients.max_gain: missing for law example_adaptive"):
        build_law({"law": "example_adaptive", "sample_period": TICK, "coefficients": {"kp": 1.0}})


def test_pid_form_is_the_pid_recurrence_with_back_calculation():
    """The example PID's LawForm against the PID written out sample by sample, through saturation."""
    law = load_law_file(EXAMPLE_LAWS / "example_pid.yaml")
    c = {key: float(value) for key, value in law.coefficients.items()}
    T, tau = law.sample_period, c["derivative_time_constant"]
    rng = np.random.default_rng(3)
    angles, references = rng.normal(0.0, 0.3, 400), np.repeat(rng.uniform(-1.0, 1.0, 8), 50)
    integral = derivative = previous = 0.0
    saturated = 0
    for y, r in zip(angles, references):
        derivative = ((2 * tau - T) * derivative + 2.0 * (y - previous)) / (2 * tau + T)
        expected = c["kp"] * (r - y) + c["ki"] * integral - c["kd"] * derivative
        u = law.update(Measurement(0.0, y), r)
        assert u == pytest.approx(expected, rel=1e-12, abs=1e-12)
        applied = min(max(u, -1.0), 1.0)
        law.track(applied)
        saturated += applied != u
        integral += T * (r - y) + T / c["tracking_time_constant"] * (applied - u) / c["ki"]
        previous = y
    assert saturated > 50       # the anti-windup path ran


def test_adaptive_gain_follows_its_rule_and_stops_on_saturation():
    law = load_law_file(EXAMPLE_LAWS / "example_adaptive.yaml")
    c = {key: float(value) for key, value in law.coefficients.items()}
    T, tau = law.sample_period, c["derivative_time_constant"]
    rng = np.random.default_rng(4)
    gain, derivative, previous, saturated = c["kp"], 0.0, 0.0, 0
    for y, r in zip(rng.normal(0.0, 0.2, 400), np.repeat(rng.uniform(-0.8, 0.8, 8), 50)):
        derivative = ((2 * tau - T) * derivative + 2.0 * (y - previous)) / (2 * tau + T)
        previous = y
        u = law.update(Measurement(0.0, y), r)
        assert u == pytest.approx(gain * (r - y) - c["kd"] * derivative, rel=1e-12, abs=1e-12)
        applied = min(max(u, -1.0), 1.0)
        law.track(applied)
        if applied == u:
            step = T * (c["adaptation_rate"] * (r - y) ** 2 - c["leakage"] * (gain - c["kp"]))
            gain = min(max(gain + step, c["kp"]), c["max_gain"])
        saturated += applied != u
        assert law.gain == pytest.approx(gain, rel=1e-12)
    assert saturated > 20 and c["kp"] < gain


def test_a_law_form_plug_in_runs_compiled_the_same_to_the_bit_and_an_update_only_one_does_not():
    pid = load_law_file(EXAMPLE_LAWS / "example_pid.yaml")
    expected = stepwise(load_law_file(EXAMPLE_LAWS / "example_pid.yaml"), 4000)
    assert_same_trace(closed_loop.run(LoopSetup.of(pid, Reference()), PlantParameters.identified(), 4000), expected)
    assert np.max(np.abs(expected.command)) == 1.0        # the edge saturates: the anti-windup ran
    with pytest.raises(ConfigError, match="law example_adaptive: no LawForm") as refused:
        LoopSetup.of(load_law_file(EXAMPLE_LAWS / "example_adaptive.yaml"), Reference())
    assert "\n" not in str(refused.value)


@pytest.mark.parametrize("law", PLUG_INS)
def test_plug_in_in_the_graph_equals_the_offline_loop(law, ros_env, tmp_path):
    """Compiled (example_pid) and step by step (both): the graph adds transport only."""
    params = graph_files(tmp_path, "pd", law)
    summary, trace = graph_run(ros_env, tmp_path, params, "--law", law, "--duration", "0.4")
    assert summary["laws"][law]["tick_share"] == 1.0
    assert_same_trace(trace, stepwise(load_law_file(EXAMPLE_LAWS / f"{law}.yaml"), len(trace)))
    if law == "example_pid":
        compiled = closed_loop.run(LoopSetup.of(load_law_file(EXAMPLE_LAWS / f"{law}.yaml"), Reference()),
                                   PlantParameters.identified(), len(trace))
        assert_same_trace(trace, compiled)
    # offline_run (wire-sim compare, wire_sim.simulate) takes the compiled loop or, without a
    # LawForm, the step-by-step one: the graph's samples either way
    assert_same_trace(trace, offline_run(load_law_file(EXAMPLE_LAWS / f"{law}.yaml"), Reference(), 0.4))


def test_scheduled_switches_to_and_from_plug_ins(ros_env, tmp_path):
    names = ("pd", "smc", *PLUG_INS)
    params = graph_files(tmp_path, *names)
    schedule = "0.5:example_adaptive,1.0:example_pid,1.5:smc,2.0:example_pid,2.5:pd"
    summary, trace = graph_run(ros_env, tmp_path, params, "--law", "pd", "--switch", schedule, "--duration", "3.0")
    assert {name: law["first_tick"] for name, law in summary["laws"].items()} == {
        "pd": 0, "example_adaptive": 2500, "example_pid": 5000, "smc": 7500}
    laws = {name: load_law_file((EXAMPLE_LAWS if name in PLUG_INS else REPO / "config/controllers") / f"{name}.yaml")
            for name in names}
    assert_same_trace(trace, stepwise(laws, len(trace), "pd", schedule))
    command = trace["command"]
    for tick in (2500, 5000, 7500, 10000, 12500):      # bumpless: no step larger than those just before
        before = np.max(np.abs(np.diff(command[tick - 50:tick])))
        assert abs(command[tick] - command[tick - 1]) <= max(before, 0.05), tick
    assert np.max(np.abs(trace["load_angle"])) < 1.5


@pytest.mark.parametrize("law", BROKEN)
def test_a_broken_plug_in_is_one_line_naming_package_and_law(law, broken_package):
    site, files = broken_package
    with pytest.raises(ConfigError) as refused:
        load_law_file(files / f"{law}.yaml")
    message = str(refused.value)
    assert "\n" not in message
    assert message.startswith(f"{files / law}.yaml: law: plug-in law '{law}' (package wire-sim-broken-laws, "
                              f"entry point {law} = {BROKEN[law][0]}): {BROKEN[law][1]}")
    assert {"example_pid", *BROKEN} <= set(known_laws())           # the others still load
    assert load_law_file(EXAMPLE_LAWS / "example_pid.yaml").name == "example_pid"


def test_a_broken_plug_in_at_start_up_is_one_line(ros_env, tmp_path, broken_package):
    site, files = broken_package
    env = dict(ros_env, PYTHONPATH=f"{site}:{ros_env['PYTHONPATH']}")
    params = graph_files(tmp_path, "pd", extra=files)
    result = subprocess.run(["wire-sim", "run", "--params", str(params), "--law", "broken_update",
                             "--duration", "0.2"], env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "plug-in law 'broken_update' (package wire-sim-broken-laws" in result.stderr
    assert "update raised RuntimeError: estimate diverged" in result.stderr
    scheduled = subprocess.run(["wire-sim", "run", "--params", str(params), "--switch", "0.1:broken_update",
                                "--duration", "0.2"], env=env, capture_output=True, text=True, timeout=120)
    assert scheduled.returncode == 2 and scheduled.stderr.count("\n") == 1, scheduled.stderr   # why, not "unknown law"
    assert scheduled.stderr.startswith("wire-sim: wire_controller: switch_schedule: law broken_update: ")
    assert "update raised RuntimeError: estimate diverged" in scheduled.stderr


def test_a_law_that_fails_in_the_middle_of_a_run_hands_back_to_the_last_good_one(ros_env, tmp_path, broken_package):
    """broken_later raises at its 1001st update: on that same sample pd takes over bumplessly, the
    controller logs one line, the run goes on, and the graph equals the offline loop to the bit."""
    site, files = broken_package
    env = dict(ros_env, PYTHONPATH=f"{site}:{ros_env['PYTHONPATH']}")
    params = graph_files(tmp_path, "pd", extra=files)
    logs, terminal = tmp_path / "logs", []
    summary, trace = graph_run(env, tmp_path, params, "--law", "pd", "--switch", "0.3:broken_later",
                               "--duration", "1.0", "--log-dir", str(logs), stderr=terminal)
    assert {name: law["first_tick"] for name, law in summary["laws"].items()} == {"pd": 0, "broken_later": 1500}
    failures = [line for line in node_logs(logs).splitlines() if "failed" in line]
    assert len(failures) == 1, failures
    line = "law broken_later failed: update raised RuntimeError: estimate diverged; back to law pd at t = 0.5000 s"
    assert failures[0].endswith(line)
    assert f"wire-sim: wire_controller: {line}" in terminal, terminal   # on the terminal too
    laws = {"pd": load_law_file(REPO / "config/controllers/pd.yaml"),
            "broken_later": load_law_file(files / "broken_later.yaml")}
    expected = stepwise(laws, len(trace), "pd", "0.3:broken_later")
    assert_same_trace(trace, expected)
    command = trace["command"]
    assert abs(command[2500] - command[2499]) <= max(np.max(np.abs(np.diff(command[2450:2500]))), 0.05)
    assert np.max(np.abs(trace["load_angle"])) < 1.5


def call(env, *args):
    return subprocess.run(["wire-sim", *args, "--domain-id", env["ROS_DOMAIN_ID"]], env=env,
                          capture_output=True, text=True, timeout=60)


def test_run_time_switches_to_and_from_plug_ins_and_refused_broken_ones(ros_env, tmp_path, broken_package):
    """Live switches through the parameter service: each plug-in comes in and hands back bumplessly,
    the trace equals the offline loop switched on the same ticks; a switch to a broken plug-in
    is one line naming it, and the running law stays. broken_later fails 0.2 s after it comes in
    and hands back to pd; a switch to it a second later is refused, naming why."""
    site, files = broken_package
    env = dict(ros_env, PYTHONPATH=f"{site}:{ros_env['PYTHONPATH']}")
    params = graph_files(tmp_path, "pd", *PLUG_INS, extra=files)
    logs, bag, trace_file = tmp_path / "logs", tmp_path / "bag", tmp_path / "trace.csv"
    with LiveRun(env, "--params", str(params), "--duration", "0", "--json", "--real-time-factor", "1",
                 "--log-dir", str(logs), "--bag", str(bag), "--trace", str(trace_file),
                 "--domain-id", env["ROS_DOMAIN_ID"]) as run:   # until stopped: however long the calls take
        run.wait_running()
        failed = "law: law broken_later failed: update raised RuntimeError: estimate diverged (reload its file"
        for law, refused in (("example_adaptive", None), ("broken_update", "broken"), ("example_pid", None),
                             ("broken_import", "broken"), ("pd", None), ("broken_schema", "broken"),
                             ("broken_later", None), ("broken_later", failed)):
            time.sleep(0.5)   # each call finds the graph anew: about a second apart
            result = call(env, "switch", law)
            if refused == "broken":
                assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
                assert f"plug-in law '{law}' (package wire-sim-broken-laws" in result.stderr
                assert BROKEN[law][1] in result.stderr
            elif refused:
                assert result.returncode == 2 and result.stderr.count("\n") == 1 and refused in result.stderr, \
                    result.stderr
            else:
                assert result.returncode == 0, result.stderr
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 130, stderr
    summary = json.loads(stdout)
    assert set(summary["laws"]) == {"pd", *PLUG_INS, "broken_later"}
    failures = [line for line in node_logs(logs).splitlines() if "broken_later failed" in line]
    assert len(failures) == 1 and "; back to law pd at t = " in failures[0], failures
    skipped = [line for line in node_logs(logs).splitlines() if "skipped" in line]
    assert len(skipped) == len(BROKEN)
    for law, (point, reason) in BROKEN.items():
        assert sum(f"plug-in law '{law}' (package wire-sim-broken-laws, entry point {law} = {point}): {reason}"
                   in line for line in skipped) == 1
    # the law of every tick's command, from the bag: a switch takes effect on a sample boundary
    commands = [wire_format.decode_command(data) for topic, _, _, data in read_messages_list(bag)[0]
                if topic == "/controller/command"]
    in_charge = [law for _, _, _, law, _, _ in commands]
    switches = [(i, law) for i, law in enumerate(in_charge) if i and law != in_charge[i - 1]]
    assert [law for _, law in switches] == ["example_adaptive", "example_pid", "pd", "broken_later", "pd"]
    trace = np.genfromtxt(trace_file, delimiter=",", names=True)
    schedule = ",".join(f"{(commands[i][0] - 1000) * 1e-9!r}:{law}" for i, law in switches)   # 1 us before its sample
    laws = {name: load_law_file((EXAMPLE_LAWS if name in PLUG_INS else REPO / "config/controllers") / f"{name}.yaml")
            for name in ("pd", *PLUG_INS)}
    laws["broken_later"] = load_law_file(files / "broken_later.yaml")
    assert_same_trace(trace, stepwise(laws, len(trace), "pd", schedule))


def test_a_law_with_an_update_of_its_own_over_a_law_form_runs_step_by_step(broken_package):
    """broken_later is a PdLaw whose update is its own: never the compiled PD (which would not
    fail), and offline_run gives the step-by-step loop's samples, its failure and fallback included."""
    site, files = broken_package
    later = load_law_file(files / "broken_later.yaml")
    assert not later.compiled and load_law_file(REPO / "config/controllers/pd.yaml").compiled
    with pytest.raises(ConfigError, match="^law broken_later: an update of its own over its LawForm"):
        LoopSetup.of(later, Reference())
    laws = {"pd": load_law_file(REPO / "config/controllers/pd.yaml"), "broken_later": later}
    offline = offline_run(load_law_file(files / "broken_later.yaml"), Reference(), 0.4)
    assert_same_trace(offline, stepwise({"broken_later": laws["broken_later"]}, len(offline)))
    assert np.all(offline.command[1001:] == 0.0) and np.any(offline.command[:1000] != 0.0)   # safe state


def test_compare_takes_a_python_update_law_without_loop_figures():
    from wire_core.report import markdown, run_case
    result = run_case(str(EXAMPLE_LAWS / "example_adaptive.yaml"), "square", 0.5)
    assert result.stable and result.metrics["pole_radius"] is None and result.metrics["steady_state_error"] > 0
    assert "| example_adaptive |" in markdown([result], 0.5) and "| n/a | n/a | n/a | n/a |" in markdown([result], 0.5)


def test_reload_of_a_plug_in_runs_its_code_as_it_is_now(ros_env, tmp_path, broken_package):
    """A plug-in's module edited during a run, then `reload` of its file: the law switched to runs
    the new code (the command it gives changes from 0.25 to -0.125), not the code imported at
    start-up."""
    site, _ = broken_package
    module = site / "wire_sim_broken_laws/constant.py"
    source = ("from wire_core.laws.pd import PdLaw\n\nVALUE = {}\n\n\nclass ConstantLaw(PdLaw):\n"
              "    name = 'constant'\n\n    def update(self, measurement, reference):\n        return VALUE\n")
    module.write_text(source.format(0.25))
    with open(site / "wire_sim_broken_laws-0.1.dist-info/entry_points.txt", "a") as points:
        points.write("constant = wire_sim_broken_laws.constant:ConstantLaw\n")
    laws = law_files(tmp_path / "controllers", "pd")
    pd = yaml.safe_load((REPO / "config/controllers/pd.yaml").read_text())
    (laws / "constant.yaml").write_text(yaml.safe_dump({"law": "constant", "sample_period": TICK,
                                                        "coefficients": pd["coefficients"]}))
    params = tmp_path / "graph.yaml"
    params.write_text(yaml.safe_dump({"wire_controller": {"ros__parameters": {
        "controllers_dir": str(laws), "bumpless_time_constant": 0.0}}}))
    env = dict(ros_env, PYTHONPATH=f"{site}:{ros_env['PYTHONPATH']}", PYTHONDONTWRITEBYTECODE="1")
    trace = tmp_path / "trace.csv"
    with LiveRun(env, "--params", str(params), "--duration", "0", "--real-time-factor", "1", "--json",
                 "--trace", str(trace)) as run, SimulatedClock(env) as clock:   # until stopped, by simulated time
        run.wait_running()
        clock.wait_until(0.5, run)
        module.write_text(source.format(-0.125))
        with ParameterClient(int(env["ROS_DOMAIN_ID"])) as client:   # one discovery for both changes
            assert client.set("wire_controller", "reload", "constant") is None
            assert client.set("wire_controller", "law", "constant") is None
        clock.wait_until(clock.wait_until(1e-9, run) + 0.2, run)   # the new code in charge for 0.2 s
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 130, stderr
    assert "constant" in json.loads(stdout)["laws"]
    commands = np.genfromtxt(trace, delimiter=",", names=True)["command"]
    assert commands[-1] == -0.125 and 0.25 not in commands


def test_the_runs_of_the_plug_in_page_run_as_written(ros_env):
    """Every `wire-sim run` line of docs/plugins.md, typed from the repository's root (a short
    duration added): it runs its law."""
    page = (REPO / "docs/plugins.md").read_text()
    lines = [line.split("#")[0].split() for line in page.splitlines() if line.startswith("wire-sim run ")]
    assert lines
    for words in lines:
        result = subprocess.run([*words, "--duration", "0.2", "--json"], env=ros_env, capture_output=True, text=True,
                                timeout=120, cwd=REPO)
        assert result.returncode == 0, f"{' '.join(words)}: {result.stderr}"
        assert json.loads(result.stdout)["law"] == words[words.index("--law") + 1]
