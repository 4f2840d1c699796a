"""Headless Chromium driven over the DevTools protocol: open a page, wait, take a screenshot."""

import base64
from contextlib import contextmanager
import json
import os
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request

import websocket

CHROMIUM = "chromium"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextmanager
def page(url: str, size=(1400, 1000)):
    """A tab of headless Chromium (WebGL on SwiftShader, DevTools on 127.0.0.1) showing ``url``;
    yields call(method, **params) for DevTools commands; the browser is closed on leaving."""
    port = free_port()
    # the profile is removed once every Chromium process is gone (its helpers outlive the browser
    # process and can still write there); whatever one left behind is no reason to fail a test
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        browser = subprocess.Popen([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu-sandbox",
                                    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                                    f"--remote-debugging-port={port}", "--remote-debugging-address=127.0.0.1",
                                    f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
                                    "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                   start_new_session=True)
        try:
            target = None
            deadline = time.monotonic() + 30
            while target is None and time.monotonic() < deadline:
                try:
                    pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=2))
                    target = next(p["webSocketDebuggerUrl"] for p in pages if p.get("type") == "page")
                except (OSError, StopIteration, ValueError):
                    time.sleep(0.3)
            connection = websocket.create_connection(target, timeout=60)
            ids = iter(range(1, 1000))

            def call(method, **params):
                number = next(ids)
                connection.send(json.dumps({"id": number, "method": method, "params": params}))
                while True:
                    reply = json.loads(connection.recv())
                    if reply.get("id") == number:
                        return reply.get("result", {})

            call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1,
                 mobile=False)
            call("Page.navigate", url=url)
            yield call
            connection.close()
        finally:
            close(browser)


def close(browser: subprocess.Popen) -> None:
    """Stop the browser and every process of its session (renderer, GPU, crash handler)."""
    for signum, patience in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(browser.pid, signum)
        except ProcessLookupError:
            break
        browser.wait(timeout=30)
        deadline = time.monotonic() + patience
        while time.monotonic() < deadline:
            try:
                os.killpg(browser.pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.1)


def screenshot(url: str, path, wait: float = 25.0, size=(1400, 1000)) -> None:
    """Load ``url`` in headless Chromium, wait ``wait`` s, save a PNG."""
    with page(url, size) as call:
        time.sleep(wait)
        data = call("Page.captureScreenshot", format="png")["data"]
    with open(path, "wb") as out:
        out.write(base64.b64decode(data))
