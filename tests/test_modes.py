"""The composed graph (one process) and the separate processes: the same samples and the same bytes.

One run of each mode with every law (a switch schedule), faults at the DSP and at the plant, and
a bag; both against the offline loop built from the core, and the lockstep topics' recorded
message bytes against each other.
"""

import json
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml

from wire_recorder_node.bagfile import read_messages_list
from wire_bringup.domains import DISCOVERY_PROFILE, PROFILE_VARIABLE
from wire_bringup.replay import LOCKSTEP_TOPICS
from wire_core.controller import Controller, parse_schedule
from wire_core.dsp import Dsp, DspConfig
from wire_core.faults import DspFaults, PlantFaults
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate

from conftest import REPO, ros_environment

TICK = 200e-6
SCHEDULE = "0.25:hinf,0.5:smc,0.75:observer"
DSP_FAULTS = DspFaults(sensor="noise", noise=0.005, sensor_start=0.2, command_loss=0.1, seed=3)
PLANT_FAULTS = PlantFaults(friction_spike=3.0, start=0.4, duration=0.3)
MODES = {"composed": [], "processes": ["--processes"]}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("modes")
    parameters = folder / "faults.yaml"
    parameters.write_text(yaml.safe_dump({"wire_plant": {"ros__parameters": {"faults": vars(PLANT_FAULTS)}},
                                          "dsp_bridge": {"ros__parameters": {"faults": vars(DSP_FAULTS)}}}))
    results = {}
    for mode, flags in MODES.items():
        bag, trace = folder / f"bag-{mode}", folder / f"trace-{mode}.csv"
        result = subprocess.run(["wire-sim", "run", "--duration", "1.0", "--switch", SCHEDULE, "--params",
                                 str(parameters), "--bag", str(bag), "--trace", str(trace), "--json", *flags],
                                env=ros_environment(), capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        results[mode] = (json.loads(result.stdout), np.genfromtxt(trace, delimiter=",", names=True), bag)
    return results


@pytest.mark.parametrize("mode", MODES)
def test_each_mode_gives_the_offline_loop_samples(runs, mode):
    summary, trace, _ = runs[mode]
    assert summary["mode"] == mode and summary["ticks"] == 5000
    laws = {path.stem: load_law_file(path) for path in (REPO / "config/controllers").glob("*.yaml")}
    controller = Controller(laws, Reference(), active="pd", schedule=parse_schedule(SCHEDULE))
    offline = simulate(WirePlant(PlantParameters.identified(), tick=TICK, faults=PLANT_FAULTS),
                       Dsp(DspConfig(faults=DSP_FAULTS), TICK), controller, len(trace))
    for name in trace.dtype.names:
        assert np.array_equal(trace[name], getattr(offline, name)), name
    assert {name: law["first_tick"] for name, law in summary["laws"].items()} == {
        "pd": 0, "hinf": 1250, "smc": 2500, "observer": 3750}


def test_the_lockstep_topics_carry_the_same_bytes_in_both_modes(runs):
    recorded = {}
    for mode, (summary, _, bag) in runs.items():
        assert summary["lost_messages"] == 0
        messages, error = read_messages_list(bag, topics=LOCKSTEP_TOPICS)
        assert error is None
        recorded[mode] = {topic: [(time, data) for name, _, time, data in messages if name == topic]
                          for topic in LOCKSTEP_TOPICS}
    for topic in LOCKSTEP_TOPICS:
        assert len(recorded["composed"][topic]) >= 1000, topic
        assert recorded["composed"][topic] == recorded["processes"][topic], topic


def test_the_composed_schedule_never_waits(runs):
    summary, _, _ = runs["composed"]
    assert summary["schedule_misses"] == 0
    assert runs["processes"][0]["schedule_misses"] is None


def test_a_slow_subscriber_elsewhere_slows_the_loop_and_breaks_nothing(tmp_path, ros_env):
    """An undeclared reliable keep-all subscriber in another process that sleeps in every callback, on
    every lockstep topic, beside a composed run: the run completes with no sample answered by the
    watchdog, its bag has every message, the summary names the subscriber. (With --processes such a
    subscriber can stall a node's publisher past the watchdog: docs/contract.md.) The run is paced
    to the wall clock: nothing waits for an undeclared subscriber, and on a loaded machine its
    discovery can take longer than an unpaced run's start and ticks. The subscriber announces itself
    every 0.2 s, as the run's participants do (domains.DISCOVERY_PROFILE): with Fast DDS's default of
    3 s, a lost first answer to the run's participant left the run to hear of it only at its next
    announcement, near the end of the run on a loaded machine (the summary then named nobody)."""
    flags = ["--real-time-factor", "1"]
    environment = dict(ros_env, **{PROFILE_VARIABLE: str(DISCOVERY_PROFILE)})
    slow = subprocess.Popen([sys.executable, str(REPO / "tests/slow_subscriber.py"), "0.0002"], env=environment,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert slow.stdout.readline().strip() == "subscribed"
        bag = tmp_path / "bag"
        result = subprocess.run(["wire-sim", "run", "--duration", "2", "--bag", str(bag), "--json", *flags],
                                env=ros_env, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr
    finally:
        slow.send_signal(signal.SIGINT)
        taken = slow.communicate(timeout=30)[0]
    summary = json.loads(result.stdout)
    assert summary["ticks"] == 10000 and summary["lost_messages"] == 0 and summary["safe_state_samples"] == 0
    assert summary["outside_subscribers"] == {"/slow_subscriber (reliable)": sorted(LOCKSTEP_TOPICS)}
    messages, error = read_messages_list(bag, topics=LOCKSTEP_TOPICS)
    assert error is None and len(messages) == 6 * 10000          # PD samples every tick
    assert int(taken.split()[-1]) > 0


def test_a_paced_run_keeps_to_the_wall_clock(ros_env):
    """--real-time-factor 1 on a 2 s run: never faster than the wall clock (but to catch up a lag,
    which the summary counts); 2 s of wall time (+-10 %) from the first tick to the last when the
    machine can hold the pace, and when it cannot (a loaded machine), the summary says by how much:
    its worst lag covers the time lost."""
    result = subprocess.run(["wire-sim", "run", "--duration", "2", "--real-time-factor", "1", "--json"],
                            env=ros_env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["real_time_factor"] == 1.0
    assert isinstance(summary["late_ticks"], int) and 0 <= summary["late_ticks"] <= summary["ticks"]   # all, overloaded
    assert isinstance(summary["worst_lag"], float) and summary["worst_lag"] >= 0.0
    wall = summary["wall_seconds"]
    # a tick behind its time (a slow first batch) is caught up by publishing at once until on time:
    # the wall time from the monitor's first batch to its last, plus that lag, is the run's 2 s
    assert wall + summary["worst_lag"] >= 0.95 * 2.0, summary
    if wall > 1.1 * 2.0:    # the pace was not held: the lag reported is the time lost
        assert summary["late_ticks"] > 0 and summary["worst_lag"] >= 0.5 * (wall - 2.0), summary
    else:
        assert wall == pytest.approx(2.0, rel=0.1)