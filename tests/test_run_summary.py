"""What `wire-sim run` says about its run, as a user reads it: the law it started with, the laws it
switched to and their update times, the reference it followed (also after a change at run time),
columns that line up, `held back` only when a reader really held the loop back, a summary piped
into `head`, and commands without nodes stopped by Ctrl-C."""

import json
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from wire_recorder_node.bagfile import bag_file, read_metadata

from conftest import REPO, LiveRun, SimulatedClock


def wire_sim(env, *args, timeout=300, **options):
    return subprocess.run(["wire-sim", *map(str, args)], env=env, capture_output=True, text=True, timeout=timeout,
                          **options)


def test_a_switch_at_zero_names_the_law_that_ran(tmp_path, ros_env):
    """--switch 0:hinf: the header, the JSON and the bag's run description name hinf, the law of
    every tick, not the configured pd."""
    bag = tmp_path / "bag"
    result = wire_sim(ros_env, "run", "--duration", "0.2", "--switch", "0:hinf", "--bag", bag, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["law"] == "hinf" and list(summary["laws"]) == ["hinf"]
    assert read_metadata(bag_file(bag))["law"] == "hinf"
    text = wire_sim(ros_env, "run", "--duration", "0.2", "--switch", "0:hinf")
    assert text.stdout.startswith("wire-sim run: law hinf, square at 0.5 Hz, 0.2 s simulated")


def test_a_law_switched_in_near_the_end_has_its_update_time_and_the_columns_line_up(tmp_path, ros_env):
    """A law switched in 0.05 s before the end (a tenth of the controller's report period) is
    reported with its update time; with a law name longer than the label column, every value
    still starts in the same column."""
    laws = tmp_path / "laws"
    shutil.copytree(REPO / "config/controllers", laws)
    long_name = "a_law_with_a_rather_long_name_indeed"
    shutil.copy(laws / "pd.yaml", laws / f"{long_name}.yaml")
    params = tmp_path / "graph.yaml"
    params.write_text(f"wire_controller:\n  ros__parameters:\n    controllers_dir: {laws}\n")
    result = wire_sim(ros_env, "run", "--duration", "1", "--params", params, "--law", long_name,
                      "--switch", "0.95:hinf")
    assert result.returncode == 0, result.stderr
    rows = result.stdout.splitlines()[1:]
    column = 2 + len(f"law {long_name}")      # the longest label, then one space, then every value
    for row in rows:
        label = row[2:column].rstrip()
        assert label and "  " not in label and row[column] == " ", result.stdout
    hinf = next(row for row in rows if row.lstrip().startswith("law hinf"))
    assert re.search(r"5\.0 % of ticks, \d+\.\d us per update$", hinf), result.stdout
    as_json = json.loads(wire_sim(ros_env, "run", "--duration", "1", "--switch", "0.95:hinf", "--json").stdout)
    assert as_json["laws"]["hinf"]["compute_time_mean"] > 0.0


def test_a_plain_run_is_not_said_to_be_held_back(ros_env):
    """No outside subscriber, composed: no publish waited for a reader, whatever the machine's load
    (a publish that is only slow, the thread preempted, is not a held-back one)."""
    burner = subprocess.Popen(["python3", "-c", "while True: pass"])   # a busy core beside the run
    try:
        result = wire_sim(ros_env, "run", "--duration", "2", "--json")
    finally:
        burner.kill()
        burner.wait()
    summary = json.loads(result.stdout)
    assert summary["publish_waits"] == 0 and summary["outside_subscribers"] == {}
    assert "held back" not in wire_sim(ros_env, "run", "--duration", "0.5").stdout


def test_a_change_of_the_reference_at_run_time_is_in_the_summary(ros_env):
    """`wire-sim param wire_controller reference.shape sine` during a paced run stopped by Ctrl-C:
    the header says from when the sine was followed, and the metrics are those of the square wave
    before it. The change is asked for by the plant's simulated time, 1 s into the second 5 s plateau
    of a 0.1 Hz square wave: paced at real time, the run cannot pass that plateau's end before the
    call lands unless the call takes 4 s, so the metrics end on a settled plateau however loaded
    the machine (a change that lands just after a step would end them on a plateau 20 ms old)."""
    with LiveRun(ros_env, "--duration", "0", "--real-time-factor", "1", "--frequency", "0.1", "--json") as run, \
            SimulatedClock(ros_env) as clock:
        run.wait_running()
        asked = clock.wait_until(6.0, run)
        changed = wire_sim(ros_env, "param", "wire_controller", "reference.shape", "sine")
        assert changed.returncode == 0, changed.stderr
        clock.wait_until(asked + 1.0, run)            # the sine followed for a while
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=60)
    assert run.returncode == 130, stderr
    summary = json.loads(stdout)
    change = summary["reference_changes"][0]
    ran = summary["ticks"] * 200e-6
    assert change["parameters"] == {"shape": "sine"} and asked <= change["time"] < ran, (change, asked, ran)
    assert summary["metrics_until"] == change["time"] and summary["reference"] == "square"
    assert summary["steady_state_error"] < 0.05, summary   # the square wave's plateaus only


def test_a_summary_piped_into_head_ends_without_a_traceback(tmp_path, ros_env):
    """`wire-sim run --bag B | head -2`: head takes two lines and goes; the run still ends normally
    (status 0, no BrokenPipeError), its bag complete."""
    bag = tmp_path / "bag"
    pipeline = subprocess.run(f"wire-sim run --duration 0.5 --bag {bag} | head -2; echo \"status ${{PIPESTATUS[0]}}\"",
                              shell=True, executable="/bin/bash", env=ros_env, capture_output=True, text=True,
                              timeout=300)
    lines = pipeline.stdout.splitlines()
    assert lines[0].startswith("wire-sim run: law pd") and lines[-1] == "status 0", pipeline.stdout
    assert "Traceback" not in pipeline.stderr and "BrokenPipe" not in pipeline.stderr, pipeline.stderr
    assert (bag / "metadata.yaml").is_file()


@pytest.mark.parametrize("words", [
    ["sweep", "--laws", "pd,hinf", "--n", "400", "--duration", "2", "--workers", "2"],
    ["compare", "--duration", "20"],
], ids=lambda words: words[0])
def test_ctrl_c_of_a_command_on_a_process_pool_is_one_line(tmp_path, words):
    """SIGINT to the process group (what a terminal's Ctrl-C does) while the workers compute: one
    line, status 130, no worker traceback, no worker left, nothing written."""
    out = tmp_path / ("sweep" if words[0] == "sweep" else "results.md")
    process = subprocess.Popen(["wire-sim", *words, "--out", str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=tmp_path,
                               env=dict(os.environ, WIRE_SIM_CONFIG=str(REPO / "config")))
    try:
        deadline = time.monotonic() + 120
        while len(children(process.pid)) < 2:       # the pool's workers are up
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.1)
        time.sleep(1.0)
        workers = children(process.pid)
        os.killpg(process.pid, signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, stderr
    assert [line for line in stderr.splitlines() if line.startswith("wire-sim")] == [
        f"wire-sim {words[0]}: interrupted; nothing written"], stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    deadline = time.monotonic() + 10   # the workers and multiprocessing's resource tracker end with it
    while [pid for pid in workers if Path(f"/proc/{pid}").exists()] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in workers if Path(f"/proc/{pid}").exists()]
    assert not out.exists() and not [path for path in tmp_path.rglob("*") if path.is_file()]


def children(pid: int) -> list[int]:
    """The process ids of ``pid``'s children."""
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(word) for word in found]


def test_a_ctrl_c_inside_a_c_callback_still_ends_the_command_in_one_line(tmp_path):
    """A Ctrl-C that lands in a C callback (numba's kernel cache has one: an interrupted `identify`
    met it) cannot be raised there; wire-sim delivers it again once the callback returned: the
    command's one line and status 130, not Python's "Exception ignored" report."""
    script = tmp_path / "callback.py"
    script.write_text(
        "import ctypes, sys, time\n"
        "from wire_bringup import cli\n"
        "def body():\n"
        "    raise KeyboardInterrupt\n"
        "def command(args):\n"
        "    ctypes.CFUNCTYPE(None)(body)()\n"
        "    time.sleep(30)\n"
        "    return 0\n"
        "cli.run_command = command\n"
        "sys.exit(cli.main(['run']))\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, WIRE_SIM_CONFIG=str(REPO / "config")))
    assert result.returncode == 130 and result.stderr == "wire-sim: interrupted; nodes stopped\n", result.stderr


def test_a_finalizer_that_fails_after_a_ctrl_c_is_not_reported(tmp_path):
    """A Ctrl-C that leaves an object half-built (llvmlite's, inside numba: an interrupted
    `identify` met one) makes its __del__ fail when it is collected on the way out: the command
    still ends in its one line and status 130, without Python's "Exception ignored" report."""
    (tmp_path / "bag").mkdir()
    script = tmp_path / "finalizer.py"
    script.write_text(
        "import os, signal, sys, time\n"
        "from wire_bringup import cli\n"
        "class HalfBuilt:\n"
        "    def __init__(self):\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        time.sleep(1)\n"
        "        self.handle = 1\n"
        "    def __del__(self):\n"
        "        del self.handle\n"
        "def command(args):\n"
        "    HalfBuilt()\n"
        "    return 0\n"
        "cli.identify.run = lambda args, config: command(args)\n"
        "sys.exit(cli.main(['identify', 'bag']))\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60,
                            env=dict(os.environ, WIRE_SIM_CONFIG=str(REPO / "config")), cwd=tmp_path)
    assert result.returncode == 130 and result.stderr == "wire-sim identify: interrupted; nothing written\n", \
        result.stderr
