"""Two graphs on one DDS domain: refused on one machine before the second starts; seen through each
other's traffic otherwise (a graph on another machine, or one that did not take this machine's
lock), where each says so in one line and stops, its bag tick-complete and free of the other's
messages."""

import json
import re
import signal
import subprocess

from rclpy.serialization import deserialize_message
import yaml

from wire_recorder_node.bagfile import bag_info

from conftest import LiveRun, RUNNING
from test_interrupts import TICK_NS, TICK_TOPICS, check_bag, read_back

DOMAIN = re.compile(rf"^{RUNNING} (\d+) ")


def domain_of(run: LiveRun) -> int:
    line = next(line for line in run.stderr_lines if line.startswith(RUNNING))
    return int(DOMAIN.match(line).group(1))


def until_stopped(tmp_path, env, name, *flags) -> LiveRun:
    """``wire-sim run --duration 0 --bag NAME`` on a domain it claims itself, once it ticks."""
    environment = {key: value for key, value in env.items() if key != "ROS_DOMAIN_ID"}
    return LiveRun(environment, "--duration", "0", "--bag", str(tmp_path / name), *flags).wait_running()


def ordered_and_whole(bag) -> dict:
    """The bag reads back whole (read_back: the project's reader and mcap's, CRCs checked), `rerun
    mcap check --full` finds every topic's timelines in order, and each every-tick topic holds
    ticks 0, 1, 2, ... with no other stamp; returns the ticks per topic."""
    messages = read_back(bag)
    check = subprocess.run(["rerun", "mcap", "check", "--full", str(bag_info(bag)["file"])], capture_output=True,
                           text=True, timeout=120)
    rows = [line.split() for line in check.stdout.splitlines() if re.match(r"^\S+ +(\d+|\?) +\d+ +/", line)]
    assert check.returncode == 0 and rows and all(row[0] == "ok" for row in rows), check.stdout
    ticks = {}
    for topic, (message_type, stamp_of) in TICK_TOPICS.items():
        stamps = [stamp_of(deserialize_message(data, message_type)) for name, _, data in messages if name == topic]
        stamps = [stamp.sec * 1_000_000_000 + stamp.nanosec for stamp in stamps]
        assert stamps == [k * TICK_NS for k in range(len(stamps))], topic
        ticks[topic] = len(stamps)
    return ticks


def test_a_second_run_on_a_taken_domain_is_refused_and_the_first_goes_on(tmp_path, ros_env):
    """The issue's case: `wire-sim run --duration 0 --bag A`, then `wire-sim run --domain-id N
    --duration 0.5 --bag B` on its domain: B is refused in one line at once (no bag B), A runs on
    and, stopped, has a complete bag with nothing lost."""
    with until_stopped(tmp_path, ros_env, "A") as first:
        domain = domain_of(first)
        second = subprocess.run(["wire-sim", "run", "--domain-id", str(domain), "--duration", "0.5", "--bag",
                                 str(tmp_path / "B")], env=ros_env, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2 and second.stderr == (
            f"wire-sim: --domain-id: ROS_DOMAIN_ID {domain} is taken: wire-sim run (pid {first.process.pid}) "
            "publishes the graph's topics on it on this machine; choose another, or leave the domain out for a free "
            "one\n"), second.stderr
        assert not (tmp_path / "B").exists()
        replay = subprocess.run(["wire-sim", "replay", str(tmp_path / "nothing"), "--domain-id", str(domain)],
                                env=ros_env, capture_output=True, text=True, timeout=60)
        assert replay.returncode == 2
        first.send_signal(signal.SIGINT)
        stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 130 and "Traceback" not in stderr and "schedule misses" not in stdout, stderr
    ticks = check_bag(tmp_path / "A", stdout, "composed")
    assert ticks > 0


def test_a_graph_that_sees_another_graphs_traffic_says_so_and_stops(tmp_path, ros_env):
    """A second graph on the same domain that did not take this machine's lock (another machine's,
    as far as the first can tell): whichever sees the other's messages says so in one line and
    stops with status 2; neither bag holds a message of the other, both stay tick-complete and
    ordered, and the recorder notes the refusal in metadata.yaml."""
    with until_stopped(tmp_path, ros_env, "A") as first:
        domain = domain_of(first)
        elsewhere = dict(ros_env, ROS_DOMAIN_ID=str(domain), WIRE_SIM_DOMAIN_LOCKS=str(tmp_path / "locks"))
        second = subprocess.run(["wire-sim", "run", "--duration", "2", "--bag", str(tmp_path / "B")],
                                env=elsewhere, capture_output=True, text=True, timeout=120)
        stdout, stderr = first.communicate(timeout=120)
    runs = {"A": (first.returncode, stderr), "B": (second.returncode, second.stderr)}
    for name, (code, text) in runs.items():
        lines = [line for line in text.splitlines() if line.startswith("wire-sim:") and "graph running" not in line]
        assert code == 2 and "Traceback" not in text, f"{name}: {text}"
        assert lines and "another graph publishes on" in lines[-1] and "ROS_DOMAIN_ID" in lines[-1], f"{name}: {text}"
        metadata = tmp_path / name / "metadata.yaml"
        if not metadata.exists():   # B refused before it recorded anything
            continue
        ticks = ordered_and_whole(tmp_path / name)
        assert ticks["/dsp/pwm"] <= ticks["/wire/joint_states"] <= ticks["/clock"] <= ticks["/dsp/pwm"] + 1, ticks
        custom = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]["custom_data"]
        if "foreign" in custom:
            assert json.loads(custom["foreign"])["refused"] > 0


def test_a_parameter_declaration_on_the_wall_clock_is_no_other_graph(tmp_path, ros_env):
    """rclpy's Node declares use_sim_time before its clock follows /clock, so a node starting during
    a run (a parameter client) announces it stamped on the wall clock: the recorder leaves that
    declaration out (its stamp would break the bag's order on the messages' own time, which `rerun
    mcap check` checks) and counts no other graph for it. A parameter *change* stamped off the
    run's time is still another graph's (not in the bag, noted in metadata.yaml); the run itself
    ends normally, and its bag is in order."""
    import time
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
    from rclpy.qos import qos_profile_parameter_events
    from rclpy.signals import SignalHandlerOptions
    from wire_recorder_node.bagfile import read_messages_list
    bag = tmp_path / "A"
    with LiveRun(ros_env, "--duration", "8", "--bag", str(bag)).wait_running() as run:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = rclpy.create_node("late_client", context=context)
            publisher = node.create_publisher(ParameterEvent, "/parameter_events", qos_profile_parameter_events)
            deadline = time.monotonic() + 30
            while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:   # monitor, recorder
                time.sleep(0.05)
            assert publisher.get_subscription_count() >= 2
            value = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False)
            wall = node.get_clock().now().to_msg()   # this node runs on the wall clock
            publisher.publish(ParameterEvent(stamp=wall, node="/late_client",
                                             new_parameters=[Parameter(name="use_sim_time", value=value)]))
            publisher.publish(ParameterEvent(stamp=wall, node="/elsewhere",
                                             changed_parameters=[Parameter(name="use_sim_time", value=value)]))
            time.sleep(0.5)
        finally:
            rclpy.try_shutdown(context=context)
        stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 0, stderr
    events = [deserialize_message(data, ParameterEvent)
              for _, _, _, data in read_messages_list(bag, topics=["/parameter_events"])[0]]
    assert not {"/late_client", "/elsewhere"} & {event.node for event in events}
    assert {event.node for event in events} >= {"/wire_plant", "/wire_controller", "/dsp_bridge"}
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert json.loads(custom["foreign"])["refused"] == 1   # the change alone
    ordered_and_whole(bag)
