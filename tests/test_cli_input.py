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
