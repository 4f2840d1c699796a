"""Rerun dashboards: saved recordings, live streaming to a gRPC sink on 127.0.0.1, bag conversion;
the spawned viewer listening on 127.0.0.1; a viewer gone mid-run leaves the run, its summary, bag
and .rrd file whole."""

import json
import os
import re
import signal
import socket
import subprocess
import time

import pytest
from rosbags.highlevel import AnyReader

from cdp import free_port
from conftest import LiveRun, ros_environment
from wire_bringup.dashboard import GRPC_PORT, WEB_VIEWER_PORT

pytestmark = pytest.mark.usefixtures("viewer_ports")   # the viewer's fixed ports, one test at a time

TICKS = 1500  # 0.3 s
PACED_RUN = ["--duration", "3", "--real-time-factor", "1"]  # 15000 ticks, at least 3 s of wall time
PACED_TICKS = 15000
GONE = re.compile(r"wire-sim: warning: the Rerun viewer at (\S+) went away at t = ([0-9.]+) s \((.+)\); "
                  r"the run goes on, recording to the \.rrd file\n")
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


def listening(pid=None, port=None) -> set:
    """Local addresses of the TCP and UDP sockets listening (on ``port``, of process ``pid``), from `ss`."""
    lines = subprocess.run(["ss", "-Hltunp"], capture_output=True, text=True, check=True).stdout.splitlines()
    addresses = set()
    for line in lines:
        local = line.split()[4]
        if (port is None or local.endswith(f":{port}")) and (pid is None or f"pid={pid}," in line):
            addresses.add(local)
    return addresses


def listener_pid(port: int) -> int:
    line = subprocess.run(["ss", "-Hltnp", f"sport = :{port}"], capture_output=True, text=True, check=True).stdout
    return int(re.search(r"pid=(\d+),", line).group(1))


class SilentDisplay:
    """An X display (TCP, 127.0.0.1:6000+N) that accepts a client and never answers: the native viewer
    waits in its X handshake with its gRPC server up, as if its window were open (no X server on a
    headless box). Closing the connection makes the viewer exit, as closing its window does."""

    def __enter__(self):
        self.server = socket.socket()
        for number in range(50, 100):
            try:
                self.server.bind(("127.0.0.1", 6000 + number))
                break
            except OSError:
                continue
        else:
            raise OSError("no free X display number in 50..99")
        self.server.listen()
        self.name = f"127.0.0.1:{number}"
        return self

    def client(self, timeout=60.0) -> socket.socket:
        self.server.settimeout(timeout)
        return self.server.accept()[0]

    def __exit__(self, *_):
        self.server.close()


def assert_whole(directory, stdout: str, stderr: str, returncode: int) -> float:
    """The run completed with its summary, a bag holding every tick and a complete .rrd file, and
    said once that its viewer went away, with no traceback nor rerun log line; the time it said."""
    assert returncode == 0, stderr
    summary = json.loads(stdout)
    assert summary["ticks"] == PACED_TICKS
    with AnyReader([directory / "bag" / "bag_0.mcap"]) as reader:  # an independent reader of the bag
        states = sum(1 for connection, _, _ in reader.messages() if connection.topic == "/wire/joint_states")
    assert states == PACED_TICKS and summary["lost_messages"] == 0
    verify(directory / "live.rrd")  # its footer written: the file is complete
    rows = scalar_rows(directory / "live.rrd")
    assert {entity: rows.get(entity) for entity in TRACKED} == {entity: PACED_TICKS for entity in TRACKED}
    warnings = GONE.findall(stderr)
    assert len(warnings) == 1 and stderr.count("warning") == 1, stderr
    assert "Traceback" not in stderr and "ERROR" not in stderr, stderr
    return float(warnings[0][1])


def test_the_spawned_viewer_listens_on_localhost_only_and_closing_it_leaves_the_run_whole(tmp_path, ros_env):
    assert not listening(port=GRPC_PORT), f"port {GRPC_PORT} is in use: the run would use that viewer"
    with SilentDisplay() as display:
        env = {key: value for key, value in ros_env.items() if key != "WAYLAND_DISPLAY"}
        run = LiveRun({**env, "DISPLAY": display.name}, *PACED_RUN, "--rerun", "--rrd", str(tmp_path / "live.rrd"),
                      "--bag", str(tmp_path / "bag"), "--json")
        window = display.client()  # the spawned viewer opens its window
        try:
            run.wait_running()
            assert listening(pid=listener_pid(GRPC_PORT)) == {f"127.0.0.1:{GRPC_PORT}"}
        finally:
            window.close()  # the user closes the viewer, mid-run
        stdout, stderr = run.communicate(timeout=300)
    went_away = assert_whole(tmp_path, stdout, stderr, run.returncode)
    assert f"at 127.0.0.1:{GRPC_PORT} went away" in stderr and 0 < went_away < 3


def test_a_killed_connected_viewer_leaves_the_run_whole(tmp_path, ros_env):
    port = free_port()
    viewer = subprocess.Popen(["rerun", "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        while not listening(port=port):
            assert viewer.poll() is None
            time.sleep(0.1)
        run = LiveRun(ros_env, *PACED_RUN, "--rerun-connect", f"rerun+http://127.0.0.1:{port}/proxy",
                      "--rrd", str(tmp_path / "live.rrd"), "--bag", str(tmp_path / "bag"), "--json").wait_running()
    finally:
        os.killpg(viewer.pid, signal.SIGKILL)  # mid-run
        viewer.wait(timeout=30)
    stdout, stderr = run.communicate(timeout=300)
    went_away = assert_whole(tmp_path, stdout, stderr, run.returncode)
    assert f"at 127.0.0.1:{port} went away" in stderr and 0 < went_away < 3


def test_a_dropped_served_viewer_leaves_the_run_whole(tmp_path, ros_env):
    run = LiveRun(ros_env, *PACED_RUN, "--rerun-serve", "--rrd", str(tmp_path / "live.rrd"),
                  "--bag", str(tmp_path / "bag"), "--json").wait_running()
    served = listener_pid(GRPC_PORT)
    assert listening(pid=served) == {f"127.0.0.1:{GRPC_PORT}", f"127.0.0.1:{WEB_VIEWER_PORT}"}
    os.killpg(os.getpgid(served), signal.SIGKILL)  # the served viewer and its launcher: its ports drop
    stdout, stderr = run.communicate(timeout=300)
    went_away = assert_whole(tmp_path, stdout, stderr, run.returncode)
    assert f"at 127.0.0.1:{GRPC_PORT} went away" in stderr and 0 < went_away < 3
    assert "keeps serving" not in stderr  # it does not


def test_a_spawned_viewer_that_exits_at_start_up_is_one_warning(tmp_path, ros_env):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "rerun").write_text("#!/bin/sh\nexit 3\n")  # a viewer that cannot start (no GPU, say)
    (bin_dir / "rerun").chmod(0o755)
    env = {**ros_env, "DISPLAY": ":0", "PATH": f"{bin_dir}:{ros_env['PATH']}"}
    result = subprocess.run(["wire-sim", "run", "--duration", "0.3", "--rerun", "--rrd", str(tmp_path / "live.rrd"),
                             "--json"], env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["ticks"] == TICKS
    assert [line for line in result.stderr.splitlines() if "warning" in line] == [
        f"wire-sim: warning: the Rerun viewer at 127.0.0.1:{GRPC_PORT} went away at t = 0.00 s (exited with status 3 "
        "at start-up); the run goes on, recording to the .rrd file"]
    verify(tmp_path / "live.rrd")
