"""`wire-sim switch` and `wire-sim param` as a user meets them, measured side by side in one run.

    python bench/param_latency.py [--calls 8] [--json]

Each call is a `wire-sim` subprocess, timed from its start to its end (median and worst of
``--calls``), against graphs started with `wire-sim run --duration 0` on a domain of the
benchmark's own: composed (as fast as it goes), composed paced to real time, `--processes`, and
composed again with Fast DDS's default announcement period (3 s instead of the run's 0.2 s);
then with no graph: no `--domain-id` and no run going (an empty lock folder), a `--domain-id`
that nobody on this machine holds, and one that a process here holds (one call: it waits the
longest). Where the time of a call goes is measured by a probe process that does what
`wire-sim switch` does, step by step, against the composed and the processes graph (medians).
Target: a call that finds its graph under 1.5 s.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from wire_bringup.domains import PROFILE_VARIABLE, claim

REPO = Path(__file__).resolve().parent.parent
RUNNING = "wire-sim: graph running on ROS_DOMAIN_ID"
TARGET = 1.5   # s, a call that finds its graph (issue 14)
GRAPHS = {"composed": ("composed graph", []),                                  # name: (label, run arguments)
          "composed_paced": ("composed, paced to real time", ["--real-time-factor", "1"]),
          "processes": ("--processes graph", ["--processes"]),
          "composed_default_announcements": ("composed, Fast DDS's 3 s announcements", [])}
WITH_DEFAULT_ANNOUNCEMENTS = "composed_default_announcements"
PROBED = ("composed", "processes")   # graphs whose calls are also measured step by step
STEPS = ("python_start", "imports", "domain_lookup", "participant_and_node", "discovery", "call", "close", "exit")
# Fast DDS's own announcement period, for the comparison (domains.DISCOVERY_PROFILE has 0.2 s)
DEFAULT_ANNOUNCEMENTS = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fast_dds_default" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseAnnouncement><sec>3</sec><nanosec>0</nanosec></leaseAnnouncement>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
"""
SWITCHES = ["hinf", "pd"]                                           # in turn
PARAMETER = ["wire_controller", "reference.frequency", "0.5"]      # its default: the run is unchanged
# What `wire-sim switch pd --domain-id D` does, step by step; prints its start and end (wall clock)
# and {step: seconds}.
PROBE = """
import json, sys, time
started = time.time()
marks = [time.perf_counter()]
def step(): marks.append(time.perf_counter()); return marks[-1] - marks[-2]
import wire_bringup.cli
from wire_bringup import domains
from wire_bringup.parameters_client import ParameterClient
from rcl_interfaces.srv import SetParameters
steps = {"imports": step()}
domains.claimed("run"); steps["domain_lookup"] = step()
client = ParameterClient(int(sys.argv[1])); steps["participant_and_node"] = step()
client.service("wire_controller", SetParameters, "set_parameters"); steps["discovery"] = step()
assert client.set("wire_controller", "law", "pd") is None; steps["call"] = step()
client.close(); steps["close"] = step()
print(json.dumps({"started": started, "steps": steps, "ended": time.time()}), flush=True)
"""


def timed(command, env) -> tuple[float, subprocess.CompletedProcess]:
    """Wall seconds of ``command`` from start to end, and its result."""
    start = time.perf_counter()
    result = subprocess.run(command, env=env, capture_output=True, text=True, cwd=REPO, timeout=120)
    return time.perf_counter() - start, result


def calls(count: int, command_for, env, expect_code: int) -> list[float]:
    """Wall seconds of ``count`` calls (command_for(i)); each must exit with expect_code."""
    seconds = []
    for index in range(count):
        elapsed, result = timed(command_for(index), env)
        if result.returncode != expect_code:
            raise RuntimeError(f"{' '.join(command_for(index))}: exit {result.returncode}: {result.stderr.strip()}")
        seconds.append(elapsed)
    return seconds


class Graph:
    """`wire-sim run --duration 0 ARGS` until stopped; started once it says it is running."""

    def __init__(self, env, domain_id: int, args):
        self.process = subprocess.Popen(["wire-sim", "run", "--duration", "0", "--domain-id", str(domain_id), *args],
                                        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                        cwd=REPO, start_new_session=True)
        for line in self.process.stderr:
            if line.startswith(RUNNING):
                break
        else:
            raise RuntimeError(f"wire-sim run {' '.join(args)} did not start (exit {self.process.wait()})")

    def stop(self) -> None:
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()


def probe_steps(count: int, env, domain_id: int) -> dict:
    """Median seconds of each step of a call (PROBE), with the interpreter's start and exit."""
    rows = []
    for _ in range(count):
        launched = time.time()
        result = subprocess.run([sys.executable, "-c", PROBE, str(domain_id)], env=env, capture_output=True,
                                text=True, cwd=REPO, timeout=120)
        exited = time.time()
        if result.returncode != 0:
            raise RuntimeError(f"probe: {result.stderr.strip()}")
        report = json.loads(result.stdout)
        rows.append({"python_start": report["started"] - launched, **report["steps"],
                     "exit": exited - report["ended"]})
    return {name: statistics.median(row[name] for row in rows) for name in rows[0]}


def summary(prefix: str, seconds: list[float]) -> dict:
    return {f"{prefix}_median_s": statistics.median(seconds), f"{prefix}_worst_s": max(seconds)}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=8, help="calls of each kind (default 8)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    results = {"target_s": TARGET}
    with claim("bench") as domain, tempfile.TemporaryDirectory(prefix="wire-param-latency-") as scratch:
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        env.pop("ROS_DOMAIN_ID", None)
        env.pop(PROFILE_VARIABLE, None)
        default_profile = Path(scratch, "fast_dds_default.xml")
        default_profile.write_text(DEFAULT_ANNOUNCEMENTS)
        explicit = ["--domain-id", str(domain.domain_id)]
        for name, (_, graph_args) in GRAPHS.items():
            graph_env = dict(env, **{PROFILE_VARIABLE: str(default_profile)}) if name == WITH_DEFAULT_ANNOUNCEMENTS else env
            graph = Graph(graph_env, domain.domain_id, graph_args)
            try:
                results.update(summary(f"{name}_switch", calls(
                    args.calls, lambda i: ["wire-sim", "switch", SWITCHES[i % 2], *explicit], env, 0)))
                results.update(summary(f"{name}_param", calls(
                    args.calls, lambda i: ["wire-sim", "param", *PARAMETER, *explicit], env, 0)))
                if name in PROBED:
                    steps = probe_steps(args.calls, env, domain.domain_id)
                    results.update({f"{name}_step_{step}_s": value for step, value in steps.items()})
            finally:
                graph.stop()
        nobody_here = dict(env, WIRE_SIM_DOMAIN_LOCKS=str(Path(scratch, "locks")))   # no claim in it
        results.update(summary("no_run_going", calls(args.calls, lambda i: ["wire-sim", "switch", "hinf"],
                                                     nobody_here, 2)))
        results.update(summary("unclaimed_domain", calls(args.calls, lambda i: ["wire-sim", "switch", "hinf", *explicit],
                                                         nobody_here, 2)))
        results["held_domain_no_graph_s"] = calls(1, lambda i: ["wire-sim", "switch", "hinf", *explicit], env, 2)[0]
    if args.json:
        print(json.dumps(results))
        return results
    width = 44
    print(f"wall time of a call, s (median / worst of {args.calls}); target {TARGET:g} s for a call that finds its graph")
    print(f"{'':{width}}{'switch':>13}{'param':>13}")
    for name, (label, _) in GRAPHS.items():
        print(f"{label:{width}}" + "".join(f"{results[f'{name}_{kind}_median_s']:6.2f} /{results[f'{name}_{kind}_worst_s']:5.2f}"
                                           for kind in ("switch", "param")))
    print("no graph (one line, exit 2):")
    for key, label in (("no_run_going", "no --domain-id, no run going"),
                       ("unclaimed_domain", "a --domain-id nobody here holds")):
        print(f"  {label:{width - 2}}{results[f'{key}_median_s']:6.2f} /{results[f'{key}_worst_s']:5.2f}")
    print(f"  {'a --domain-id a process here holds':{width - 2}}{results['held_domain_no_graph_s']:6.2f} (one call)")
    print(f"where a call's time goes, s (medians of {args.calls})".ljust(width) + "".join(f"{name:>13}" for name in PROBED))
    for step in STEPS:
        print(f"  {step.replace('_', ' '):{width - 2}}" + "".join(f"{results[f'{name}_step_{step}_s']:13.3f}"
                                                                  for name in PROBED))
    return results


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
