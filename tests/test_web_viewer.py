"""Welcome test: `wire-sim run --rerun-serve` serves the web viewer on 127.0.0.1 and its plots render;
a viewer tab closed mid-run leaves the run and the server alone."""

import json
import signal
import subprocess
import time

import matplotlib.image
import numpy as np
import pytest

from cdp import page, screenshot
from conftest import LiveRun
from wire_bringup.dashboard import GRPC_PORT, SERIES, WEB_VIEWER_PORT

pytestmark = pytest.mark.usefixtures("viewer_ports")   # the viewer's fixed ports, one test at a time

VIEWER_URL = f"http://127.0.0.1:{WEB_VIEWER_PORT}/?url=rerun%2Bhttp://127.0.0.1:{GRPC_PORT}/proxy"


def color_pixels(image, rgb, tolerance=40) -> int:
    pixels = (image[..., :3] * 255.0).astype(int)
    return int(np.sum(np.all(np.abs(pixels - np.array(rgb)) <= tolerance, axis=-1)))


def test_served_web_viewer_renders_the_plots(tmp_path, ros_env):
    run = subprocess.Popen(["wire-sim", "run", "--duration", "0.3", "--rerun-serve"], env=ros_env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        lines = []
        while time.monotonic() < deadline:
            line = run.stderr.readline()
            lines.append(line)
            if "keeps serving" in line or not line:
                break
        assert any("keeps serving" in line for line in lines), "".join(lines)
        shot = tmp_path / "viewer.png"
        screenshot(VIEWER_URL, shot)
    finally:
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=60)
    # Ctrl-C once the run is complete only stops the viewer: a normal end
    assert run.returncode == 0 and stderr.splitlines()[-1] == "wire-sim: web viewer stopped", stderr
    image = matplotlib.image.imread(shot)
    # the plotted lines appear in their series colours: output y (blue), error (red), wire force (green)
    for entity in ("tracking/output", "tracking/error", "actuator/wire_force"):
        assert color_pixels(image, SERIES[entity][1]) > 300, entity
    assert subprocess.run(["pgrep", "-f", f"web-viewer-port {WEB_VIEWER_PORT}"]).returncode == 1  # stopped


def browser_connections() -> int:
    """Chromium's TCP connections to the served gRPC port (a viewer tab streaming the recording)."""
    lines = subprocess.run(["ss", "-Htnp", "state", "established", f"( dport = :{GRPC_PORT} )"], capture_output=True,
                           text=True, check=True).stdout.splitlines()
    return sum('"chromium"' in line for line in lines)


def test_closing_the_viewer_tab_leaves_the_run_and_the_server_alone(ros_env):
    run = LiveRun(ros_env, "--duration", "30", "--real-time-factor", "1", "--rerun-serve", "--json").wait_running()
    try:
        with page(VIEWER_URL):
            while not browser_connections():
                assert run.poll() is None, "the run ended before the tab streamed from the viewer"
                time.sleep(0.2)
        assert run.poll() is None  # the tab closed mid-run
        deadline = time.monotonic() + 300
        while not any("keeps serving" in line for line in run.stderr_lines):
            assert run.poll() is None and time.monotonic() < deadline, "".join(run.stderr_lines)
            time.sleep(0.2)
    finally:
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=60)
    assert json.loads(stdout)["ticks"] == 150000 and "warning" not in stderr, stderr
    assert subprocess.run(["pgrep", "-f", f"web-viewer-port {WEB_VIEWER_PORT}"]).returncode == 1  # stopped
