"""What a new user types: every command's help, and mistakes answered in one line before any work."""

import argparse
import subprocess

import pytest
import yaml

from wire_bringup.cli import build_parser

from conftest import REPO


def commands(parser, prefix=()):
    """Every (sub)command's argument list, e.g. ("bag", "info")."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from commands(sub, (*prefix, name))
            return
    yield prefix


@pytest.mark.parametrize("words", list(commands(build_parser())), ids=" ".join)
def test_every_command_has_a_help(words, capsys):
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args([*words, "--help"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: wire-sim {' '.join(words)}")


def wire_sim(env, *args):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=120)


def test_an_existing_bag_is_refused_and_left_as_it_was(tmp_path, ros_env):
    bag = tmp_path / "taken"
    bag.mkdir()
    (bag / "taken_0.mcap").write_bytes(b"an earlier recording")
    result = wire_sim(ros_env, "run", "--duration", "0.1", "--bag", str(bag))
    assert result.returncode == 2 and result.stderr == f"wire-sim: --bag: {bag} exists already; name a new bag or remove that one\n"
    assert sorted(path.name for path in bag.iterdir()) == ["taken_0.mcap"]
    assert (bag / "taken_0.mcap").read_bytes() == b"an earlier recording"


@pytest.mark.parametrize("node", ["wire_plant", "dsp_bridge"])
def test_a_tick_in_a_parameter_file_is_refused(tmp_path, ros_env, node):
    params = tmp_path / "tick.yaml"
    params.write_text(yaml.safe_dump({node: {"ros__parameters": {"tick": 0.0001}}}))
    result = wire_sim(ros_env, "run", "--duration", "0.1", "--params", str(params))
    assert result.returncode == 2
    assert result.stderr == (f"wire-sim: {params}: {node}: tick: wire-sim runs the graph at 0.0002 s, "
                             "the paper's sample time (got 0.0001)\n")


def test_a_bad_coefficient_file_is_named_with_its_reason(tmp_path, ros_env):
    laws = tmp_path / "laws"
    laws.mkdir()
    (laws / "pd.yaml").write_text((REPO / "config/controllers/pd.yaml").read_text())
    bad = yaml.safe_load((laws / "pd.yaml").read_text())
    bad["coefficients"]["kpp"] = 1.0
    (laws / "typo.yaml").write_text(yaml.safe_dump(bad))
    params = tmp_path / "graph.yaml"
    params.write_text(yaml.safe_dump({"wire_controller": {"ros__parameters": {"controllers_dir": str(laws)}}}))
    chosen = wire_sim(ros_env, "run", "--duration", "0.1", "--params", str(params), "--law", "typo")
    assert chosen.returncode == 2 and chosen.stderr.count("\n") == 1
    assert chosen.stderr.startswith(f"wire-sim: wire_controller: law: {laws / 'typo.yaml'}: coefficients.kpp")
    other = wire_sim(ros_env, "run", "--duration", "0.1", "--params", str(params), "--json")
    assert other.returncode == 0, other.stderr
    warnings = [line for line in other.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and warnings[0].startswith(
        f"wire-sim: warning: wire_controller skipped {laws / 'typo.yaml'}: coefficients.kpp")


def test_duration_zero_runs_until_ctrl_c(ros_env):
    import json
    import signal
    import time
    from conftest import LiveRun
    run = LiveRun(ros_env, "--duration", "0", "--json").wait_running()
    time.sleep(1.5)
    run.send_signal(signal.SIGINT)
    stdout, stderr = run.communicate(timeout=30)
    assert run.returncode == 130, stderr
    summary = json.loads(stdout)
    assert summary["interrupted"] and summary["ticks"] > 2000 and summary["duration"] == 0.0


def free_port() -> int:
    import socket
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("flags, line", [
    (["--rerun"], "wire-sim: --rerun: no display here (DISPLAY and WAYLAND_DISPLAY are not set); "
                  "on a headless box use --rerun-serve or --rrd FILE"),
    (["--rerun-connect", "notaurl"], "wire-sim: --rerun-connect: not a Rerun URL: 'notaurl' "
                                     "(expected rerun+http://HOST:PORT/proxy)"),
])
def test_a_viewer_that_cannot_be_had_is_refused_before_the_run(tmp_path, ros_env, flags, line):
    env = {key: value for key, value in ros_env.items() if key not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = wire_sim(env, "run", "--duration", "0.1", "--bag", str(tmp_path / "bag"), *flags)
    assert result.returncode == 2 and result.stderr == line + "\n"
    assert not (tmp_path / "bag").exists()


def test_no_viewer_at_the_connect_address_is_one_line(ros_env):
    port = free_port()
    result = wire_sim(ros_env, "run", "--duration", "0.1", "--rerun-connect", f"rerun+http://127.0.0.1:{port}/proxy")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert result.stderr.startswith(f"wire-sim: --rerun-connect: no viewer listening at 127.0.0.1:{port} (")


def test_a_taken_viewer_port_is_one_line(ros_env):
    import socket
    from wire_bringup.dashboard import WEB_VIEWER_PORT
    with socket.socket() as taken:
        taken.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        taken.bind(("127.0.0.1", WEB_VIEWER_PORT))
        taken.listen()
        result = wire_sim(ros_env, "run", "--duration", "0.1", "--rerun-serve")
    assert result.returncode == 2 and result.stderr == (
        f"wire-sim: --rerun-serve: port {WEB_VIEWER_PORT} on 127.0.0.1 is taken (another viewer?); "
        "stop it, or use --rrd FILE\n")
