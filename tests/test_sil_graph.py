"""Software in the loop in the graph (wire-sim run --sil): laws run as their generated C in the
controller node, started as a user starts them.

References: the same run without --sil (its recorded lockstep bytes), the offline loop of the core
with the same laws and schedule, the float32 compiled loop.
"""

import json
import subprocess

import numpy as np
import pytest

from wire_recorder_node.bagfile import read_messages_list
from wire_bringup.replay import LOCKSTEP_TOPICS
from wire_core.controller import Controller, parse_schedule
from wire_core.dsp import Dsp, DspConfig
from wire_core.experiment import offline_run
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate

from conftest import REPO

TICK = 200e-6
EVERY_LAW = "0.2:hinf,0.4:smc,0.6:observer,0.8:hinf_paper,1.0:identify,1.2:identify_triangle,1.4:pd"


def run(env, *args):
    result = subprocess.run(["wire-sim", "run", "--json", *args], env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def lockstep_messages(bag) -> dict:
    messages, error = read_messages_list(bag, topics=LOCKSTEP_TOPICS)
    assert error is None
    return {topic: [(time, data) for name, _, time, data in messages if name == topic] for topic in LOCKSTEP_TOPICS}


def test_every_law_as_its_c_records_the_same_bytes_as_the_python_laws(tmp_path, ros_env):
    """Every law of config/controllers, switched through, in C (--sil: the run's laws) and in
    Python: the same bytes on every lockstep topic, command and law name included."""
    bags = {}
    for kind, flags in (("python", []), ("c", ["--sil"])):
        bags[kind] = tmp_path / kind
        summary = run(ros_env, "--switch", EVERY_LAW, "--duration", "1.6", "--bag", str(bags[kind]), *flags)
        assert summary["lost_messages"] == 0
    assert summary["sil"] == {"laws": ["pd", "hinf", "smc", "observer", "hinf_paper", "identify", "identify_triangle"],
                              "precision": "double", "realization": "designed"}
    python, c = lockstep_messages(bags["python"]), lockstep_messages(bags["c"])
    for topic in LOCKSTEP_TOPICS:
        assert len(c[topic]) >= 7000 and c[topic] == python[topic], topic


def test_a_schedule_between_c_and_python_laws_is_the_offline_loop_and_bumpless(tmp_path, ros_env):
    trace_file = tmp_path / "trace.csv"
    schedule = "0.3:pd,0.6:smc,0.9:observer,1.2:hinf"
    summary = run(ros_env, "--law", "hinf", "--switch", schedule, "--sil", "hinf,smc", "--duration", "1.5",
                  "--trace", str(trace_file))
    assert summary["sil"]["laws"] == ["hinf", "smc"]
    trace = np.genfromtxt(trace_file, delimiter=",", names=True)
    laws = {name: load_law_file(REPO / "config/controllers" / f"{name}.yaml") for name in ("pd", "observer", "smc", "hinf")}
    controller = Controller(laws, Reference(), active="hinf", schedule=parse_schedule(schedule))
    offline = simulate(WirePlant(PlantParameters.identified(), tick=TICK), Dsp(DspConfig(), TICK), controller,
                       len(trace))
    assert np.array_equal(trace["command"], offline.command) and np.array_equal(trace["load_angle"], offline.load_angle)
    for moment, _ in parse_schedule(schedule):
        k = round(moment / TICK)
        assert abs(trace["command"][k] - trace["command"][k - 1]) < 1e-12, moment


def test_the_float_c_in_the_graph_is_the_float32_loop(tmp_path, ros_env):
    trace_file = tmp_path / "trace.csv"
    run(ros_env, "--law", "hinf", "--sil", "--sil-precision", "float", "--sil-realization", "delta",
        "--duration", "1.0", "--trace", str(trace_file))
    trace = np.genfromtxt(trace_file, delimiter=",", names=True)
    law = load_law_file(REPO / "config/controllers/hinf.yaml").realized("delta")
    offline = offline_run(law, Reference(), 1.0, precision="float")
    assert np.array_equal(trace["command"], offline.command)


@pytest.mark.parametrize("args, environment, line", [
    (["--sil", "example_adaptive", "--params", str(REPO / "examples/wire_sim_example_laws/graph.yaml")], {},
     "wire-sim: wire_controller: sil: law example_adaptive: no LawForm (its update is Python), so no C code; "
     "export and --sil take a law given as a LawForm (docs/plugins.md)"),
    (["--sil", "nolaw"], {}, "wire-sim: wire_controller: sil: law nolaw: no coefficient file "
                             f"{REPO / 'config/controllers/nolaw.yaml'}"),
    (["--sil"], {"CC": "false"}, "wire-sim: wire_controller: sil: law pd: compiling pd.c with false failed (status 1)"),
    (["--sil-precision", "half"], {}, "wire-sim run: argument --sil-precision: must be one of double, float (got 'half')"),
])
def test_bad_sil_input_is_one_line_before_the_run(ros_env, args, environment, line):
    result = subprocess.run(["wire-sim", "run", "--duration", "0.2", *args], env={**ros_env, **environment},
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and result.stderr.strip() == line, result.stderr
