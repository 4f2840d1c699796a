"""Every law in the ROS graph: samples equal the offline loop's, and scheduled switches over DDS."""

import json
import subprocess

import numpy as np
import pytest

from wire_core.controller import Controller, parse_schedule
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate

from conftest import REPO

TICK = 200e-6
LAWS = sorted(path.stem for path in (REPO / "config/controllers").glob("*.yaml"))
STABLE_LAWS = [law for law in LAWS if law != "hinf_paper"]  # eq. (21) is unstable on eq. (2): docs/hinf-design.md


def graph_run(env, tmp_path, *args):
    trace = tmp_path / "trace.csv"
    result = subprocess.run(["wire-sim", "run", "--json", "--trace", str(trace), *args], env=env,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), np.genfromtxt(trace, delimiter=",", names=True)


def offline(ticks, active, schedule=""):
    laws = {name: load_law_file(REPO / f"config/controllers/{name}.yaml") for name in LAWS}
    controller = Controller(laws, Reference(), active=active, schedule=parse_schedule(schedule))
    return simulate(WirePlant(PlantParameters.identified(), tick=TICK), Dsp(DspConfig(), TICK), controller, ticks)


@pytest.mark.parametrize("law", STABLE_LAWS)
def test_graph_samples_equal_the_offline_loop(law, ros_env, tmp_path):
    summary, trace = graph_run(ros_env, tmp_path, "--law", law, "--duration", "0.4")
    reference = offline(len(trace), law)
    for name in trace.dtype.names:
        assert np.array_equal(trace[name], getattr(reference, name)), name
    assert summary["laws"][law]["tick_share"] == 1.0


def test_scheduled_switches_are_stable_bumpless_and_on_their_ticks(ros_env, tmp_path):
    schedule = "0.5:hinf,1.0:smc,1.5:observer"
    summary, trace = graph_run(ros_env, tmp_path, "--law", "pd", "--switch", schedule, "--duration", "2.0")
    laws = summary["laws"]
    assert {name: laws[name]["first_tick"] for name in laws} == {"pd": 0, "hinf": 2500, "smc": 5000,
                                                                  "observer": 7500}
    assert sum(law["tick_share"] for law in laws.values()) == pytest.approx(1.0)
    # stable: the output stays near the reference and ends near it
    assert np.max(np.abs(trace["load_angle"])) < 1.5
    # bumpless: the command step at each switch tick is no larger than the steps just before it
    command = trace["command"]
    for tick in (2500, 5000, 7500):
        before = np.max(np.abs(np.diff(command[tick - 50:tick])))
        assert abs(command[tick] - command[tick - 1]) <= max(before, 0.05), tick
    # and the graph still adds transport only
    reference = offline(len(trace), "pd", schedule)
    assert np.array_equal(trace["command"], reference.command)
    assert np.array_equal(trace["load_angle"], reference.load_angle)
