"""Welcome test: the Rerun web viewer served on 127.0.0.1 renders the dashboard's plots."""

import subprocess
import time

import matplotlib.image
import numpy as np

from cdp import free_port, screenshot
from wire_bringup.dashboard import SERIES


def color_pixels(image, rgb, tolerance=40) -> int:
    pixels = (image[..., :3] * 255.0).astype(int)
    return int(np.sum(np.all(np.abs(pixels - np.array(rgb)) <= tolerance, axis=-1)))


def test_web_viewer_renders_the_plots(tmp_path, ros_env):
    rrd = tmp_path / "run.rrd"
    result = subprocess.run(["wire-sim", "run", "--duration", "0.3", "--rrd", str(rrd)], env=ros_env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    grpc, web = free_port(), free_port()
    server = subprocess.Popen(["rerun", str(rrd), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc),
                               "--web-viewer-port", str(web)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(3.0)
        shot = tmp_path / "viewer.png"
        screenshot(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp://127.0.0.1:{grpc}/proxy", shot)
    finally:
        server.terminate()
        server.wait(timeout=30)
    image = matplotlib.image.imread(shot)
    # the plotted lines appear in their series colours: output y (blue), error (red), wire force (green)
    for entity in ("tracking/output", "tracking/error", "actuator/wire_force"):
        assert color_pixels(image, SERIES[entity][1]) > 300, entity
