"""`wire-sim identify` as a user waits for it: the whole command on the DSP's readings of
docs/identification.md's two recordings, stage by stage.

    python bench/identify_command.py [--repeats 3] [--json]

The recordings are made first (not timed): `wire-sim run` of the excitation (10.5 s) and of the slow
triangle (8 s) with config/sensor_noise.yaml, as the page's block for the readings records them.
Then ``--repeats`` times `wire-sim identify BAG --triangle BAG --readings` in a process of its own,
and once the same command in this process with its stages timed: reading the bags, the
identification (the output-error fit), the figures built and the files written (the report, three
PNGs), and its imports, timed in a fresh process. Figures: the median of the repeats, and the stages of the timed run.
"""

import argparse
import contextlib
import io
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

from wire_bringup.domains import claim

REPO = Path(__file__).resolve().parent.parent
EXCITATION = ["--law", "identify", "--reference", "triangle", "--amplitude", "10", "--offset", "0",
              "--frequency", "0.2", "--duration", "10.5"]
TRIANGLE = ["--law", "identify_triangle", "--reference", "triangle", "--amplitude", "1", "--offset", "0",
            "--frequency", "0.25", "--duration", "8"]
NOISE = ["--params", str(REPO / "config" / "sensor_noise.yaml")]
STAGES = {"bags read": ("wire_bringup.experiment", "Experiment", "__init__"),
          "identification": ("wire_core.identification", "identify", None),
          "figures built": ("wire_bringup.identify", ("response_figure", "paper_figure", "readings_figure"), None),
          "files written": ("wire_core.outputs", "Outputs", "write")}


IMPORTS = ("wire_bringup.cli", "wire_bringup.identify", "wire_core.identification")   # before a bag is read


def staged(arguments: list[str]) -> dict:
    """Seconds of each of STAGES in one run of the command in this process, and of the command's
    imports (IMPORTS) in a process of their own."""
    import importlib
    probe = "import time; t = time.perf_counter(); " + "; ".join(f"import {module}" for module in IMPORTS) + \
        "; print(time.perf_counter() - t)"
    spent = {"imports (in a fresh process)": float(subprocess.run([sys.executable, "-c", probe], check=True,
                                                                  capture_output=True, text=True).stdout)}
    from wire_bringup import cli

    def timed(name, function):
        def run(*args, **kwargs):
            begun = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - begun
        return run
    for name, (module_name, owners, method) in STAGES.items():
        module = importlib.import_module(module_name)
        for owner in (owners if isinstance(owners, tuple) else (owners,)):
            if method:
                holder = getattr(module, owner)
                setattr(holder, method, timed(name, getattr(holder, method)))
            else:
                setattr(module, owner, timed(name, getattr(module, owner)))
    begun = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):   # its "wrote ..." line
        code = cli.main(arguments)
    if code:
        raise SystemExit(f"identify_command: the command failed (status {code})")
    spent["whole command (after the imports)"] = time.perf_counter() - begun
    return spent


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    held = claim("bench")
    env = dict(os.environ, ROS_DOMAIN_ID=str(held.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        print("recording the excitation (10.5 s) and the triangle (8 s) with the sensors' noise...", file=sys.stderr)
        for name, run in (("ident", EXCITATION), ("triangle", TRIANGLE)):
            subprocess.run(["wire-sim", "run", *run, *NOISE, "--bag", str(folder / name)], env=env, check=True,
                           capture_output=True, timeout=600)
        command = ["identify", str(folder / "ident"), "--triangle", str(folder / "triangle"), "--readings",
                   "--out", str(folder / "plant.yaml"), "--overwrite"]
        walls = []
        for repeat in range(args.repeats):
            print(f"wire-sim identify, {repeat + 1}/{args.repeats}...", file=sys.stderr)
            started = time.perf_counter()
            subprocess.run(["wire-sim", *command], env=env, check=True, capture_output=True, timeout=600)
            walls.append(time.perf_counter() - started)
        stages = staged(command)
    results = {"command_s": statistics.median(walls), **{f"{name} s": value for name, value in stages.items()}}
    if args.json:
        print(json.dumps(results))
        return results
    print(f"wire-sim identify --readings (10.5 s + 8 s of readings), median of {args.repeats}: "
          f"{results['command_s']:.2f} s; one run in this process, by stage:")
    for name, value in stages.items():
        print(f"  {name:<36} {value:6.2f} s")
    return results


if __name__ == "__main__":
    main()
