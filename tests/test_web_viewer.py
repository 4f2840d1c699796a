"""Welcome test: `wire-sim run --rerun-serve` serves the web viewer on 127.0.0.1 and its plots render."""

import signal
import subprocess
import time

import matplotlib.image
import numpy as np

from cdp import screenshot
from wire_bringup.dashboard import GRPC_PORT, SERIES, WEB_VIEWER_PORT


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
        screenshot(f"http://127.0.0.1:{WEB_VIEWER_PORT}/?url=rerun%2Bhttp://127.0.0.1:{GRPC_PORT}/proxy", shot)
    finally:
        run.send_signal(signal.SIGINT)
        run.communicate(timeout=60)
    image = matplotlib.image.imread(shot)
    # the plotted lines appear in their series colours: output y (blue), error (red), wire force (green)
    for entity in ("tracking/output", "tracking/error", "actuator/wire_force"):
        assert color_pixels(image, SERIES[entity][1]) > 300, entity
    assert subprocess.run(["pgrep", "-f", f"web-viewer-port {WEB_VIEWER_PORT}"]).returncode == 1  # stopped
