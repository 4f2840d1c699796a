"""The Rerun dashboard of a run: the same layout live (spawned, connected or served viewer) and saved.

Entities, all on the ``sim_time`` timeline, one sample per plant tick:

- tracking/reference, tracking/output (rad), tracking/error (rad)
- actuator/motor_position, actuator/load_position (m), actuator/backlash_gap (y_m - y_p, m),
  actuator/wire_force (N)
- dsp/command (normalized), dsp/duty (0..1), dsp/sign (0/1)
- diagnostics/compute_time (s per law update, from controller/status), events (law switches)

Data go in columns (``send_columns``), a batch of ticks at a time, not one call per sample.
A live viewer and the saved .rrd file get a stream each (one recording): a viewer that goes away
mid-run is dropped with one warning, and the run and its file go on.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time
from urllib.parse import urlsplit
import uuid

import numpy as np

# Read by rerun once, at import. A viewer gone mid-run makes rerun log a failed gRPC write and a
# failed flush of the dropped sink: the dashboard's one warning says it instead. A user's RUST_LOG wins.
os.environ.setdefault("RUST_LOG", "warn,re_grpc_client=off,re_sdk::recording_stream=off")
import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

TIMELINE = "sim_time"
GRPC_PORT, WEB_VIEWER_PORT = 9876, 9090  # of the spawned viewer and of the web viewer, on 127.0.0.1
VIEWER_START_TIMEOUT = 30.0  # s for a started viewer to listen (the `rerun` launcher is a Python script)
VIEWER_FLUSH_TIMEOUT = 10.0  # s for a live viewer to take a batch; longer, and it counts as gone
# rerun's spawn() with its gRPC server on 127.0.0.1 (spawn() itself passes no --bind: 0.0.0.0)
SPAWN_COMMAND = ["rerun", "--bind", "127.0.0.1", f"--port={GRPC_PORT}", "--memory-limit=75%",
                 "--server-memory-limit=1GiB", "--expect-data-soon"]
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


def ticks_from_log(log, start: int, load_pulley_radius: float = 5e-3, last: tuple = (0.0, 0.0, "")) -> Ticks:
    """Columns of the ticks from ``start`` on of a run's ``RunLog``: reference, command and law
    held from the last command stamped at or before each tick (``last``, (reference, command, law),
    before the first), the PWM of each tick's stamp ((0, SIGN) where none came)."""
    stamps = np.frombuffer(log.state_stamps, dtype=np.int64)[start:]
    joints = [np.frombuffer(column, dtype=np.float64)[start:] for column in log.joints]
    index = log.held(start)
    known = index >= 0
    at = np.maximum(index, 0)

    def held(column, before):
        values = np.frombuffer(column, dtype=np.float64)
        return np.where(known, values[at] if len(values) else before, before)
    names = [*log.law_names, last[2]]
    laws = np.frombuffer(log.command_laws, dtype=np.uint16)
    law_index = np.where(known, laws[at] if len(laws) else len(log.law_names), len(log.law_names))
    pwm_stamps = np.frombuffer(log.pwm_stamps, dtype=np.int64)
    found = np.minimum(np.searchsorted(pwm_stamps, stamps), max(len(pwm_stamps) - 1, 0))
    matched = (pwm_stamps[found] == stamps) if len(pwm_stamps) else np.zeros(len(stamps), dtype=bool)
    duty = np.where(matched, np.frombuffer(log.duties, dtype=np.float64)[found] if len(pwm_stamps) else 0.0, 0.0)
    sign = np.where(matched, np.frombuffer(log.signs, dtype=np.int8)[found] if len(pwm_stamps) else 1, 1)
    return Ticks(stamps * 1e-9, held(log.references, last[0]), joints[1].copy(), joints[0].copy(),
                 joints[1] * load_pulley_radius, joints[5] / load_pulley_radius, held(log.commands, last[1]),
                 duty, sign.astype(float), [names[k] for k in law_index.tolist()])


@dataclass
class Viewer:
    """A live viewer: the stream to it, where it listens, and its process when this run started it."""

    stream: rr.RecordingStream
    address: str                              # host:port of its gRPC server
    process: subprocess.Popen | None = None
    served: bool = False                      # a web viewer served for this run (stopped with it)


def warn_gone(address: str, at: float, reason: str, saved) -> None:
    """One line: the viewer at ``address`` is gone from simulated time ``at`` (s) on; the run goes on."""
    print(f"wire-sim: warning: the Rerun viewer at {address} went away at t = {at:.2f} s ({reason}); the run "
          "goes on" + (", recording to the .rrd file" if saved is not None else " without it"),
          file=sys.stderr, flush=True)


class DashboardStream:
    """The dashboard's recording, saved to an .rrd file and/or live in a viewer, a stream each (one
    recording id): a viewer that goes away mid-run is dropped with one warning; the file goes on."""

    def __init__(self, saved: rr.RecordingStream | None = None, viewer: Viewer | None = None):
        self.saved, self.viewer = saved, viewer
        self.last_tick = 0.0   # s simulated, the last tick sent

    def each(self, method: str, *args, **kwargs) -> None:
        """``RecordingStream.method(*args, **kwargs)`` on every stream."""
        for stream in (self.saved, self.viewer and self.viewer.stream):
            if stream is not None:
                getattr(stream, method)(*args, **kwargs)

    def push(self, last_tick: float | None = None) -> None:
        """Wait until the live viewer has taken what was sent (up to ``last_tick``, s); a viewer that
        does not (closed, killed, its port dropped) is dropped with one warning."""
        self.last_tick = self.last_tick if last_tick is None else last_tick
        if self.viewer is None:
            return
        try:
            self.viewer.stream.flush(timeout_sec=VIEWER_FLUSH_TIMEOUT)
        except RuntimeError as error:  # rerun's reason, e.g. "gRPC connection severed: ..., uri: ..."
            warn_gone(self.viewer.address, self.last_tick, str(error).split(":")[0].split(", uri")[0], self.saved)
            self.viewer.stream.disconnect()
            if self.viewer.served:
                stop_served(self.viewer.process)
            self.viewer = None

    def flush(self) -> None:
        """Everything sent, into the viewer (if it is still there) and the .rrd file."""
        self.push()
        if self.saved is not None:
            self.saved.flush()


class Dashboard:
    def __init__(self, stream: DashboardStream):
        self.stream = stream
        self.law = None
        for entity, (name, color) in SERIES.items():
            stream.each("log", entity, rr.SeriesLines(names=name, colors=[color]), static=True)

    def send(self, ticks: Ticks) -> None:
        """One send_columns call per entity and stream for the whole batch; law changes as text events;
        then the batch is pushed to the live viewer."""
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
            self.stream.each("send_columns", entity, indexes=index, columns=rr.Scalars.columns(scalars=column))
        for stamp, law in zip(ticks.time, ticks.laws):
            if law != self.law:
                self.stream.each("set_time", TIMELINE, duration=float(stamp))
                self.stream.each("log", "events",
                                 rr.TextLog(f"law {law}" if self.law is None else f"switch {self.law} -> {law}"))
                self.law = law
        self.stream.push(float(ticks.time[-1]))

    def compute_time(self, times, values) -> None:
        if len(times):
            self.stream.each("send_columns", "diagnostics/compute_time",
                             indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=float))],
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def stop_served(process) -> None:
    """Stop a served viewer and everything it started (the `rerun` launcher execs a child)."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=10)
    except ProcessLookupError:  # gone already
        process.wait()
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def answers(host: str, port: int) -> bool:
    """Whether something accepts TCP connections at host:port."""
    try:
        socket.create_connection((host, port), timeout=2.0).close()
        return True
    except OSError:
        return False


def viewer_problem(spawn: bool = False, connect: str | None = None, serve: bool = False) -> str | None:
    """What stops the asked viewer before a run starts, in one line (None: nothing)."""
    if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("--rerun: no display here (DISPLAY and WAYLAND_DISPLAY are not set); on a headless box use "
                "--rerun-serve or --rrd FILE")
    if connect:
        try:
            url = urlsplit(connect)
            port = url.port
        except ValueError:    # an unclosed IPv6 bracket, a port that is no number
            return f"--rerun-connect: not a Rerun URL: {connect!r} (expected rerun+http://HOST:PORT/proxy)"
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


def start_viewer(command: list[str], port: int) -> tuple[subprocess.Popen | None, str]:
    """``command``, a `rerun` to listen on 127.0.0.1:``port``, in a session of its own (it outlives the
    run, as rerun's own spawn does), once it listens there: (process, "") or (None, why it does not)."""
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True,
                               env=dict(os.environ, RERUN_APP_ONLY="true"))  # no analytics notice
    deadline = time.monotonic() + VIEWER_START_TIMEOUT
    while process.poll() is None and time.monotonic() < deadline:
        if answers("127.0.0.1", port):
            return process, ""
        time.sleep(0.1)
    status = process.poll()
    stop_served(process)
    return None, (f"not listening after {VIEWER_START_TIMEOUT:g} s" if status is None
                  else f"exited with status {status} at start-up")


def recording(sink, recording_id: str) -> rr.RecordingStream:
    """A stream of the dashboard's recording into ``sink``, with the dashboard's blueprint."""
    stream = rr.RecordingStream(APPLICATION, recording_id=recording_id)
    stream.set_sinks(sink, default_blueprint=blueprint())
    return stream


def open_stream(spawn: bool = False, connect: str | None = None, serve: bool = False, save: Path | None = None,
                serve_ports: tuple[int, int] = (GRPC_PORT, WEB_VIEWER_PORT)):
    """The dashboard's stream to an .rrd file at ``save`` and/or a live viewer: a web viewer served on
    127.0.0.1, else the viewer at ``connect``, else a spawned one (its gRPC server on 127.0.0.1, where
    rerun's own spawn() binds 0.0.0.0); (stream, the served viewer's process or None)."""
    recording_id = str(uuid.uuid4())
    viewer, process, failure = None, None, ""
    if serve:
        grpc_port, web_port = serve_ports
        url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        process, failure = start_viewer(["rerun", "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
                                         "--web-viewer-port", str(web_port), "--expect-data-soon"], grpc_port)
    elif connect:
        url = connect
    elif spawn:
        url = f"rerun+http://127.0.0.1:{GRPC_PORT}/proxy"
        if not answers("127.0.0.1", GRPC_PORT):  # else a viewer listens there already: rerun's spawn() uses it
            process, failure = start_viewer(SPAWN_COMMAND, GRPC_PORT)
    if (serve or connect or spawn) and not failure:
        viewer = Viewer(recording(rr.GrpcSink(url), recording_id), urlsplit(url).netloc, process, served=serve)
    saved = None
    if save:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        saved = recording(rr.FileSink(str(save)), recording_id)
    if failure:
        warn_gone(urlsplit(url).netloc, 0.0, failure, saved)
    return DashboardStream(saved, viewer), process if serve else None


def log_design(stream: DashboardStream, curves: dict) -> None:
    """Bode magnitudes as line plots: x = log10(frequency in rad/s), y = gain in dB; one 2D view for
    the mixed-sensitivity curves (Figure 8) and one for the controllers (Figure 9)."""
    colors = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75]]
    for index, (name, (w, values)) in enumerate(curves.items()):
        group = "design/controller" if name.startswith("controller") else "design/sensitivity"
        points = np.column_stack([np.log10(w), 20.0 * np.log10(np.abs(values))])
        stream.each("log", f"{group}/{name.replace('/', '_').replace(' ', '_')}",
                    rr.LineStrips2D([points], colors=[colors[index % len(colors)]], labels=[name]), static=True)
    stream.each("send_blueprint", rrb.Blueprint(rrb.Vertical(
        rrb.Spatial2DView(origin="/design/sensitivity", name="S, T, 1/W_S, 1/W_T (dB over log10 rad/s)"),
        rrb.Spatial2DView(origin="/design/controller", name="Controller gain (dB over log10 rad/s)"))))
