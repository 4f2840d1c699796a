"""The Rerun dashboard of a run: the same layout live (spawned, connected or served viewer) and saved.

Entities, all on the ``sim_time`` timeline, one sample per plant tick:

- tracking/reference, tracking/output (rad), tracking/error (rad)
- actuator/motor_position, actuator/load_position (m), actuator/backlash_gap (y_m - y_p, m),
  actuator/wire_force (N)
- dsp/command (normalized), dsp/duty (0..1), dsp/sign (0/1)
- diagnostics/compute_time (s per law update, from controller/status), events (law switches)

Data go in columns (``send_columns``), a batch of ticks at a time, not one call per sample.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import socket
import subprocess
from urllib.parse import urlsplit

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

TIMELINE = "sim_time"
GRPC_PORT, WEB_VIEWER_PORT = 9876, 9090  # of the web viewer served on 127.0.0.1
APPLICATION = "wire_actuator"
SERIES = {  # entity: (display name, colour)
    "tracking/reference": ("reference", [150, 150, 150]),
    "tracking/output": ("output y", [31, 119, 180]),
    "tracking/error": ("r - y", [214, 39, 40]),
    "actuator/motor_position": ("motor y_m", [255, 127, 14]),
    "actuator/load_position": ("load y_p", [31, 119, 180]),
    "actuator/backlash_gap": ("y_m - y_p", [148, 103, 189]),
    "actuator/wire_force": ("wire force", [44, 160, 44]),
    "dsp/command": ("command u", [255, 127, 14]),
    "dsp/duty": ("PWM duty", [44, 160, 44]),
    "dsp/sign": ("SIGN", [140, 86, 75]),
    "diagnostics/compute_time": ("update time", [127, 127, 127]),
}


def blueprint() -> rrb.Blueprint:
    """Views grouped as tracking, actuator, DSP I/O, diagnostics."""
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.TimeSeriesView(origin="/tracking", name="Tracking (rad)"),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/actuator", name="Motor, load and backlash gap (m)",
                                   contents=["/actuator/motor_position", "/actuator/load_position",
                                             "/actuator/backlash_gap"]),
                rrb.TimeSeriesView(origin="/actuator", name="Wire force (N)", contents=["/actuator/wire_force"])),
            rrb.TimeSeriesView(origin="/dsp", name="DSP I/O: command, PWM duty, SIGN"),
            rrb.Horizontal(rrb.TimeSeriesView(origin="/diagnostics", name="Controller compute time (s)"),
                           rrb.TextLogView(origin="/events", name="Law switches")),
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


@dataclass
class Ticks:
    """A batch of ticks as columns (SI units), in tick order."""

    time: np.ndarray
    reference: np.ndarray
    output: np.ndarray
    motor_position: np.ndarray
    load_position: np.ndarray
    wire_force: np.ndarray
    command: np.ndarray
    duty: np.ndarray
    sign: np.ndarray
    laws: list          # law per tick


def ticks_from_messages(states, commands: dict, pwm: dict, load_pulley_radius: float = 5e-3,
                        last_law: str = "", last: tuple = (0.0, 0.0)) -> Ticks:
    """Columns from recorded messages: ``states`` [(stamp, positions, velocities, efforts)],
    ``commands`` {stamp: (reference, command, law)}, ``pwm`` {stamp: (duty, sign)};
    reference, command and law are held between samples."""
    rows, laws = [], []
    reference, command = last
    law = last_law
    for stamp, positions, _, efforts in states:
        if stamp in commands:
            reference, command, law = commands[stamp]
        duty, sign = pwm.get(stamp, (0.0, True))
        rows.append((stamp * 1e-9, reference, positions[1], positions[0], positions[1] * load_pulley_radius,
                     efforts[1] / load_pulley_radius, command, duty, 1.0 if sign else 0.0))
        laws.append(law)
    columns = np.asarray(rows, dtype=float).reshape(-1, 9).T
    return Ticks(*columns, laws)


class Dashboard:
    def __init__(self, stream: rr.RecordingStream):
        self.stream = stream
        self.law = None
        for entity, (name, color) in SERIES.items():
            stream.log(entity, rr.SeriesLines(names=name, colors=[color]), static=True)

    def send(self, ticks: Ticks) -> None:
        """One send_columns call per entity for the whole batch; law changes as text events."""
        if len(ticks.time) == 0:
            return
        index = [rr.TimeColumn(TIMELINE, duration=ticks.time)]
        values = {"tracking/reference": ticks.reference, "tracking/output": ticks.output,
                  "tracking/error": ticks.reference - ticks.output,
                  "actuator/motor_position": ticks.motor_position, "actuator/load_position": ticks.load_position,
                  "actuator/backlash_gap": ticks.motor_position - ticks.load_position,
                  "actuator/wire_force": ticks.wire_force, "dsp/command": ticks.command, "dsp/duty": ticks.duty,
                  "dsp/sign": ticks.sign}
        for entity, column in values.items():
            self.stream.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=column))
        for time, law in zip(ticks.time, ticks.laws):
            if law != self.law:
                self.stream.set_time(TIMELINE, duration=float(time))
                self.stream.log("events", rr.TextLog(f"law {law}" if self.law is None else f"switch {self.law} -> {law}"))
                self.law = law

    def compute_time(self, times, values) -> None:
        if len(times):
            self.stream.send_columns("diagnostics/compute_time",
                                     indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=float))],
                                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def stop_served(process) -> None:
    """Stop a served viewer and everything it started (the `rerun` launcher execs a child)."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=10)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def viewer_problem(spawn: bool = False, connect: str | None = None, serve: bool = False) -> str | None:
    """What stops the asked viewer before a run starts, in one line (None: nothing)."""
    if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("--rerun: no display here (DISPLAY and WAYLAND_DISPLAY are not set); on a headless box use "
                "--rerun-serve or --rrd FILE")
    if connect:
        url = urlsplit(connect)
        try:
            port = url.port
        except ValueError:
            port = None
        if url.scheme not in ("rerun+http", "rerun+https", "rerun") or not url.hostname or not port:
            return f"--rerun-connect: not a Rerun URL: {connect!r} (expected rerun+http://HOST:PORT/proxy)"
        try:
            socket.create_connection((url.hostname, port), timeout=2.0).close()
        except OSError as error:
            return f"--rerun-connect: no viewer listening at {url.hostname}:{port} ({error.strerror or error})"
    if serve:
        for port in (GRPC_PORT, WEB_VIEWER_PORT):
            probe = socket.socket()
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return f"--rerun-serve: port {port} on 127.0.0.1 is taken (another viewer?); stop it, or use --rrd FILE"
            finally:
                probe.close()
    return None


def open_stream(spawn: bool = False, connect: str | None = None, serve: bool = False,
                save: Path | None = None, serve_ports: tuple[int, int] = (GRPC_PORT, WEB_VIEWER_PORT)):
    """A recording stream to a spawned viewer, a viewer at ``connect``, a web viewer served on
    127.0.0.1 (returns its process), and/or an .rrd file; (stream, served viewer process or None)."""
    stream = rr.RecordingStream(APPLICATION)
    served = None
    sinks = []
    if serve:
        grpc_port, web_port = serve_ports
        served = subprocess.Popen(["rerun", "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
                                   "--web-viewer-port", str(web_port), "--expect-data-soon"],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
        connect = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    if spawn:
        stream.spawn(default_blueprint=blueprint(), connect=False)
        connect = connect or "rerun+http://127.0.0.1:9876/proxy"
    if connect:
        sinks.append(rr.GrpcSink(connect))
    if save:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(save)))
    if sinks:
        stream.set_sinks(*sinks, default_blueprint=blueprint())
    return stream, served


def log_design(stream: rr.RecordingStream, curves: dict) -> None:
    """Bode magnitudes as line plots: x = log10(frequency in rad/s), y = gain in dB; one 2D view for
    the mixed-sensitivity curves (Figure 8) and one for the controllers (Figure 9)."""
    colors = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75]]
    for index, (name, (w, values)) in enumerate(curves.items()):
        group = "design/controller" if name.startswith("controller") else "design/sensitivity"
        points = np.column_stack([np.log10(w), 20.0 * np.log10(np.abs(values))])
        stream.log(f"{group}/{name.replace('/', '_').replace(' ', '_')}",
                   rr.LineStrips2D([points], colors=[colors[index % len(colors)]], labels=[name]), static=True)
    stream.send_blueprint(rrb.Blueprint(rrb.Vertical(
        rrb.Spatial2DView(origin="/design/sensitivity", name="S, T, 1/W_S, 1/W_T (dB over log10 rad/s)"),
        rrb.Spatial2DView(origin="/design/controller", name="Controller gain (dB over log10 rad/s)"))))
