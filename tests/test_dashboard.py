"""Rerun dashboards: saved recordings, live streaming to a gRPC sink on 127.0.0.1, bag conversion."""

import os
import re
import signal
import subprocess
import time

import pytest

from cdp import free_port
from conftest import ros_environment

TICKS = 1500  # 0.3 s
TRACKED = ["/tracking/reference", "/tracking/output", "/tracking/error", "/actuator/motor_position",
           "/actuator/load_position", "/actuator/backlash_gap", "/actuator/wire_force", "/dsp/command",
           "/dsp/duty", "/dsp/sign"]


def scalar_rows(rrd) -> dict:
    """Rows of Scalars per entity, from `rerun rrd print` (the Rerun CLI reads the file itself)."""
    printed = subprocess.run(["rerun", "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=60).stdout
    rows = {}
    for count, entity in re.findall(r"with (\d+) rows .* - (\S+) - data columns: \[Scalars:scalars\]", printed):
        rows[entity] = rows.get(entity, 0) + int(count)
    return rows


def verify(rrd):
    result = subprocess.run(["rerun", "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    directory = tmp_path_factory.mktemp("dashboard")
    result = subprocess.run(["wire-sim", "run", "--duration", "0.3", "--rrd", str(directory / "live.rrd"),
                             "--bag", str(directory / "bag")], env=ros_environment(), capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return directory


def test_saved_recording_verifies_with_one_sample_per_tick(recorded):
    verify(recorded / "live.rrd")
    rows = scalar_rows(recorded / "live.rrd")
    assert {entity: rows.get(entity) for entity in TRACKED} == {entity: TICKS for entity in TRACKED}
    assert rows.get("/diagnostics/compute_time", 0) >= 1


def test_bag_converts_to_the_same_layout(recorded, ros_env):
    out = recorded / "from_bag.rrd"
    result = subprocess.run(["wire-sim", "rrd", str(recorded / "bag"), "-o", str(out)], env=ros_env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    verify(out)
    live, converted = scalar_rows(recorded / "live.rrd"), scalar_rows(out)
    assert {e: converted.get(e) for e in TRACKED} == {e: live[e] for e in TRACKED}


def test_live_dashboard_streams_to_a_grpc_sink_on_localhost(tmp_path, ros_env):
    port = free_port()
    received = tmp_path / "received.rrd"
    sink = subprocess.Popen(["rerun", "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port), "--save",
                             str(received)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        time.sleep(1.5)
        result = subprocess.run(["wire-sim", "run", "--duration", "0.3", "--rerun-connect",
                                 f"rerun+http://127.0.0.1:{port}/proxy"], env=ros_env, capture_output=True,
                                text=True, timeout=300)
        assert result.returncode == 0, result.stderr
        time.sleep(1.0)
    finally:
        os.killpg(sink.pid, signal.SIGINT)
        sink.wait(timeout=30)
    rows = scalar_rows(received)  # the sink's own file (the Rerun CLI's, cut at Ctrl-C: no footer to verify)
    assert {entity: rows.get(entity) for entity in TRACKED} == {entity: TICKS for entity in TRACKED}
