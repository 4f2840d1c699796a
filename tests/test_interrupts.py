"""Ctrl-C at random moments of recorded runs (issue 14), in both deployments.

Each ``wire-sim run --bag`` is started as a user starts it and sent SIGINT at a seeded random
moment between the start of its run (its parameter file written) and the closing of its bag:
during start-up before the first tick, while it ticks, near the end; every third one gets a
second signal (SIGINT or SIGTERM) while it stops. Every one must exit 130 without a traceback,
print the summary of what it ran naming the bag, and leave a complete bag that holds exactly the
messages the summary counts, every tick from tick 0 on, read back by the project's reader and by
the mcap library's own.
"""

from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import time

import pytest

from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import PwmCommand

from wire_recorder_node.bagfile import bag_info, read_messages_list

from conftest import LiveRun, claim_domain, ros_environment, running_nodes

SEED = 14
TICK_NS = 200_000
POLL = 0.002   # s between two looks at a run's files
# flags, simulated seconds, interrupts counted from: the start, "graph running", the bag at
# ENDING of its final size (the last ticks, the drain, the bag's closing), the bag closed (the
# plant's final acknowledgement wait, the nodes stopping); 5 + 3 runs, about 50 s
MODES = {"composed": ([], 1.0, {"start": 2, "running": 2, "ending": 1}),
         "processes": (["--processes"], 0.3, {"start": 1, "running": 1, "closed": 1})}
ENDING = 0.8
CLOSED_MOMENTS = 0.1   # s after the bag closed: well inside the stop of the nodes (0.3 s and more)
TICK_TOPICS = {"/clock": (Clock, lambda message: message.clock),
               "/wire/joint_states": (JointState, lambda message: message.header.stamp),
               "/dsp/pwm": (PwmCommand, lambda message: message.header.stamp)}
SUMMARY_BAG = re.compile(r"^  bag +(\S+) \((\d+) messages, (\d+) lost\)$", re.MULTILINE)
SUMMARY_TICKS = re.compile(r"^  ticks +(\d+)$", re.MULTILINE)


class RecordedRun:
    """One ``wire-sim run --bag`` on a domain of its own, and what the test saw of it."""

    def __init__(self, directory, flags, duration):
        self.bag, self.logs = directory / "bag", directory / "logs"
        self.claim = claim_domain()
        self.live = LiveRun(ros_environment(self.claim), "--duration", str(duration), "--bag", str(self.bag),
                            "--log-dir", str(self.logs), *flags)
        self.started = self.wait_for_start()

    def wait_for_start(self) -> float:
        """The moment the run began: wire-sim wrote the graph's parameter file."""
        path = self.logs / "graph_parameters.yaml"
        while not path.exists():
            assert self.live.poll() is None, self.finish()
            time.sleep(POLL)
        return time.monotonic()

    def closed(self) -> bool:
        return (self.bag / "metadata.yaml").exists()

    def bag_size(self) -> int:
        file = self.bag / "bag_0.mcap"
        return file.stat().st_size if file.exists() else 0

    def finish(self) -> tuple[str, str]:
        try:
            return self.live.communicate(timeout=120)
        finally:
            self.claim.release()


def reference_times(run: RecordedRun) -> tuple[float, float, tuple]:
    """Of an uninterrupted run: (s from its start to "graph running", to its bag closed, output)."""
    running = closed = None
    while run.live.poll() is None:
        now = time.monotonic() - run.started
        if running is None and run.live.running.is_set():
            running = now
        if closed is None and run.closed():
            closed = now
        time.sleep(POLL)
    return running, closed, run.finish()


def read_back(bag) -> list:
    """Every message of a closed bag as (topic, log time, data), the same by the project's reader
    and by the mcap library's (summary, statistics and CRCs included)."""
    info = bag_info(bag)                        # refuses a bag without its summary section
    ours, error = read_messages_list(bag)
    assert error is None
    with open(info["file"], "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        statistics = reader.get_summary().statistics
        theirs = [(channel.topic, message.log_time, message.data)
                  for _, channel, message in reader.iter_messages(log_time_order=True)]
    assert statistics.message_count == info["message_count"] == len(theirs)
    assert sorted(theirs) == sorted((topic, log_time, data) for topic, _, log_time, data in ours)
    return theirs


def check_bag(bag, summary: str, mode: str) -> int:
    """The bag holds the messages the summary counts, every tick from 0 on; returns its ticks."""
    line = SUMMARY_BAG.search(summary)
    assert line and line.group(1) == str(bag), summary
    messages = read_back(bag)
    assert len(messages) == int(line.group(2)) and line.group(3) == "0"
    ticks = {}
    for topic, (message_type, stamp_of) in TICK_TOPICS.items():
        stamps = []
        for _, _, data in (entry for entry in messages if entry[0] == topic):
            stamp = stamp_of(deserialize_message(data, message_type))
            stamps.append(stamp.sec * 1_000_000_000 + stamp.nanosec)
        assert stamps == [k * TICK_NS for k in range(len(stamps))], topic
        ticks[topic] = len(stamps)
    # the ticks the loop answered carry a PWM; a stop can leave the last state published unanswered
    assert ticks["/dsp/pwm"] <= ticks["/wire/joint_states"] <= ticks["/dsp/pwm"] + 1
    if mode == "composed":   # monitor and recorder take the same messages in one process
        assert int(SUMMARY_TICKS.search(summary).group(1)) == ticks["/dsp/pwm"], summary
    return ticks["/wire/joint_states"]


def anchor_time(run: RecordedRun, anchor: str, final_size: int) -> float:
    """When the run reached ``anchor`` (MODES); ``final_size``: the reference's bag, bytes."""
    reached = {"start": lambda: True, "running": run.live.running.is_set, "closed": run.closed,
               "ending": lambda: run.bag_size() >= ENDING * final_size or run.closed()}[anchor]
    while not reached():
        assert run.live.poll() is None, run.finish()
        time.sleep(POLL)
    return run.started if anchor == "start" else time.monotonic()


def interrupt(run: RecordedRun, anchor: str, moment: float, second, final_size: int) -> tuple:
    """SIGINT ``moment`` s after ``anchor``, then ``second`` (delay, signal) if any: (outcome, None);
    or, if the run closed its bag before (counting from anything but that), no signal and
    (None, s from the anchor to the bag closed)."""
    anchored = anchor_time(run, anchor, final_size)
    while time.monotonic() < anchored + moment:
        if anchor != "closed" and run.closed():
            closed_after = time.monotonic() - anchored
            run.finish()
            return None, closed_after
        time.sleep(POLL)
    before_running = not run.live.running.is_set()
    run.live.send_signal(signal.SIGINT)
    if second is not None:
        delay, signum = second
        time.sleep(delay)
        if run.live.poll() is None:
            run.live.send_signal(signum)
    stdout, stderr = run.finish()
    return {"before_running": before_running, "returncode": run.live.returncode, "stdout": stdout,
            "stderr": stderr}, None


def moments(pick: random.Random, counts: dict, running: float, closed: float) -> list:
    """(anchor, span, fraction): SIGINT ``fraction * span`` s after the anchor, ``span`` being the
    reference's time from the anchor to its bag closed (CLOSED_MOMENTS after that), the fractions
    spread evenly, one in each n-th of start-up (up to "graph running") or of the rest of the way;
    ``running`` and ``closed``: s from the reference's start."""
    reach = {"start": (closed, running / closed), "running": (closed - running, 1.0),
             "ending": ((1.0 - ENDING) * (closed - running), 1.0), "closed": (CLOSED_MOMENTS, 1.0)}
    return [(anchor, reach[anchor][0], reach[anchor][1] * (index + pick.random()) / count)
            for anchor, count in counts.items() for index in range(count)]


def test_ctrl_c_at_random_moments_leaves_a_summary_and_a_complete_bag(tmp_path, ros_env):
    pick = random.Random(SEED)
    landed = []
    for mode, (flags, duration, counts) in MODES.items():
        expected = round(duration * 1e9 / TICK_NS)
        reference = RecordedRun(tmp_path / f"{mode}-reference", flags, duration)
        running, closed, (stdout, stderr) = reference_times(reference)
        assert reference.live.returncode == 0 and "Traceback" not in stderr, stderr
        assert check_bag(reference.bag, stdout, mode) == expected
        final_size = reference.bag_size()
        for index, (anchor, span, fraction) in enumerate(moments(pick, counts, running, closed)):
            second = (pick.uniform(0.0, 0.2), pick.choice([signal.SIGINT, signal.SIGTERM])) if index % 3 == 2 else None
            interrupted = False
            for attempt in range(5):
                run = RecordedRun(tmp_path / f"{mode}-{index}-{attempt}", flags, duration)
                outcome, closed_after = interrupt(run, anchor, fraction * span, second, final_size)
                if outcome is None:    # a run faster than the last one closed its bag first: again, in its time
                    span = 0.9 * closed_after
                    continue
                interrupted = True
                stdout, stderr = outcome["stdout"], outcome["stderr"]
                where = (f"{mode} #{index}, {fraction * span:.3f} s after {anchor} (reference: running at "
                         f"{running:.2f} s, closed at {closed:.2f} s), second signal {second}:\n{stdout}{stderr}")
                assert outcome["returncode"] == 130, where
                assert "Traceback" not in stderr and stderr.splitlines()[-1] == "wire-sim: interrupted; nodes stopped", \
                    where
                ticks = check_bag(run.bag, stdout, mode)
                assert ticks <= expected, where
                assert not running_nodes(run.claim.domain_id), where
                landed.append((mode, anchor, outcome["before_running"], ticks))
                if anchor != "start" or any(kind == mode and before for kind, _, before, _ in landed):
                    break
                # this run came up sooner than the reference did (the reference met a busier moment of a
                # loaded machine) and no interrupt of this mode has come before "graph running" yet:
                # again, at half the time
                span *= 0.5
            assert interrupted, f"{mode} #{index}: every run closed its bag before {fraction:.2f} of the way"
    for mode in MODES:   # some came before the first tick, some while it ran
        assert {before for kind, _, before, _ in landed if kind == mode} == {True, False}, landed
    print(f"{len(landed)} interrupts (mode, counted from, before 'graph running', ticks recorded): {landed}")


def test_ctrl_c_while_wire_sim_loads_its_modules_is_one_line(ros_env):
    """SIGINT as soon as rclpy's library is mapped (wire-sim is importing its modules, before any
    node exists): status 130 and one line, not a KeyboardInterrupt traceback."""
    for _ in range(3):
        process = subprocess.Popen(["wire-sim", "run", "--duration", "1"], env=ros_env, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            while "_rclpy_pybind11" not in Path(f"/proc/{process.pid}/maps").read_text():
                assert process.poll() is None and time.monotonic() < deadline, "wire-sim never loaded rclpy"
                time.sleep(0.002)
            process.send_signal(signal.SIGINT)
            _, stderr = process.communicate(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
        assert process.returncode == 130 and "Traceback" not in stderr, stderr
        assert stderr.splitlines()[-1] in ("wire-sim: interrupted", "wire-sim: interrupted; nodes stopped"), stderr


@pytest.mark.parametrize("argv, status", [(["bag", "info", "no-such-bag"], 2), (["run", "--duration", "-1"], 2),
                                          (["--help"], 0)])
def test_a_signal_in_the_exit_of_a_finished_command_is_ignored(ros_env, tmp_path, argv, status):
    """Once a command is over (a refusal, an argument error, a help page), its process ignores
    SIGINT and SIGTERM to the end: CPython's exit would put their default back (a Ctrl-C there
    ended a refused `identify` by the signal, status -2, after its one line). The handlers are read
    by the last exit handler, and a SIGINT sent there changes neither the status nor the output."""
    probe = ("import atexit, os, signal, sys\n"
             "def last():\n"
             "    print('ignored', [signal.getsignal(s) is signal.SIG_IGN for s in (signal.SIGINT, signal.SIGTERM)])\n"
             "    os.kill(os.getpid(), signal.SIGINT)\n"
             "atexit.register(last)   # the first registered: the last to run\n"
             f"sys.argv = ['wire-sim', *{argv!r}]\n"
             "from wire_bringup.entry import main\n"
             "sys.exit(main())\n")
    result = subprocess.run([sys.executable, "-c", probe], env=ros_env, cwd=tmp_path, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == status, result.stderr
    assert result.stdout.splitlines()[-1] == "ignored [True, True]", result.stdout
    assert "Traceback" not in result.stderr and "KeyboardInterrupt" not in result.stderr, result.stderr


@pytest.mark.parametrize("package, executable, node, args", [
    ("wire_recorder_node", "wire_recorder", "wire_recorder", ["-p", "bag:={bag}"]),
    ("wire_plant_node", "wire_plant_node", "wire_plant", [])])
def test_a_node_process_stopped_while_it_ends_exits_normally(ros_env, tmp_path, package, executable, node, args):
    """A node's process, as wire-sim starts it (or ros2 run), stopped by SIGINT and then sent SIGINT
    every 2 ms until it is gone: one stop, status 0 (the later signals come while it closes and
    exits, as a stop from wire-sim can meet a recorder that is ending by itself). Before, a signal
    after its stop block killed it with SIGINT's status, and wire-sim called the run failed."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.signals import SignalHandlerOptions
    path = Path(get_package_prefix(package)) / "lib" / package / executable
    command = [str(path), "--ros-args", *[arg.format(bag=tmp_path / "bag") for arg in args]]
    process = subprocess.Popen(command, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]), signal_handler_options=SignalHandlerOptions.NO)
    try:
        looking = rclpy.create_node("interrupt_check", context=context)
        deadline = time.monotonic() + 60
        while node not in looking.get_node_names():
            assert process.poll() is None and time.monotonic() < deadline, f"{executable} never came up"
            time.sleep(0.05)
        time.sleep(0.2)   # its stop block is in effect once its node exists
        deadline = time.monotonic() + 60
        while process.poll() is None and time.monotonic() < deadline:
            process.send_signal(signal.SIGINT)
            time.sleep(0.002)
        output = process.communicate(timeout=60)[0]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        rclpy.try_shutdown(context=context)
    assert process.returncode == 0, output
    assert "Traceback" not in output, output
    if package == "wire_recorder_node":   # the bag it closed: complete, empty
        assert bag_info(tmp_path / "bag")["message_count"] == 0


def test_a_signal_inside_nested_stop_blocks_leaves_later_ones_ignored_for_good():
    """The run's block inside the command's (graph.run inside report_run): a SIGINT taken by the
    inner one stops both's work, and a second one after both blocks are left is ignored, not
    Python's KeyboardInterrupt at the exit (the CI failure: status -2 instead of 130)."""
    import os
    from wire_graph.runtime import STOP_SIGNALS, stop_on_signals
    saved = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    stops = []
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        with stop_on_signals(lambda: stops.append("outer"), ignore_once_stopped=True):
            with stop_on_signals(lambda: stops.append("inner"), ignore_once_stopped=True):
                os.kill(os.getpid(), signal.SIGINT)
        assert stops == ["inner"]
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        os.kill(os.getpid(), signal.SIGINT)   # raises KeyboardInterrupt if the handler came back
        with stop_on_signals(lambda: stops.append("unsignalled")):   # no signal: the handler before it
            pass
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        signal.signal(signal.SIGINT, signal.default_int_handler)
        with stop_on_signals(lambda: stops.append("outer"), ignore_once_stopped=True):
            with stop_on_signals(lambda: stops.append("inner"), ignore_once_stopped=True):
                pass
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler and stops == ["inner"]
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
