"""Property-based fuzzing of the validation layer and the output policy (issue 20).

Generated command lines, ROS parameter files (``node: ros__parameters:``, also ``/**``),
coefficient files and Python API calls (wire_sim.plant, law, reference, simulate, linear_loop,
sweep, design_hinf, read_bag, HinfDesign.write), with wrong types, NaN, inf, huge, negative and
zero values, binary files (non-UTF-8 bytes, NUL bytes), folders where files are meant and output
targets that exist. Each example runs in a sandbox folder of files that exist before it (an
.md, .png, .yaml, .rrd, .csv, a folder, a binary file, a malformed YAML file, a copy of
config/controllers/pd.yaml, a recorded bag, a copy of config/ that WIRE_SIM_CONFIG names, so that
default outputs land in the sandbox too). Asserted for every example:

- a command exits 0 or 2, an API call returns or raises wire_sim.ConfigError: a traceback, another
  status or another exception is a failure;
- a refusal is one line (on stderr, starting with ``wire-sim``), and it writes nothing;
- no file that existed changed (but the targets of an ``--overwrite``), and no ``.NAME.partial-PID``
  temporary file is left.

The command line runs in this process (``wire_bringup.cli.main``, from the sandbox): it is much
faster than a subprocess. Where a command would start work that is not the fuzzer's business it is
stopped at that point, everything before it real: ``wire-sim run`` at its DDS domain (the graph),
``tune`` at its minutes of search, ``switch``/``param`` at the service call, ``replay`` where it
would publish; the process pool of ``compare`` and ``faults`` is the calling process (``workers=1``, the
same functions). ``test_wire_sim_run_in_a_subprocess`` runs ``wire-sim run`` itself, graph and all.

Reproducible: the default profile ``wire-sim-ci`` is derandomized (the same examples on every run,
no example database), so CI never fails by chance; a failure prints its falsifying example.
A longer random exploration:

    WIRE_SIM_FUZZ=explore python -m pytest tests/test_fuzz.py -q    # random seed, 10x the examples
    WIRE_SIM_FUZZ=explore WIRE_SIM_FUZZ_SEED=N python -m pytest ...  # that exploration again
    WIRE_SIM_FUZZ_SCALE=K                                            # K x the examples (either mode)

Explore mode prints ``wire-sim fuzz: explore, seed N`` first, and notes it with every falsifying
example of a sandboxed test; every falsifying example also comes with its ``@reproduce_failure`` blob.

The last sections hold a test for each hole this fuzzer found, its smallest reproduction as the
explicit example: [1]..[22], each fixed in the layer it belonged to (docs/bad-input.md lists them).
A hole found next is pinned the same way while it is open, with ``xfail(strict=True, reason="DEFECT:
...")`` and its input left out of the broad strategies; strict xfail fails the test once it is fixed.
"""

import contextlib
import copy
import hashlib
import io
import os
from pathlib import Path
import random
import re
import shutil
import subprocess
import sys
import tempfile

from hypothesis import HealthCheck, Phase, example, given, note, seed, settings, strategies as st
import numpy as np
import pytest
import yaml

import wire_sim as ws
from wire_bringup import cli, domains
from wire_core import fault_study, report, tuning
from wire_core.validation import (MIN_BAG_SIZE, ConfigError, argument, bag_duration, bag_size, duration, finite,
                                  non_negative, numeric_array, positive, rate, read_text, read_yaml, sample_period, seed as seed_rule, whole_number, within)

from conftest import REPO, ros_environment

# -- profiles and budgets -----------------------------------------------------------------------

MODE = os.environ.get("WIRE_SIM_FUZZ", "ci")
if MODE not in ("ci", "explore"):
    raise ValueError(f"WIRE_SIM_FUZZ: must be ci or explore (got {MODE!r})")
EXPLORE = MODE == "explore"
SEED = int(os.environ.get("WIRE_SIM_FUZZ_SEED") or random.SystemRandom().randrange(2 ** 32)) if EXPLORE else None
SCALE = float(os.environ.get("WIRE_SIM_FUZZ_SCALE") or (10 if EXPLORE else 1))
_COMMON = dict(deadline=None, database=None, print_blob=True,
               suppress_health_check=list(HealthCheck))   # slow examples and function-scoped ros_env are meant
settings.register_profile("wire-sim-ci", derandomize=True, **_COMMON)
settings.register_profile("wire-sim-explore", derandomize=False, **_COMMON)
PROFILE = settings.get_profile("wire-sim-explore" if EXPLORE else "wire-sim-ci")
NO_SHRINKING = (Phase.explicit, Phase.reuse, Phase.generate)


def fuzz(examples: int, **options):
    """The profile with ``examples`` examples (times WIRE_SIM_FUZZ_SCALE); in explore mode, SEED."""
    def decorate(test):
        test = settings(PROFILE, max_examples=max(1, round(examples * SCALE)), **options)(test)
        return seed(SEED)(test) if EXPLORE else test
    return decorate


@pytest.fixture(scope="module", autouse=True)
def announce_seed(request):
    """Explore mode: the seed, on the terminal before the first example (past pytest's capture)."""
    if EXPLORE:
        plugins = request.config.pluginmanager
        with plugins.get_plugin("capturemanager").global_and_fixture_disabled():
            plugins.get_plugin("terminalreporter").write_line(
                f"wire-sim fuzz: explore, seed {SEED} (again: WIRE_SIM_FUZZ=explore WIRE_SIM_FUZZ_SEED={SEED})")
    yield


# -- values -------------------------------------------------------------------------------------

SPECIAL_NUMBERS = [0, 0.0, -0.0, 1, -1, 0.0002, 0.0001, 0.00021, 0.0004, 0.01, 0.0102, 3600.0, 3600.0001, 1e-300,
                   5e-324, 1e308, -1e308, 2 ** 31, 2 ** 32 - 1, 2 ** 32, 2 ** 63, 2 ** 64 + 1, -2 ** 63, 10 ** 400,
                   float("nan"), float("inf"), float("-inf")]
NUMBERS = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS), st.floats(), st.integers(), st.fractions(max_denominator=10 ** 6),
    st.decimals(allow_nan=True, allow_infinity=True), st.complex_numbers(max_magnitude=1e6),
    st.floats().map(np.float64), st.floats(width=32).map(np.float32),
    st.integers(-2 ** 63, 2 ** 63 - 1).map(np.int64), st.integers(0, 255).map(np.uint8))
JUNK = st.one_of(
    st.none(), st.booleans(), st.text(max_size=8), st.binary(max_size=8),
    st.sampled_from(["0.0002", "1e-4", "nan", ".inf", "", " ", "yes", "pd", [], {}, (), set(), [1.0], [[1.0]],
                     np.array([]), np.array(float("nan")), np.array([1.0, 2.0]), np.array(["a"]), Path("pd.yaml"),
                     object(), Ellipsis, print]),
    st.lists(st.one_of(st.floats(), st.integers(), st.text(max_size=3)), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
VALUES = st.one_of(NUMBERS, JUNK)


# What a YAML file can hold: PyYAML's safe types, and scalars as they are written by hand.
YAML_SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(), st.sampled_from(SPECIAL_NUMBERS[:-4] + [float("nan"), float("inf")]),
    st.floats(), st.text(max_size=6), st.binary(max_size=4), st.dates(),
    st.sampled_from(["0.0002", "2e-4", "1e400", ".nan", "-.inf", "0x10", "1_000", "yes", "~", "12:30"]))
YAML_VALUES = st.recursive(YAML_SCALARS, lambda children: st.one_of(
    st.lists(children, max_size=3), st.dictionaries(st.text(max_size=5), children, max_size=3)), max_leaves=6)
# Text spliced into a YAML file: its syntax, anchors and aliases (a recursive one), tags, bytes.
YAML_SNIPPETS = ["\t", ": ", "[", "]", "{", "}", "'", '"', "- ", "\n  ", "? ", "---\n", "...\n", "%YAML 1.1\n",
                 "&a ", "*a", "!!binary ", "!!python/object/apply:os.system ['true']", "!!set ", "!!float ",
                 "!!int ", "!!bool ", "!!timestamp ", "<<: *a\n",
                 "&a [*a]", "&a {x: *a}", "\x00", "\ufeff", "\x85", "1e400", ".nan", "-.inf", "2e-4", "#", "|\n"]


@st.composite
def spliced(draw, text: str) -> bytes:
    """text with up to three edits: a YAML snippet inserted, a cut, a byte that is not UTF-8."""
    data = text.encode()
    for _ in range(draw(st.integers(0, 3))):
        at = draw(st.integers(0, len(data)))
        kind = draw(st.sampled_from(["snippet", "snippet", "cut", "byte"]))
        if kind == "snippet":
            data = data[:at] + draw(st.sampled_from(YAML_SNIPPETS)).encode() + data[at:]
        elif kind == "cut":
            data = data[:at]
        else:
            data = data[:at] + bytes([draw(st.sampled_from([0x00, 0x80, 0xc3, 0xfe, 0xff]))]) + data[at:]
    return data


# -- documents ------------------------------------------------------------------------------------

LAW_FILES = ("pd", "observer", "smc", "hinf", "hinf_paper", "identify", "identify_triangle")
LAW_DOCUMENTS = {name: yaml.safe_load((REPO / "config/controllers" / f"{name}.yaml").read_text()) for name in LAW_FILES}
WIRE_ACTUATOR = yaml.safe_load((REPO / "config/wire_actuator.yaml").read_text())
# What makes an identification law's excitation longer or finer gets values that are wrong or far too
# large (refused: the excitation is bounded to a run's hour, [9]), not large ones within the bound: those
# would fill hundreds of MB on a machine others use.
SCALING = {"periods", "duration", "resolution", "f0", "clock_divider", "cycles", "speed", "start", "order"}
SMALL_BAD = st.one_of(st.sampled_from([0, -1, -0.5, float("nan"), float("inf"), float("-inf"), None, True, "1", [],
                                       {}, [1.0, 2.0], "multisine", "chirp", "prbs", 1, 2.5, 10 ** 15, 1e300,
                                       1e-12, 5e-324]))


def paths(document, prefix=()):
    """Every (path, value) of a nested document, containers included."""
    yield prefix, document
    if isinstance(document, dict):
        for key, value in document.items():
            yield from paths(value, (*prefix, key))
    elif isinstance(document, list):
        for index, value in enumerate(document):
            yield from paths(value, (*prefix, index))


@st.composite
def mutated(draw, document, keys=st.text(max_size=8)):
    """A copy of document with up to three edits: a value replaced (a generated one, or one of another
    kind), a key or list item removed, an unknown key added, a list grown."""
    document = copy.deepcopy(document)
    for _ in range(draw(st.integers(0, 3))):
        where, value = draw(st.sampled_from(list(paths(document))))
        if not where:
            continue
        *parent_path, last = where
        parent = document
        for step in parent_path:
            parent = parent[step]
        scaling = any(step in SCALING for step in where if isinstance(step, str))
        kind = draw(st.sampled_from(["replace", "replace", "remove", "add", "grow"]))
        if kind == "replace":
            parent[last] = draw(SMALL_BAD if scaling else YAML_VALUES)
        elif kind == "remove":
            del parent[last]
        elif kind == "add" and isinstance(value, dict):
            value[draw(keys)] = draw(SMALL_BAD if scaling else YAML_VALUES)
        elif kind == "grow" and isinstance(value, list) and not scaling:
            value.append(copy.deepcopy(value[-1]) if value and draw(st.booleans()) else draw(YAML_SCALARS))
    return document


@st.composite
def coefficient_files(draw) -> bytes:
    """A coefficient file: a shipped one edited (its law, sample_period, coefficients), as YAML,
    sometimes spliced; or no mapping at all."""
    name = draw(st.sampled_from(LAW_FILES))
    document = draw(mutated(LAW_DOCUMENTS[name], keys=st.sampled_from(["kpp", "law", "A", "", "x.y", "provenance"])))
    if draw(st.booleans()):
        document["sample_period"] = draw(st.one_of(st.sampled_from(
            [0.0002, 0.0004, 0.0001, 0.00021, 0.01, 0.0102, 0, -0.0002, 2e-4, 1, float("nan"), float("inf"), 1e300,
             1e305, "0.0002", True, None]), st.floats()))
    if draw(st.integers(0, 5)) == 0:
        document["law"] = draw(st.one_of(st.sampled_from(["pd", "lti", "fuzzy", "", "PD", "hinf"]), YAML_SCALARS))
    if draw(st.integers(0, 9)) == 0:
        document = draw(YAML_VALUES)
    text = yaml.safe_dump(document, sort_keys=False)
    return draw(spliced(text)) if draw(st.integers(0, 3)) == 0 else text.encode()


PARAMETER_NAMES = sorted({name for section in WIRE_ACTUATOR.values() for name in section["ros__parameters"]}
                         | {"faults.sensor", "reference.shape", "motor_sensor.bits", "gain", "law", "tick",
                            "controllers_dir", "switch_schedule", "lockstep_observers", "use_sim_time", ""})
NODE_NAMES = ["wire_plant", "dsp_bridge", "wire_controller", "/wire_plant", "/**/wire_controller", "/**", "/**",
              "wire_plants", "", "/"]


@st.composite
def parameter_files(draw, offline_only: bool = False) -> bytes:
    """A ROS parameter file: the shipped one edited, or sections of generated nodes and parameters
    (also ``/**``), as YAML, sometimes spliced. ``offline_only``: nothing that makes a run of the
    graph slow (real_time_factor, duration, peer_timeout)."""
    if draw(st.booleans()):
        document = draw(mutated(WIRE_ACTUATOR, keys=st.sampled_from(PARAMETER_NAMES)))
    else:
        document = {}
        for _ in range(draw(st.integers(0, 3))):
            node = draw(st.one_of(st.sampled_from(NODE_NAMES), YAML_SCALARS))
            body = draw(st.one_of(
                st.dictionaries(st.sampled_from(PARAMETER_NAMES), YAML_VALUES, max_size=4).map(
                    lambda values: {"ros__parameters": values}),
                st.just({"ros__parameters": None}), st.just({"parameters": {}}), YAML_VALUES))
            try:
                document[node] = body
            except TypeError:     # an unhashable generated key
                pass
    if offline_only and isinstance(document, dict):
        for body in document.values():
            if isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict):
                for name in ("real_time_factor", "duration", "peer_timeout", "watchdog_timeout"):
                    body["ros__parameters"].pop(name, None)
    text = yaml.safe_dump(document, sort_keys=False)
    return draw(spliced(text)) if draw(st.integers(0, 3)) == 0 else text.encode()


# -- the sandbox ----------------------------------------------------------------------------------

PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(13)
EXISTING = {
    "report.md": b"# an earlier report\n", "figure.png": PNG, "recording.rrd": b"RRF2\x00\x00earlier",
    "trace.csv": b"time,command\n0,0\n", "binary.bin": b"\x89\xff\xfe\x00\x01binary\x00",
    "nul.yaml": b"law: pd\x00\n", "latin1.yaml": "law: caf\xe9\n".encode("latin-1"), "malformed.yaml": b"law: [\n",
    "params.yaml": yaml.safe_dump({"wire_plant": {"ros__parameters": {"coulomb_friction": 3.0}}}).encode(),
    "pd.yaml": (REPO / "config/controllers/pd.yaml").read_bytes(), "afile": b"a plain file\n",
    "folder/inside.txt": b"kept\n", "folder/hinf-sensitivity.png": PNG, "oldsweep/sweep.md": b"# an old sweep\n",
    "fakebag/metadata.yaml": b"rosbag2_bagfile_information: [\n", "fakebag/fakebag_0.mcap": b"\x89MCAP0\r\nshort",
    "docs/results.md": b"# results\n", "docs/results.png": PNG, "docs/faults.md": b"# faults\n",
    "docs/faults.png": PNG, "docs/hinf-sensitivity.png": PNG, "docs/hinf-controller.png": PNG,
    "shots.png/inside.txt": b"a folder named like a figure\n",
}
# Paths as a command line gives them, relative to the sandbox (the working directory); "@/" is the
# sandbox's absolute path. No path outside the sandbox: a hole in the policy must not reach the repository.
FILES = sorted(EXISTING) + ["link.md", "config/controllers/pd.yaml", "config/design/hinf.yaml",
                            "config/wire_actuator.yaml", "bag/bag_0.mcap", "bag/metadata.yaml", "cut.mcap",
                            "fuzzed.yaml"]
FOLDERS = ["folder", "empty", ".", "config", "config/controllers", "fakebag", "bag", "oldsweep", "docs", "shots.png"]
UNDER_A_FILE = ["afile/x.md", "report.md/x.png", "binary.bin/sub/x.yaml"]
FRESH = ["new.md", "new.png", "new.yaml", "new.rrd", "new.csv", "new", "out/new.md", "deep/er/new.yaml",
         "folder/new.md", "empty/new.yaml", ".hidden.md", "sp ace.md", "\u00fcn\u00ef.md", "\udcff.md", "new.MD",
         "new.yaml.png", "new.md.partial-1", "-", "dangling.md", "loop.md", "shots.md", "@/new.md",
         "@/folder/new.yaml"]
LONG = ["x" * 300 + ".md", "d" * 256 + "/x.md"]      # longer than NAME_MAX
TARGETS = st.sampled_from(FILES + FOLDERS + UNDER_A_FILE + FRESH + LONG + ["", "@/report.md", "@/folder", "missing/",
                                                                          "new\nline.md"])
INPUTS = st.sampled_from(FILES + FOLDERS + ["missing.yaml", "missing/", "", "@/pd.yaml", "@/binary.bin"])
# Names that an API message holds as they are (a newline: [22]) or a bag reader stumbles on (too long: [21]),
# for the options that read a file, not a bag.
FILE_INPUTS = st.one_of(INPUTS, st.sampled_from([*LONG, "no\nsuch.yaml"]))
# A bag command's input, a name too long and one with a newline among them.
BAG_INPUTS = st.one_of(INPUTS, st.sampled_from([*LONG, "no\nsuch.mcap"]))
INPUT_FLAGS = {"--plant", "--weights", "--params", "--triangle"}   # options of type options.InputPath
BAG_COMMANDS = {"rrd", "replay", "identify", "bag"}                # their bag: the first argument
TEMPORARY = re.compile(r"^\..+\.partial-\d+$")     # outputs.Outputs.temporary: .NAME.partial-PID
OUTPUT_NAMES = ("sweep.json", "sweep.md", "sweep-map.png", "sweep-metrics.png", "hinf-sensitivity.png",
                "hinf-controller.png")


class Sandbox:
    """A folder of files that exist before an example (EXISTING, a symlink, a dangling one, a copy of
    config/, a recorded bag and one cut short, the example's own generated file), and the check that
    the example left them as they were."""

    def __init__(self, root: Path, bag: Path, generated: bytes | None = None):
        self.root = root
        for name, data in EXISTING.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_bytes(data)
        (root / "empty").mkdir()
        (root / "link.md").symlink_to("report.md")
        (root / "dangling.md").symlink_to("nowhere.md")
        (root / "loop.md").symlink_to("loop.md")
        (root / "baglink.mcap").symlink_to("bag/bag_0.mcap")     # a link into a bag
        (root / "paramslink.yaml").symlink_to("params.yaml")     # a link to an input
        shutil.copytree(REPO / "config", root / "config")
        shutil.copytree(bag, root / "bag")
        mcap = (bag / "bag_0.mcap").read_bytes()
        (root / "cut.mcap").write_bytes(mcap[:len(mcap) // 2])
        if generated is not None:
            (root / "fuzzed.yaml").write_bytes(generated)
            (root / "config/controllers/fz.yaml").write_bytes(generated)
        self.before = self.snapshot()
        if EXPLORE:
            note(f"wire-sim fuzz: explore, seed {SEED}")

    def path(self, token: str) -> str:
        """A command-line path: "@/" is the sandbox's absolute path."""
        return str(self.root) + token[1:] if token.startswith("@/") else token

    def snapshot(self) -> dict:
        """{relative path: ("file", sha256) | ("dir",) | ("link", target)} of everything in the sandbox."""
        entries = {}
        for folder, subfolders, names in os.walk(self.root):
            for name in subfolders + names:
                path = Path(folder, name)
                key = path.relative_to(self.root).as_posix()
                if path.is_symlink():
                    entries[key] = ("link", os.readlink(path))
                elif path.is_dir():
                    entries[key] = ("dir",)
                else:
                    entries[key] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
        return entries

    def replaceable(self, tokens) -> set:
        """What an ``--overwrite`` (overwrite=True) given these arguments may replace: the files they name,
        the report's .png/.md next to one, a design's figures, a sweep's files in a folder, the
        commands' default outputs (docs/, config/controllers/); never the command's inputs, a file
        inside a bag or an MCAP file (issue 29)."""
        return self._named(tokens) - self._never_replaced(tokens)

    def _never_replaced(self, tokens) -> set:
        tokens = [str(token) for token in tokens if isinstance(token, (str, Path))]
        inputs = {tokens[index + 1] for index, token in enumerate(tokens[:-1]) if token in INPUT_FLAGS}
        if tokens[:1] and tokens[0] in BAG_COMMANDS and len(tokens) > 1:
            inputs.add(tokens[1] if tokens[0] != "bag" else tokens[-1])
        real = {os.path.realpath(Path(self.root, self.path(token))) for token in inputs if token}
        protected = set()
        for key, entry in self.before.items():
            path = self.root / key
            if (os.path.realpath(path) in real or key.split("/")[0] in ("bag", "fakebag") or key.endswith(".mcap")
                    or any(os.path.realpath(path).startswith(folder + os.sep) for folder in real)):
                protected.add(key)
        return protected

    def _named(self, tokens) -> set:
        allowed = {key for key in self.before if key.startswith("docs/") or key.startswith("config/controllers/")}
        for token in tokens:
            if not isinstance(token, (str, Path)) or token in ("", "-", "."):
                continue
            path = Path(self.path(str(token)))
            path = path if path.is_absolute() else self.root / path
            try:
                relative = path.relative_to(self.root)
            except ValueError:
                continue
            names = [relative, relative.with_suffix(".png"), relative.with_suffix(".md"),
                     *(relative / name for name in OUTPUT_NAMES),
                     *(relative.parent / f"{relative.stem}{end}" for end in ("-sensitivity.png", "-controller.png"))]
            allowed |= {name.as_posix() for name in names}
        return allowed

    def check(self, replaced=(), wrote: bool = True, refusal_writes=()) -> None:
        """Every file that existed is as it was (but ``replaced``); no temporary file is left; with
        ``wrote`` False (a refusal), nothing new either (but under the folders ``refusal_writes``)."""
        after = self.snapshot()
        left = sorted(key for key in after if TEMPORARY.match(key.rsplit("/", 1)[-1]) and key not in self.before)
        left += [path.name for path in self.root.parent.iterdir() if TEMPORARY.match(path.name)]
        assert not left, f"temporary files left behind: {left}"
        changed = sorted(key for key, entry in self.before.items() if after.get(key) != entry and key not in replaced)
        assert not changed, f"files that existed were changed or removed: {changed}"
        if not wrote:
            new = sorted(key for key in set(after) - set(self.before)
                         if not any(key == folder or key.startswith(folder + "/") for folder in refusal_writes))
            assert not new, f"a refusal wrote {new}"


@pytest.fixture(scope="module")
def recorded_bag(tmp_path_factory):
    """A bag of a 10-tick run (wire-sim run --bag), for the bag commands and read_bag. Tried three
    times: another test session on the machine may kill its recorder (conftest.ros_env before 9d1f021
    killed the nodes of every session)."""
    for attempt in range(3):
        folder = tmp_path_factory.mktemp("recorded")
        result = subprocess.run(["wire-sim", "run", "--duration", "0.002", "--bag", str(folder / "bag"), "--json",
                                 "--log-dir", str(folder / "log")], env=ros_environment(), capture_output=True,
                                text=True, timeout=120)
        if result.returncode == 0:
            return folder / "bag"
    pytest.fail(f"no bag recorded: {result.stderr}")


class Environment(dict):
    """A process environment, shown by its ROS_DOMAIN_ID in falsifying examples."""

    def __repr__(self):
        return f"<environment, ROS_DOMAIN_ID={self.get('ROS_DOMAIN_ID')}>"


@pytest.fixture
def run_env(ros_env):
    """conftest.ros_env (a domain of the test's own; afterwards, no node of it left running)."""
    return Environment(ros_env)


@pytest.fixture(scope="module")
def sandboxes(tmp_path_factory, recorded_bag):
    """sandboxes(generated=None): a context manager giving a fresh Sandbox, removed afterwards."""
    parent = tmp_path_factory.mktemp("sandboxes")

    @contextlib.contextmanager
    def make(generated: bytes | None = None):
        holder = Path(tempfile.mkdtemp(dir=parent))     # a parent of its own: partial files next to root are seen
        try:
            (holder / "box").mkdir()
            yield Sandbox(holder / "box", recorded_bag, generated)
        finally:
            shutil.rmtree(holder, ignore_errors=True)
    return make


# -- running the command line in this process ----------------------------------------------------

class Stopped(Exception):
    """Raised by a stand-in where the command would start work the fuzzer does not do."""


def checked_domain(explicit=None, purpose="run"):
    """own_domain_id's checks (--domain-id, ROS_DOMAIN_ID), without claiming a domain."""
    domain_id = domains._explicit(explicit)
    return 0 if domain_id is None else domain_id


def stop_at_domain(explicit=None, purpose="run"):
    """own_domain_id's checks, then stop: a graph would start publishing here."""
    checked_domain(explicit, purpose)
    raise Stopped(f"{purpose}: the graph would start")


def stop_at_graph(**_arguments):
    raise Stopped("run: the graph would start")


def stop_at_tuning(law, progress=None):
    raise Stopped(f"tune {law}: the search would start")


def stop_at_service(domain, node, name, value):
    raise Stopped(f"param: {node} {name} would be set")


def one_process(function):
    """function with workers=1: the calling process instead of a pool of spawned ones."""
    return lambda *arguments, **options: function(*arguments, **{**options, "workers": 1})


def wire_sim(sandbox: Sandbox, argv: list, environment: dict | None = None):
    """``wire-sim ARGV`` in this process from the sandbox: (exit status, stdout, stderr, why it was
    stopped or None)."""
    import wire_bringup.bag_commands
    import wire_bringup.graph
    import wire_bringup.parameters_client
    argv = [sandbox.path(word) for word in argv]
    out, err = io.StringIO(), io.StringIO()
    stopped = None
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(sandbox.root)
        patch.setenv("WIRE_SIM_CONFIG", str(sandbox.root / "config"))
        for name, value in (environment or {}).items():
            if value is None:
                patch.delenv(name, raising=False)
            else:
                patch.setenv(name, value)
        patch.setattr(cli, "own_domain_id", checked_domain)
        patch.setattr(wire_bringup.graph, "GraphRun", stop_at_graph)
        patch.setattr(wire_bringup.bag_commands, "own_domain_id", stop_at_domain)
        patch.setattr(wire_bringup.parameters_client, "set_parameter", stop_at_service)
        patch.setattr(tuning, "tune", stop_at_tuning)
        patch.setattr(report, "compare", one_process(report.compare))
        patch.setattr(fault_study, "study", one_process(fault_study.study))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main(argv)
            except SystemExit as exit_:
                code = exit_.code or 0
            except Stopped as stop:
                code, stopped = 0, str(stop)
    if stopped and argv[:1] == ["run"] and "--rrd" in argv:
        # the stand-in stopped run before its try/finally (files.discard) began: the .rrd stream's
        # temporary file is the stand-in's leftover, not the command's
        rrd = Path(sandbox.root, argv[argv.index("--rrd") + 1])
        rrd.with_name(f".{rrd.name}.partial-{os.getpid()}").unlink(missing_ok=True)
    return code, out.getvalue(), err.getvalue(), stopped


def assert_answered(sandbox: Sandbox, argv: list, result, refusal_writes=()) -> None:
    """Exit status 0 or 2; a refusal is one line starting with wire-sim and writes nothing (but
    under the folders ``refusal_writes``); files that existed are as they were (but the targets of
    --overwrite); no temporary file left."""
    code, out, err, stopped = result
    note(f"wire-sim {' '.join(map(repr, argv))} -> {code}, stderr {err[-600:]!r}, stopped: {stopped}")
    assert code in (0, 2), f"exit status {code}: {err[-2000:]}"
    if code == 2:
        assert err.startswith("wire-sim") and err.count("\n") == 1 and err.endswith("\n"), \
            f"the refusal is not one line starting with wire-sim: {err!r}"
    sandbox.check(replaced=sandbox.replaceable(argv) if "--overwrite" in argv else (),
                  wrote=code == 0 and stopped is None, refusal_writes=refusal_writes)


def options(draw, pool: dict, at_most: int = 5) -> list:
    """A command line's options drawn from {flag: strategy of its value, or None for a switch}."""
    words = []
    for flag in draw(st.lists(st.sampled_from(sorted(pool)), max_size=at_most, unique=True)):
        words += [flag] if pool[flag] is None else [flag, draw(pool[flag])]
    return words


def numbers_text(valid: list, scale_limit: float | None = None):
    """Text of a number option: valid values, and numbers and words that are not (NaN, inf, huge,
    negative, zero, hex, Unicode digits, empty). ``scale_limit``: generated floats above it, which
    would be valid but slow, are left out."""
    floats = st.floats()
    if scale_limit is not None:
        floats = floats.filter(lambda x: not (scale_limit < x <= 3600.0))
    return st.one_of(st.sampled_from(valid), st.sampled_from(
        ["0", "-0", "-1", "nan", "NaN", "inf", "-inf", "+inf", "1e400", "-1e400", "1e-400", "abc", "", " ", "0x10",
         "1_0", "\u0660", "5e-324", "3600.0001", "0.0001", "0.00019", "4294967296", "99999999999999999999999"]),
        floats.map(repr))


SHORT = numbers_text(["0.0002", "0.0004", "0.002", "0.05", "2e-4", "0.01"], scale_limit=0.05)


def _one_tick(text: str) -> bool:
    try:
        return 0.0002 <= float(text) < 0.0003
    except ValueError:
        return False


def _short_run(text: str) -> bool:
    try:
        return 0.0002 <= float(text) < 0.05
    except ValueError:
        return False


LAW_NAMES = st.sampled_from(["pd", "hinf", "hinf_paper", "observer", "smc", "identify", "identify_triangle", "fz", "fz",
                             "fuzzy", "", "PD", "pd.yaml", "../controllers/pd", "lti", "\udcff", "pd hinf", "./pd"])
LAW_LISTS = st.one_of(LAW_NAMES, st.lists(LAW_NAMES, min_size=1, max_size=2).map(",".join),
                      st.sampled_from([",", "pd,", ",pd", "pd,pd"]))
SHAPES = st.sampled_from(["square", "sine", "step", "triangle", "", "sawtooth", "square,sine", ",", "SQUARE",
                          "square,"])
VARY_NAMES = ["kj", "friction", "backlash", "dj", "ka", "kf", "motor_mass", "load_mass", "load_friction",
              "wire_stiffness", "max_force", "mass", "", " kj "]
BOUNDS = ["0", "1", "12", "0.001", "-30%", "+30%", "30%", "-100%", "200000000%", "1e9", "-1", "nan", "inf", "1e400",
          "abc", "", "%", "5000", "9000"]
VARY = st.one_of(
    st.lists(st.tuples(st.sampled_from(VARY_NAMES), st.sampled_from(BOUNDS), st.sampled_from(BOUNDS),
                       st.sampled_from(["=", "=", ""]), st.sampled_from([":", ":", "", "::"])),
             min_size=1, max_size=3).map(lambda items: ",".join(f"{n}{e}{a}{c}{b}" for n, a, b, e, c in items)),
    st.text(max_size=12).filter(lambda text: "\x00" not in text))
SCHEDULES = st.one_of(
    st.lists(st.tuples(st.one_of(st.sampled_from(["0", "0.001", "1.0", "-1", "nan", "inf", "3601", "abc", ""]),
                                 st.floats().map(repr)), LAW_NAMES), max_size=3).map(
        lambda items: ",".join(f"{t}:{law}" for t, law in items)),
    st.sampled_from(["1.0", ":", ",", "1.0:pd,1.0001:hinf", "0:pd,0:hinf", "1:"]))
URLS = st.sampled_from(["notaurl", "rerun+http://127.0.0.1:1/proxy", "rerun+http://[::1]:1/proxy", "rerun+http://:9876",
                        "rerun+http://[::1/proxy",
                        "rerun+http://127.0.0.1:99999/proxy", "http://127.0.0.1:9876", "rerun+http://127.0.0.1:x/",
                        "", "rerun://127.0.0.1:0"])


def text_without_nul(max_size=10):
    """Text a command line can carry (no NUL byte)."""
    return st.text(max_size=max_size).filter(lambda text: "\x00" not in text)


# -- the validation layer itself ----------------------------------------------------------------------

RULES = {
    "finite": lambda value: finite("x", value),
    "positive": lambda value: positive("x", value),
    "non_negative": lambda value: non_negative("x", value),
    "within": lambda value: within("x", value, -1.0, 1.0),
    "duration": lambda value: duration("x", value),
    "duration_until_stopped": lambda value: duration("x", value, until_stopped=True),
    "whole_number": lambda value: whole_number("x", value, 1, 10),
    "seed": lambda value: seed_rule("x", value),
    "rate": lambda value: rate("x", value),
    "sample_period": lambda value: sample_period("x", value),
    "numeric_array": lambda value: numeric_array("x", value),
    "numeric_array_shape": lambda value: numeric_array("x", value, (2,)),
    "bag_size": lambda value: bag_size("x", value),
    "bag_duration": lambda value: bag_duration("x", value),
}


@fuzz(400)
@given(rule=st.sampled_from(sorted(RULES)), value=st.one_of(VALUES, st.lists(VALUES, max_size=3),
                                                          st.lists(st.lists(NUMBERS, max_size=2), max_size=2)))
def test_every_rule_returns_a_checked_value_or_refuses_in_one_line(rule, value):
    """A rule returns a value of its kind within its bounds, or raises ConfigError "x: REASON", one line."""
    try:
        checked = RULES[rule](value)
    except ConfigError as error:
        assert str(error).startswith("x: ") and "\n" not in str(error) and error.reason and "\n" not in error.reason
        return
    if rule in ("whole_number", "seed"):
        assert type(checked) is int and (1 <= checked <= 10 if rule == "whole_number" else 0 <= checked < 2 ** 32)
    elif rule.startswith("bag_"):
        assert type(checked) is int and (checked == 0 or (checked >= MIN_BAG_SIZE if rule == "bag_size" else
                                                          1 <= checked <= 3600))
    elif rule.startswith("numeric_array"):
        assert checked.dtype == float and np.all(np.isfinite(checked)) and (rule == "numeric_array" or
                                                                            checked.shape == (2,))
    else:
        assert type(checked) is float and np.isfinite(checked)
        assert {"positive": checked > 0, "non_negative": checked >= 0, "within": -1 <= checked <= 1,
                "duration": 2e-4 <= checked <= 3600, "rate": 0 < checked <= 1e6,
                "duration_until_stopped": checked == 0 or 2e-4 <= checked <= 3600,
                "sample_period": 2e-4 <= checked <= 0.01}.get(rule, True)


ARGUMENTS = {
    "duration": argument(duration, until_stopped=True), "positive": argument(positive),
    "within": argument(within, low=0.0, high=1e6), "n": argument(whole_number, int, low=1, high=1_000_000),
    "seed": argument(seed_rule, int), "rate": argument(rate),
    "bag_size": argument(bag_size, int), "bag_duration": argument(bag_duration, int),
}


@fuzz(200)
@given(name=st.sampled_from(sorted(ARGUMENTS)),
       text=st.one_of(text_without_nul(12), numbers_text(["1", "0.5", "2e-4"]), st.integers().map(str)))
def test_an_argparse_type_converts_or_gives_argparse_one_reason(name, text):
    """argument(rule): the checked value, or argparse.ArgumentTypeError with a one-line reason."""
    import argparse
    try:
        ARGUMENTS[name](text)
    except argparse.ArgumentTypeError as error:
        assert str(error) and "\n" not in str(error)


@fuzz(100)
@given(data=st.one_of(st.binary(max_size=40), parameter_files(), coefficient_files()),
       suffix=st.sampled_from([".yaml", ".md", ""]))
def test_a_file_is_read_as_text_or_refused_naming_it(tmp_path_factory, data, suffix):
    """read_text and read_yaml: the text (the document), or ConfigError starting with the file's path, one line."""
    path = tmp_path_factory.mktemp("read") / f"file{suffix}"
    path.write_bytes(data)
    for read in (read_text, read_yaml):
        try:
            read(path)
        except ConfigError as error:
            assert str(error).startswith(f"{path}: ") and "\n" not in str(error)


# -- files ------------------------------------------------------------------------------------------

def api(sandbox: Sandbox, call, replaced=()):
    """call() from the sandbox, with WIRE_SIM_CONFIG its config/: what it returned, or the one-line
    ConfigError it raised (which wrote nothing); the sandbox's files checked either way."""
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(sandbox.root)
        patch.setenv("WIRE_SIM_CONFIG", str(sandbox.root / "config"))
        try:
            value = call()
        except ConfigError as error:
            note(f"ConfigError: {error}")
            assert str(error) and "\n" not in str(error), f"not one line: {str(error)!r}"
            sandbox.check(wrote=False)
            return error
    sandbox.check(replaced=replaced)
    return value


@fuzz(150)
@given(data=parameter_files())
def test_a_parameter_file_is_read_or_refused_in_one_line(sandboxes, data):
    """read_parameter_file (wire-sim run --params) and wire_sim.plant(file) (the plant file of design
    hinf --plant): {role: {name: value}}, a PlantParameters, or one ConfigError naming the file."""
    from wire_bringup.parameter_files import read_parameter_file
    with sandboxes(data) as sandbox:
        parameters = api(sandbox, lambda: read_parameter_file(Path("fuzzed.yaml")))
        if not isinstance(parameters, ConfigError):
            assert set(parameters) <= {"plant", "bridge", "controller"}
        else:
            assert str(parameters).startswith("fuzzed.yaml: ")
        api(sandbox, lambda: ws.plant("fuzzed.yaml"))
        api(sandbox, lambda: ws.plant(sandbox.root / "fuzzed.yaml", coulomb_friction=1.0))


@fuzz(150)
@given(data=coefficient_files())
def test_a_coefficient_file_gives_a_law_or_one_line_naming_it(sandboxes, data):
    """wire_sim.law(file), law(name) in the config's controllers, law(document): a configured law,
    or one ConfigError (naming the file when there is one)."""
    with sandboxes(data) as sandbox:
        by_path = api(sandbox, lambda: ws.law("fuzzed.yaml"))
        if isinstance(by_path, ConfigError):
            assert str(by_path).startswith("fuzzed.yaml: ")
        by_name = api(sandbox, lambda: ws.law("fz"))
        assert type(by_name) is type(by_path)
        try:
            document = yaml.safe_load(data)
        except yaml.YAMLError:
            return
        if isinstance(document, dict):
            api(sandbox, lambda: ws.law(document))


# -- the Python API ----------------------------------------------------------------------------------

PLANT_FIELDS = ["motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping", "force_constant",
                "max_force", "coulomb_friction", "load_coulomb_friction", "backlash", "load_pulley_radius"]
API_PATHS = st.one_of(INPUTS, INPUTS.map(Path), st.sampled_from([None, 5, 1.5, [], {}, True, b"pd.yaml", "pd\x00.yaml",
                                                                  Path("no\x00such")]))


@fuzz(150)
@given(plant_file=st.one_of(st.none(), API_PATHS),
       changes=st.dictionaries(st.sampled_from(PLANT_FIELDS + ["mass", "tick", ""]), VALUES, max_size=3),
       shape=st.one_of(st.sampled_from(["square", "sine", "step", "triangle"]), VALUES),
       frequency=st.one_of(st.just(0.5), VALUES), amplitude=st.one_of(st.just(0.5), VALUES),
       offset=st.one_of(st.just(0.5), VALUES),
       law_source=st.one_of(LAW_NAMES, API_PATHS, st.just({"law": "pd"}), VALUES),
       controllers_dir=st.one_of(st.none(), st.sampled_from(["config/controllers", "empty", "missing", "binary.bin"]),
                                 st.sampled_from([5, b"config"])))
def test_plant_reference_and_law_build_or_refuse_in_one_line(sandboxes, plant_file, changes, shape, frequency,
                                                             amplitude, offset, law_source, controllers_dir):
    """wire_sim.plant, reference and law with generated arguments: a value or one ConfigError."""
    with sandboxes() as sandbox:
        plant = api(sandbox, lambda: ws.plant(sandbox.path(plant_file) if isinstance(plant_file, str) else plant_file,
                                              **changes))
        if not isinstance(plant, ConfigError):
            for name, value in changes.items():
                assert getattr(plant, name) == value
        api(sandbox, lambda: ws.reference(shape, frequency, amplitude, offset))
        api(sandbox, lambda: ws.law(law_source, controllers_dir))


def number_in(value, low: float, high: float) -> bool:
    """Whether value is a number (as the rules read one: numbers.Real, not bool) in [low, high]."""
    import numbers
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        return False
    try:
        return low <= float(value) <= high
    except (OverflowError, ValueError):
        return False


# Valid durations above 0.01 s (slow) are left out.
CHEAP_DURATIONS = st.one_of(st.sampled_from([0.0002, 0.0004, 0.002, 0.01, 2e-4 * 3]), VALUES.filter(
    lambda value: not number_in(value, 0.01, 3600)))


@fuzz(80)
@given(law_choice=st.one_of(st.sampled_from(["pd", "hinf", "smc", "identify"]), VALUES),
       reference=st.one_of(st.none(), st.sampled_from(["sine", "step", "sawtooth"]), VALUES),
       run_duration=CHEAP_DURATIONS,
       plant=st.one_of(st.none(), st.sampled_from(["params.yaml", "binary.bin", "folder"]), VALUES),
       dsp=st.one_of(st.none(), VALUES))
def test_simulate_and_linear_loop_run_or_refuse_in_one_line(sandboxes, law_choice, reference, run_duration, plant, dsp):
    """wire_sim.simulate (and the run's metrics) and linear_loop: a Run, an analysis, or one ConfigError."""
    with sandboxes() as sandbox:
        run = api(sandbox, lambda: ws.simulate(law_choice, reference, run_duration, plant, dsp))
        if not isinstance(run, ConfigError):
            assert len(run.time) == round(run_duration / 2e-4)
            api(sandbox, lambda: run.metrics)
        api(sandbox, lambda: ws.linear_loop(law_choice, plant))


@fuzz(40)
@given(laws=st.one_of(LAW_LISTS, st.lists(LAW_NAMES, max_size=2), VALUES),
       vary=st.one_of(VARY, st.dictionaries(st.sampled_from(VARY_NAMES[:10]),
                                            st.one_of(st.tuples(NUMBERS, NUMBERS), VALUES), max_size=2), VALUES),
       n=st.one_of(st.integers(1, 3), VALUES.filter(lambda value: not number_in(value, 4, 10 ** 7))),
       sample_seed=st.one_of(st.just(0), VALUES),
       run_duration=st.one_of(st.sampled_from([0.0002, 0.002, 0.05]),
                              VALUES.filter(lambda value: not number_in(value, 0, 3600))),
       shape=st.one_of(st.just("square"), SHAPES, VALUES), tolerance=st.one_of(st.none(), VALUES),
       workers=st.sampled_from([None, 1, 1, 0, -1, 1.5, "1", True, 2000]),
       dask=st.sampled_from([None, None, 5, b"tcp://x", []]),
       progress=st.sampled_from([None, None, lambda done, total: None, 5, "bar", True]))
def test_sweep_runs_or_refuses_before_any_run_in_one_line(sandboxes, laws, vary, n, sample_seed, run_duration, shape,
                                                          tolerance, workers, dask, progress):
    """wire_sim.sweep (in this process): a Sweep of n plants per law, or one ConfigError."""
    if workers is None:
        workers = 1          # a pool of spawned processes takes seconds: in this process
    with sandboxes() as sandbox:
        result = api(sandbox, lambda: ws.sweep(laws, vary, n, sample_seed, run_duration, shape, tolerance, workers,
                                               dask, progress=progress))
        if not isinstance(result, ConfigError):
            assert all(len(runs) == n for runs in result.runs.values())


DESIGN_FIELDS = ["rho", "a", "control_weight", "reduced_order", "sample_period", "output_gain", "sensitivity_poles",
                 "complementary_zeros", "complementary_gain", "complementary_proper_pole", "slow_mode_limit",
                 "fast_mode_limit", "discretization_method", "reduction_method", "plant_numerator", "gamma"]


@fuzz(15)
@given(plant=st.one_of(st.none(), st.sampled_from(["params.yaml", "pd.yaml", "binary.bin", "folder", "missing.yaml"]),
                       VALUES),
       weights=st.one_of(st.none(), st.sampled_from(["config/design/hinf.yaml", "malformed.yaml", "nul.yaml",
                                                     "latin1.yaml", "folder", "params.yaml"]), VALUES),
       changes=st.dictionaries(st.sampled_from(DESIGN_FIELDS), st.one_of(SMALL_BAD, VALUES), min_size=1, max_size=2))
def test_design_hinf_designs_or_refuses_in_one_line(sandboxes, plant, weights, changes):
    """wire_sim.design_hinf with generated plants, design files and changes: a design or one ConfigError."""
    with sandboxes() as sandbox:
        api(sandbox, lambda: ws.design_hinf(plant, weights, **changes))


API_TARGETS = TARGETS


class Design:
    """The default HinfDesign, with a short repr for the falsifying examples."""

    def __init__(self):
        self.design = ws.design_hinf()

    def __repr__(self):
        return "wire_sim.design_hinf()"


@pytest.fixture(scope="module")
def design():
    """The default design (0.3 s), once for the module."""
    return Design()


@fuzz(60)
@given(target=st.one_of(API_TARGETS, API_TARGETS.map(Path), st.sampled_from([None, b"new.yaml", 5, ["new.yaml"],
                                                                      "new\x00.yaml"])),
       overwrite=st.one_of(st.booleans(), st.sampled_from(["no", "false", 1, 0, None, [0]])))
def test_a_design_is_written_by_the_output_policy(sandboxes, design, target, overwrite):
    """HinfDesign.write: the file written (an existing one only with overwrite=True), or one ConfigError;
    nothing else changed, no temporary file left."""
    with sandboxes() as sandbox:
        path = sandbox.path(target) if isinstance(target, str) else target
        written = api(sandbox, lambda: design.design.write(path, overwrite=overwrite),
                      replaced=sandbox.replaceable([path]) if overwrite is True else ())
        if not isinstance(written, ConfigError):
            assert Path(sandbox.root, path).read_text().startswith("# Generated by `wire-sim design hinf`")


@fuzz(40)
@given(path=st.one_of(API_PATHS, st.sampled_from(["bag", "bag/bag_0.mcap", "bag/metadata.yaml", "cut.mcap",
                                                  "fakebag", "@/bag"])))
def test_read_bag_reads_a_run_or_refuses_in_one_line(sandboxes, path):
    """wire_sim.read_bag: a Run of the recorded bag, or one ConfigError."""
    with sandboxes() as sandbox:
        where = sandbox.path(path) if isinstance(path, str) else path
        run = api(sandbox, lambda: ws.read_bag(where))
        if not isinstance(run, ConfigError):
            assert len(run.time) > 0 and run.law == "pd"


# -- the command line, in this process --------------------------------------------------------------

@st.composite
def offline_command_lines(draw) -> list:
    """compare, faults, sweep, design hinf_paper, bag info, rrd, replay, identify: generated arguments."""
    command = draw(st.sampled_from(["compare", "faults", "sweep", "design", "bag", "rrd", "replay", "identify"]))
    overwrite = {"--overwrite": None}
    if command in ("compare", "faults"):
        pool = {"--laws": LAW_LISTS, "--duration": SHORT, "--out": TARGETS, **overwrite}
        if command == "compare":
            pool["--reference"] = SHAPES
        # short runs unless generated: the defaults are 4 s (compare) and 3 s (faults, 28 runs)
        words = [command, "--duration", "0.002", *options(draw, pool)]
    elif command == "sweep":
        pool = {"--laws": LAW_LISTS, "--vary": VARY, "--n": st.sampled_from(["1", "2", "3", "0", "-1", "1000001", "1.5",
                                                                              "1e3", "abc", "", "+2", "\u0662"]),
                "--seed": numbers_text(["0", "1", "4294967295"]), "--duration": SHORT,
                "--reference": SHAPES, "--tolerance": numbers_text(["0.05", "1e300"]),
                "--workers": st.sampled_from(["0", "-1", "1.5", "1025", "abc", "", "01"]),
                "--map": st.sampled_from(["friction,backlash", "kj,mass", "kj", "", ",", "kj,kj",
                                          "kj,friction,backlash"]),
                "--out": TARGETS, "--json": None, **overwrite}
        # --workers 1 always (a pool of spawned processes takes seconds), --n 1..3 unless generated
        words = [command, "--workers", "1", "--n", "1", "--duration", "0.05", "--laws", "pd",
                 *options(draw, pool, at_most=6)]
    elif command == "design":
        target = draw(st.sampled_from(["hinf_paper", "hinf_paper", "hinf_pape", ""]))
        words = [command, target, *options(draw, {"--out": TARGETS, "--plant": FILE_INPUTS, "--rrd": TARGETS,
                                                  "--figures": TARGETS, **overwrite})]
        if target == "hinf_paper" and "--plant" not in words and draw(st.booleans()):
            words += ["--plant", draw(FILE_INPUTS)]
    elif command == "bag":
        words = [command, draw(st.sampled_from(["info", "info", "list"])), draw(BAG_INPUTS),
                 *options(draw, {"--json": None})]
    elif command == "rrd":
        words = [command, draw(BAG_INPUTS), *options(draw, {"-o": TARGETS, "--out": TARGETS, **overwrite})]
    elif command == "replay":
        words = [command, draw(BAG_INPUTS), *options(draw, {"--law": LAW_NAMES, "--out": TARGETS, "--json": None,
                                                        "--rate": numbers_text(["1", "1e6"]), "--loop": None,
                                                        "--topics": st.sampled_from(["/wire/joint_states", "/nope"]),
                                                        "--domain-id": st.sampled_from(["7", "300", "-1", "x"]),
                                                        **overwrite})]
    else:
        words = [command, draw(BAG_INPUTS), *options(draw, {"--triangle": BAG_INPUTS, "--out": TARGETS,
                                                            "--controllers-dir": FILE_INPUTS, **overwrite})]
    return words


@fuzz(120)
@given(argv=offline_command_lines())
def test_offline_commands_answer_with_status_0_or_one_line(sandboxes, argv):
    """compare, faults, sweep, design hinf_paper, bag info, rrd, replay, identify from generated command
    lines in a sandbox: status 0 or 2, a refusal one line that writes nothing, nothing that existed
    changed (but what --overwrite names), no temporary file left."""
    with sandboxes(b"law: pd\nsample_period: 0.0002\ncoefficients: {kp: 1.0, kd: 0.01, "
                   b"derivative_time_constant: 0.003}\n") as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


# An output aliased to an input, a link to one, a file inside a bag, an MCAP file (issue 29)
BAG_ALIASES = st.sampled_from(["bag/bag_0.mcap", "bag/metadata.yaml", "bag/new.rrd", "bag/deeper/new.md",
                               "fakebag/new.png", "fakebag/fakebag_0.mcap", "cut.mcap", "baglink.mcap", "@/bag/x.md"])
INPUT_ALIASES = st.sampled_from(["params.yaml", "paramslink.yaml", "@/params.yaml"])


@st.composite
def aliased_command_lines(draw) -> list:
    """A command whose output (--out, -o, --trace, --rrd, --figures) is one of its inputs or a file
    inside a bag, always with --overwrite."""
    command = draw(st.sampled_from(["rrd", "identify", "replay", "design", "compare", "run"]))
    if command == "design":
        plant = draw(INPUT_ALIASES)
        option = draw(st.sampled_from(["--out", "--rrd"]))
        return ["design", "hinf_paper", "--plant", plant, option,
                draw(st.one_of(INPUT_ALIASES, BAG_ALIASES)), "--overwrite"]
    target = draw(BAG_ALIASES)
    return {"rrd": ["rrd", draw(st.sampled_from(["bag", "@/bag", "bag/bag_0.mcap"])), "-o", target, "--overwrite"],
            "identify": ["identify", "bag", "--out", target, "--overwrite"],
            "replay": ["replay", "bag", "--law", "pd", "--out", target, "--overwrite"],
            "compare": ["compare", "--laws", "pd", "--duration", "0.002", "--out", target, "--overwrite"],
            "run": ["run", "--params", draw(INPUT_ALIASES), draw(st.sampled_from(["--trace", "--rrd"])),
                    draw(st.one_of(INPUT_ALIASES, BAG_ALIASES)), "--overwrite"]}[command]


@fuzz(60)
@given(argv=aliased_command_lines())
def test_an_output_aliased_to_an_input_or_inside_a_bag_is_refused_even_with_overwrite(sandboxes, argv):
    """Status 2, one line, before any work, and nothing in the sandbox changed: --overwrite never
    replaces an input or a bag's file."""
    with sandboxes() as sandbox:
        result = wire_sim(sandbox, argv)
        assert result[0] == 2 and result[3] is None, result
        assert_answered(sandbox, argv, result)
        sandbox.check(replaced=(), wrote=False)


@fuzz(40)
@given(data=st.data(), document=coefficient_files().filter(lambda data: b"*a" not in data))
def test_commands_on_a_generated_coefficient_file_answer_in_one_line(sandboxes, data, document):
    """compare, faults and sweep --laws fz, fz.yaml a generated coefficient file in the config's
    controllers: a report, or one line naming the file."""
    command = data.draw(st.sampled_from(["compare", "compare", "faults", "sweep", "sweep"]), "command")
    argv = {"compare": ["compare", "--laws", "fz", "--reference", "square", "--duration", "0.002", "--out", "new.md"],
            "faults": ["faults", "--laws", "fz", "--duration", "0.002", "--out", "new.md"],
            "sweep": ["sweep", "--laws", "fz", "--n", "1", "--workers", "1", "--duration", "0.05", "--vary",
                      "kj=5000:7000", "--out", "new"]}[command]
    with sandboxes(document) as sandbox:
        result = wire_sim(sandbox, argv)
        assert_answered(sandbox, argv, result)
        if result[0] == 2:
            assert result[2].startswith(("wire-sim: --laws: ", f"wire-sim: {sandbox.root}/config/controllers/fz.yaml: ",
                                         "wire-sim: config/controllers/fz.yaml")), result[2]


@fuzz(20)
@given(data=st.data())
def test_design_hinf_refuses_its_bad_options_in_one_line_before_the_design(sandboxes, data):
    """wire-sim design hinf with one option drawn from what it must refuse (an existing --out, --figures
    or --rrd, a folder, a bad --plant or --weights file) and the others generated: status 0 or 2
    (at most a couple of designs run, ~2 s each), one line, nothing that existed changed."""
    bad = {"--out": st.sampled_from(["report.md", "pd.yaml", "folder", "afile/x.yaml", "config/controllers/hinf.yaml"]),
           "--figures": st.sampled_from(["folder", "afile", "report.md/x", "docs"]),
           "--rrd": st.sampled_from(["recording.rrd", "folder", "afile/x.rrd", "link.md", "dangling.md"]),
           "--plant": st.sampled_from(["binary.bin", "folder", "malformed.yaml", "pd.yaml", "missing.yaml", "nul.yaml",
                                       "latin1.yaml", "fuzzed.yaml"]),
           "--weights": st.sampled_from(["binary.bin", "folder", "malformed.yaml", "params.yaml", "fuzzed.yaml", ""])}
    broken = data.draw(st.sampled_from(sorted(bad)), "refused option")
    argv = ["design", "hinf", broken, data.draw(bad[broken], "its value"),
            *options(data.draw, {"--out": TARGETS, "--figures": TARGETS, "--rrd": TARGETS, "--plant": FILE_INPUTS,
                                 "--weights": FILE_INPUTS}, at_most=2)]
    with sandboxes(data.draw(st.one_of(parameter_files(), coefficient_files()), "fuzzed.yaml")) as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


@fuzz(1)
@given(out=st.sampled_from(["new.yaml", "out/new.yaml", "pd.yaml"]),
       figures=st.sampled_from(["figs", "folder", "empty"]), plant=st.sampled_from([None, "params.yaml"]))
def test_design_hinf_with_valid_options_writes_its_files_and_nothing_else(sandboxes, out, figures, plant):
    """wire-sim design hinf --out, --figures in the sandbox, --overwrite: the coefficient file and the
    figures, nothing that existed changed but its targets."""
    argv = ["design", "hinf", "--out", out, "--figures", figures, "--overwrite"] + (["--plant", plant] if plant else [])
    with sandboxes() as sandbox:
        result = wire_sim(sandbox, argv)
        assert_answered(sandbox, argv, result)
        assert result[0] == 0 and (sandbox.root / out).read_text().startswith("# Generated by `wire-sim design hinf`")


@fuzz(40)
@given(law=st.sampled_from(["observer", "smc", "observer", "pid", ""]),
       out=st.one_of(st.none(), TARGETS), overwrite=st.booleans(),
       extra=st.sampled_from([[], ["--json"], ["--overwrite", "--overwrite"], ["--out"], ["extra"]]))
def test_tune_refuses_its_output_before_the_search(sandboxes, law, out, overwrite, extra):
    """wire-sim tune with a generated --out: refused in one line, or it reaches its search (stopped
    there by a stand-in): only with a target it may write."""
    argv = ["tune", law, *(["--out", out] if out is not None else []), *(["--overwrite"] if overwrite else []), *extra]
    with sandboxes() as sandbox:
        result = wire_sim(sandbox, argv)
        assert_answered(sandbox, argv, result)
        if result[3] is not None:       # the search would have started: its target was claimable
            target = Path(sandbox.path(out)) if out else sandbox.root / "config/controllers" / f"{law}.yaml"
            target = target if target.is_absolute() else sandbox.root / target
            assert not target.is_dir() and (overwrite or "--overwrite" in extra or not os.path.lexists(target)), \
                f"tune would have started with the target {target} it must refuse"


ROS_DOMAIN_IDS = st.sampled_from([None, None, "", "7", "seven", "300", " 5 ", "-1", "5.0", "\u0665", "\u00b2",
                                  "\u2460"])


@st.composite
def run_command_lines(draw) -> list:
    """wire-sim run with generated options (in this process: stopped where the graph would start)."""
    pool = {"--law": LAW_NAMES, "--reference": SHAPES, "--frequency": numbers_text(["0.5", "2400", "2500"]),
            "--amplitude": numbers_text(["0.5", "11.788", "12"]), "--offset": numbers_text(["0.5", "-12.288", "20"]),
            "--duration": numbers_text(["0", "0.002", "4", "3600"]), "--switch": SCHEDULES,
            "--params": st.one_of(FILE_INPUTS, st.just("fuzzed.yaml")),
            "--real-time-factor": numbers_text(["0", "1", "1e6"]),
            "--domain-id": st.sampled_from(["7", "0", "232", "233", "300", "-1", "abc", "", "1.5", "2" * 30]),
            "--timeout": numbers_text(["1", "600"]), "--trace": TARGETS, "--bag": TARGETS, "--log-dir": TARGETS,
            "--rrd": TARGETS, "--rerun-connect": URLS, "--json": None, "--processes": None, "--overwrite": None,
            "--max-bag-size": numbers_text(["0", "262144", "100000000"]),
            "--max-bag-duration": numbers_text(["0", "1", "60", "3600"])}
    return ["run", *options(draw, pool, at_most=6)]


@fuzz(200)
@given(argv=run_command_lines(), params=parameter_files(),
       domain=ROS_DOMAIN_IDS)
def test_run_checks_everything_before_the_graph_in_one_line(sandboxes, argv, params, domain):
    """wire-sim run's checks before the graph starts (parameter file, reference, schedule, outputs,
    viewer, domain): status 0 (stopped where the graph would start) or one line; nothing that existed
    changed, no temporary file left."""
    with sandboxes(params) as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv, {"ROS_DOMAIN_ID": domain}))


@fuzz(100)
@given(command=st.sampled_from(["switch", "param", "param"]),
       node=st.sampled_from(["wire_plant", "dsp_bridge", "wire_controller", "plant", ""]),
       name=st.sampled_from(["backlash", "law", "faults.noise", "gain", ""]),
       value=st.one_of(st.sampled_from(["0.5", "[1,", "hinf", ".inf", "1e400", "{a: [", "!!python/name:os.system", "",
                                        "&a [*a]", "'", "- -", "\t", "\x1f", "!!float x", "{a: 1}", "[]", "[1, 2.5]",
                                        "[[1]]", "~", "[1, a]", "[{a: 1}]", "5e-324", "-0.0"]),
                       text_without_nul(8)),
       domain=st.sampled_from([[], ["--domain-id", "300"], ["--domain-id", "x"], ["--domain-id", "7"]]))
def test_switch_and_param_refuse_a_bad_value_before_the_graph_in_one_line(sandboxes, command, node, name, value,
                                                                          domain):
    """wire-sim switch/param: a YAML value read or refused in one line before the service call (stopped there)."""
    argv = (["switch", value] if command == "switch" else ["param", node, name, value]) + domain
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv, {"ROS_DOMAIN_ID": None}))


@fuzz(25)
@given(kp=st.one_of(st.floats(3.0e38, 1e300), st.sampled_from([3.4028234e38, 3.4028236e38, 1e39, 1e-46, 5e-324])),
       precision=st.sampled_from(["float", "double"]))
def test_an_exported_law_compiles_or_its_coefficients_are_refused_in_one_line(tmp_path_factory, kp, precision):
    """Coefficients about float32's range (and below its smallest subnormal): export writes C that
    compiles without a warning, or refuses in one ConfigError; never C holding ``inff``."""
    from wire_core.codegen.sil import C_FLAGS
    folder = tmp_path_factory.mktemp("export")
    document = yaml.safe_load((REPO / "config/controllers/pd.yaml").read_text())
    document["coefficients"]["kp"] = kp
    law_file = folder / "big.yaml"
    law_file.write_text(yaml.safe_dump(document))
    try:
        header, source = ws.export(ws.law(law_file), folder / "c", precision)
    except ConfigError as error:
        assert "\n" not in str(error), error
        return
    assert "inf" not in source.read_text().replace("info", "")
    built = subprocess.run(["gcc", *C_FLAGS, "-c", str(source), "-o", str(folder / "law.o")], capture_output=True,
                           text=True)
    assert built.returncode == 0 and not built.stderr, built.stderr


EXAMPLE_OUTS = st.sampled_from(["new.png", "figure.png", "new.txt", "new", "folder", "bag/x.png", "cut.mcap", "new.pdf"])
EXAMPLE_LAWS = st.sampled_from(["pd", "identify_triangle", "nolaw", "", ",", "pd,,smc", "fakebag"])
EXAMPLES = {"compare_laws.py": {"--laws": EXAMPLE_LAWS, "--out": EXAMPLE_OUTS},
            "design_rho.py": {"--rho": numbers_text(["800"]).filter(lambda text: text != "800"), "--out": EXAMPLE_OUTS},
            "monte_carlo.py": {"--laws": EXAMPLE_LAWS, "--n": st.sampled_from(["0", "-1", "abc", "1.5", "1"]),
                               "--out": EXAMPLE_OUTS},
            "bag_tracking_error.py": {"--out": EXAMPLE_OUTS}}


@st.composite
def example_command_lines(draw) -> list:
    """An example script (examples/) with generated options; bag_tracking_error with a generated bag."""
    name = draw(st.sampled_from(sorted(EXAMPLES)))
    words = [name] + ([draw(BAG_INPUTS)] if name == "bag_tracking_error.py" else [])
    return words + options(draw, EXAMPLES[name], at_most=2)


@fuzz(6)
@given(argv=example_command_lines())
def test_an_example_runs_or_refuses_in_one_line(sandboxes, argv):
    """The examples' options: status 0, or 2 with one line naming the script (argparse's usage and
    error for what it parses itself); no traceback; nothing that existed changed but the figure
    the script was told to write."""
    with sandboxes() as sandbox:
        argv = [sandbox.path(word) for word in argv]
        result = subprocess.run([sys.executable, str(REPO / "examples" / argv[0]), *argv[1:]], cwd=sandbox.root,
                                env=dict(os.environ, WIRE_SIM_CONFIG=str(sandbox.root / "config")),
                                capture_output=True, text=True, timeout=300)
        note(f"{argv} -> {result.returncode}: {result.stderr[-800:]}")
        assert result.returncode in (0, 2) and "Traceback" not in result.stderr, result.stderr[-2000:]
        if result.returncode == 2:
            lines = result.stderr.splitlines()
            assert (len(lines) == 1 and lines[0].startswith(f"{argv[0]}: ")) or \
                (len(lines) == 2 and lines[0].startswith("usage: ") and ": error: " in lines[1]), result.stderr
        out = argv[argv.index("--out") + 1] if "--out" in argv else None
        sandbox.check(replaced={out} if out and result.returncode == 0 else (), wrote=result.returncode == 0)


# -- wire-sim run itself ----------------------------------------------------------------------------

@st.composite
def subprocess_runs(draw) -> list:
    """wire-sim run as a user types it: mostly generated (most invalid) arguments, some short valid
    runs (--duration 0.002). Nothing that makes a valid run long: no --duration 0 or long, no slow
    --real-time-factor, no --params real_time_factor."""
    if draw(st.integers(0, 3)) == 0:
        return ["run", "--duration", "0.002", *options(draw, {"--bag": st.sampled_from(["newbag", "bag", "folder"]),
                                                              "--trace": TARGETS, "--json": None, "--law": LAW_NAMES,
                                                              "--overwrite": None,
                                                              "--max-bag-size": st.sampled_from(["262144", "0", "5"]),
                                                              "--max-bag-duration": st.sampled_from(["1", "0", "-1"])},
                                                       at_most=3)]
    pool = {"--law": LAW_NAMES, "--reference": SHAPES, "--frequency": numbers_text(["0.5", "2400"]),
            "--amplitude": numbers_text(["0.5"]), "--switch": SCHEDULES, "--params": st.just("fuzzed.yaml"),
            "--real-time-factor": st.sampled_from(["-1", "nan", "1e7", "abc", "0", "1"]),
            "--domain-id": st.sampled_from(["300", "-1", "abc"]),
            "--timeout": st.sampled_from(["0", "-1", "nan", "0.5"]),
            "--trace": TARGETS, "--bag": TARGETS, "--rrd": TARGETS, "--rerun": None, "--rerun-connect": URLS,
            "--processes": None, "--json": None, "--max-bag-size": st.sampled_from(["1e8", "262143", "abc"]),
            "--max-bag-duration": st.sampled_from(["1", "0.5", "3601"])}
    duration_text = draw(st.one_of(st.just("0.002"), SHORT.filter(lambda text: text not in ("0", "-0") and not (
        _short_run(text) or text.strip() in ("0.05", "5e-2")))))
    return ["run", "--duration", duration_text, *options(draw, pool, at_most=4)]


@fuzz(8, phases=NO_SHRINKING)   # each example is a process of 1-3 s
@given(argv=subprocess_runs(), params=parameter_files(offline_only=True))
def test_wire_sim_run_in_a_subprocess_answers_with_status_0_or_one_line(sandboxes, run_env, argv, params):
    """The wire-sim executable, graph and all, from the sandbox: status 0 or 2 (no traceback), a refusal
    one line, nothing that existed changed, no temporary file left, no node left running."""
    env = {key: value for key, value in run_env.items() if key not in ("DISPLAY", "WAYLAND_DISPLAY")}
    with sandboxes(params) as sandbox:
        words = [sandbox.path(word) for word in argv]
        if "--timeout" not in words:
            words += ["--timeout", "60"]
        try:
            result = subprocess.run(["wire-sim", *words], env=env, cwd=sandbox.root, capture_output=True, text=True,
                                    timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail(f"wire-sim {words} did not end in 120 s")
        assert "Traceback" not in result.stderr, result.stderr[-3000:]
        # a refusal from the started graph (a node's) leaves the run's logs (no bag: [15])
        assert_answered(sandbox, words, (result.returncode, result.stdout, result.stderr, None),
                        refusal_writes=["log"])


# -- the holes this fuzzer found (issue 20), a test each: its explicit example is the smallest reproduction --

# [1] the metrics of a one-tick run (--duration 0.0002, the shortest the duration rule allows) crash: IndexError
# in wire_core.experiment.high_frequency_command_rms (trace.time[1]); wire_sim.simulate('pd',
# duration=0.0002).metrics, wire-sim compare/sweep --duration 0.0002; fixed in 3078def.
@fuzz(5)
@given(law=st.sampled_from(["pd", "hinf", "smc"]), run_duration=st.floats(0.0002, 0.00029))
@example(law="pd", run_duration=0.0002)
def test_a_one_tick_run_has_metrics(law, run_duration):
    """wire_sim.simulate of one tick: a Run whose metrics are numbers or n/a."""
    assert isinstance(ws.simulate(law, duration=run_duration).metrics, dict)


# [2] wire-sim sweep of runs too short for the metrics to be defined (--duration 0.0004..0.04) crashes drawing
# its figures after the runs: ValueError 'zero-size array to reduction operation maximum' in
# sweep.metrics_figure (Axes.bxp of no box) with --n 1, RuntimeError 'FT_Render_Glyph ... raster overflow' in
# map_figure's savefig with --n 3: wire-sim sweep --laws pd --n 1 --workers 1 --duration 0.002; fixed in
# 3078def.
@fuzz(3)
@given(run_duration=st.sampled_from(["0.0004", "0.002", "0.01", "0.03"]), n=st.sampled_from(["1", "2", "3"]))
@example(run_duration="0.002", n="3")
def test_a_sweep_of_short_runs_writes_its_report_or_refuses_in_one_line(sandboxes, run_duration, n):
    """wire-sim sweep of short runs: its files, or one line."""
    argv = ["sweep", "--laws", "pd", "--n", n, "--workers", "1", "--duration", run_duration, "--out", "new"]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


# [3] wire-sim identify FILE, FILE in the working directory, without --out: ValueError "PosixPath('.') has an
# empty name" (identify.run: the default --out beside the bag's folder '.'); cd BAG && wire-sim identify
# BAG_0.mcap, or wire-sim identify pd.yaml; fixed in 3078def.
@fuzz(4)
@given(bag=st.sampled_from(["pd.yaml", "binary.bin", "report.md", "cut.mcap"]))
@example(bag="cut.mcap")
def test_identify_of_a_file_in_the_working_directory_answers_in_one_line(sandboxes, bag):
    """wire-sim identify FILE (no --out): one line."""
    with sandboxes() as sandbox:
        assert_answered(sandbox, ["identify", bag], wire_sim(sandbox, ["identify", bag]))


# [4] a path holding a newline gives a refusal of two lines (paths are printed as they are): wire-sim bag info
# $'no\nbag' -> 'wire-sim: no\nbag: no such bag ...'; fixed in 3078def.
@fuzz(10)
@given(template=st.sampled_from([["bag", "info", "{}"], ["run", "--params", "{}"], ["replay", "{}"],
                                 ["design", "hinf_paper", "--out", "afile/{}"],
                                 ["compare", "--laws", "pd", "--duration", "0.002", "--out", "{}/"]]),
       name=st.text(min_size=1, max_size=6).filter(lambda text: "\x00" not in text).map(lambda text: text + "\n"))
@example(template=["bag", "info", "{}"], name="no\nbag")
def test_a_path_with_a_newline_is_refused_in_one_line(sandboxes, template, name):
    """A refusal naming a path with a newline in it: still one line."""
    argv = [word.replace("{}", name) for word in template]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


# [5] an output path whose name is longer than NAME_MAX (255 bytes) is not refused: OSError [Errno 36] File name
# too long, a traceback (outputs.Outputs.file: Path.is_dir/exists raise it): wire-sim design hinf_paper --out
# $(printf 'x%.0s' {1..300}).yaml; run --trace, compare --out; fixed in 3078def.
@fuzz(5)
@given(template=st.sampled_from([["design", "hinf_paper", "--out", "{}"], ["run", "--trace", "{}"],
                                 ["compare", "--laws", "pd", "--duration", "0.002", "--out", "{}"],
                                 ["sweep", "--laws", "pd", "--n", "1", "--workers", "1", "--duration", "0.05",
                                  "--out", "{}"]]),
       name=st.one_of(st.integers(256, 400).map(lambda n: "x" * n + ".md"),
                      st.integers(256, 300).map(lambda n: "d" * n + "/x.md")))
@example(template=["design", "hinf_paper", "--out", "{}"], name="x" * 300 + ".yaml")
def test_an_output_name_too_long_is_refused_in_one_line(sandboxes, template, name):
    """An output whose name the file system cannot hold: one line, before any work."""
    argv = [word.replace("{}", name) for word in template]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


RECURSIVE = st.sampled_from(["&a [*a]", "&a {x: *a}", "&a [1.0, [*a]]"])


# [6] a YAML file with a recursive anchor makes the readers recurse without end: RecursionError. A parameter
# file 'wire_plant: {ros__parameters: &a {x: *a}}' (parameter_files.flatten): wire-sim run --params, design hinf
# --plant, wire_sim.plant(FILE); a coefficient 'kp: &a [*a]' (validation.numeric_array's check):
# wire_sim.law(FILE), the controller's files; fixed in 3078def.
@fuzz(10)
@given(case=st.sampled_from([("parameters", "wire_plant", "x"), ("parameters", "/**", "faults"),
                             ("parameters", "dsp_bridge", "motor_sensor"), ("coefficients", "pd", "kp"),
                             ("coefficients", "pd", "kd")]), value=RECURSIVE)
@example(case=("parameters", "wire_plant", "x"), value="&a {x: *a}")
def test_a_recursive_anchor_is_refused_in_one_line(sandboxes, case, value):
    """A parameter or coefficient file with a recursive YAML anchor: one ConfigError naming the file."""
    from wire_bringup.parameter_files import read_parameter_file
    kind, section, key = case
    if kind == "parameters":
        text = f"{section}:\n  ros__parameters:\n    {key}: {value}\n"
    else:
        coefficients = {"kp": "1.0", "kd": "0.01", "derivative_time_constant": "0.003", key: value}
        text = f"law: {section}\nsample_period: 0.0002\ncoefficients:\n" + "".join(
            f"  {name}: {text}\n" for name, text in coefficients.items())
    with sandboxes(text.encode()) as sandbox:
        if kind == "parameters":
            api(sandbox, lambda: read_parameter_file(Path("fuzzed.yaml")))
        else:
            api(sandbox, lambda: ws.law("fuzzed.yaml"))


# [7] API paths of another type, or holding a NUL byte, are no ConfigError: HinfDesign.write(b'x.yaml') and
# write(5) TypeError (outputs.Outputs._claim: Path(path)); wire_sim.law('x\x00.yaml'), plant('x\x00.yaml')
# ValueError 'embedded null byte' (validation.read_text); fixed in 3078def.
@fuzz(10)
@given(call=st.sampled_from(["write", "law", "plant"]),
       path=st.sampled_from([b"new.yaml", 5, 1.5, ["new.yaml"], "new\x00.yaml", "pd\x00.yaml"]))
@example(call="write", path=b"new.yaml")
def test_an_api_path_of_another_type_is_a_config_error(sandboxes, design, call, path):
    """HinfDesign.write, wire_sim.law and plant with a path that is not one: one ConfigError."""
    calls = {"write": lambda: design.design.write(path), "law": lambda: ws.law(path), "plant": lambda: ws.plant(path)}
    with sandboxes() as sandbox:
        api(sandbox, calls[call])


# [8] wire_sim.sweep(vary={NAME: V}) with V not a (low, high) pair is no ConfigError: vary={'kj': 5} TypeError
# 'cannot unpack non-iterable int object', vary={'kj': (1, 2, 3)} ValueError 'too many values to unpack'
# (sweeps.sweep); fixed in 3078def.
@fuzz(10)
@given(bounds=st.one_of(NUMBERS, st.none(), st.tuples(NUMBERS, NUMBERS, NUMBERS), st.tuples(NUMBERS),
                        st.text(max_size=3)))
@example(bounds=5)
def test_a_sweep_variation_that_is_no_pair_is_a_config_error(sandboxes, bounds):
    """wire_sim.sweep with a mapping of a non-pair: one ConfigError before any run."""
    with sandboxes() as sandbox:
        api(sandbox, lambda: ws.sweep(["pd"], vary={"kj": bounds}, n=1, duration=0.05, workers=1))


# [9] an identification law's excitation has no upper bound: a coefficient file asks for any amount of memory
# (periods: 1e15 -> ValueError 'array is too big'; f0 and resolution 1e-12 Hz -> MemoryError 'Unable to allocate
# 2.13 PiB'); values in between allocate gigabytes (not tried here); fixed in 3078def.
@fuzz(4)
@given(change=st.sampled_from([("periods: 20", "periods: 1000000000000000"),
                               ("resolution: 2.0", "resolution: 1.0e-12"),
                               ("f0: 2.0", "f0: 1.0e-12")]))
@example(change=("periods: 20", "periods: 1000000000000000"))
def test_an_excitation_too_large_to_hold_is_refused_in_one_line(sandboxes, change):
    """wire_sim.law of an identify file with an astronomically long excitation: one ConfigError."""
    text = (REPO / "config/controllers/identify.yaml").read_text()
    text = text.replace(*change)
    if "resolution" in change[0]:
        text = text.replace("f0: 2.0", "f0: 1.0e-12")
    with sandboxes(text.encode()) as sandbox:
        api(sandbox, lambda: ws.law("fuzzed.yaml"))


# [10] HinfDesign.write(path, overwrite=X) replaces an existing file for any truthy X that is no bool ('no',
# 'false', 1, [0]): overwrite is not checked (outputs.Outputs: bool(overwrite)); fixed in 3078def.
@fuzz(6)
@given(overwrite=st.sampled_from(["no", "false", 1, [0], "0", 0.5]))
@example(overwrite="no")
def test_overwrite_that_is_no_bool_replaces_nothing(sandboxes, design, overwrite):
    """HinfDesign.write onto an existing file with an overwrite that is not True: refused, the file kept."""
    with sandboxes() as sandbox:
        api(sandbox, lambda: design.design.write("report.md", overwrite=overwrite))


# [11] (API contract) wire_sim.read_bag refuses with wire_recorder_node.errors.BagError (a RuntimeError, not
# exported by wire_sim), not wire_sim.ConfigError: ws.read_bag('binary.bin'); fixed in 3078def.
@fuzz(5)
@given(path=st.sampled_from(["binary.bin", "folder", "fakebag", "cut.mcap", "missing"]))
@example(path="binary.bin")
def test_read_bag_refuses_with_a_config_error(sandboxes, path):
    """wire_sim.read_bag of what is no bag: a ConfigError, as every other API function refuses."""
    with sandboxes() as sandbox:
        api(sandbox, lambda: ws.read_bag(path))


# [12] ROS_DOMAIN_ID holding a digit int() does not read ('\u00b2', '\u2460') crashes: ValueError 'invalid
# literal for int()' (domains._explicit: str.isdigit, then int): ROS_DOMAIN_ID=\u00b2 wire-sim run; fixed in
# 3078def.
@fuzz(5)
@given(command=st.sampled_from([["run"], ["switch", "hinf"], ["replay", "bag"]]),
       domain=st.sampled_from(["\u00b2", "\u00b3", "\u2460", "1\u00b9", "\u2075"]))
@example(command=["run"], domain="\u00b2")
def test_a_ros_domain_id_that_is_no_number_is_refused_in_one_line(sandboxes, command, domain):
    """ROS_DOMAIN_ID that is not a whole number: one line."""
    with sandboxes() as sandbox:
        assert_answered(sandbox, command, wire_sim(sandbox, command, {"ROS_DOMAIN_ID": domain}))


# [13] wire-sim run --rrd FILE refused on its domain (--domain-id 300, a bad ROS_DOMAIN_ID) left the .rrd
# stream's temporary file .FILE.partial-PID (the domain was claimed after the stream opened, outside the try that
# discards): wire-sim run --duration 0.002 --rrd x.rrd --domain-id 300; fixed in 6eded04.
@fuzz(5)
@given(rrd=st.sampled_from(["x.rrd", "new.rrd", "out/new.rrd"]),
       refusal=st.sampled_from([(["--domain-id", "300"], None), (["--domain-id", "-1"], None), ([], "seven"),
                                ([], "300")]))
@example(rrd="x.rrd", refusal=(["--domain-id", "300"], None))
def test_a_run_refused_on_its_domain_leaves_no_temporary_rrd(sandboxes, rrd, refusal):
    """wire-sim run --rrd refused on its domain: one line, no temporary file."""
    argv = ["run", "--duration", "0.002", "--rrd", rrd, *refusal[0]]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv, {"ROS_DOMAIN_ID": refusal[1]}))


# [14] wire-sim param/switch VALUE with a character YAML does not allow gives a refusal of two lines
# (cli.yaml_value prints PyYAML's ReaderError, which has no 'problem', whole): wire-sim param wire_plant
# backlash $'\x1f'; fixed in 3078def.
@fuzz(5)
@given(value=st.sampled_from(["\x1f", "\x7f", "\x01pd", "\ufffe", "a\x08"]),
       command=st.sampled_from(["param", "switch"]))
@example(value="\x1f", command="param")
def test_a_value_yaml_cannot_read_is_refused_in_one_line(sandboxes, value, command):
    """wire-sim param/switch with a value holding a control character: one line."""
    argv = ["param", "wire_plant", "backlash", value] if command == "param" else ["switch", value]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv, {"ROS_DOMAIN_ID": None}))


# [15] a run the controller refuses at start-up (a law with no coefficient file, a bad one) exits 2 in one line
# but leaves its --bag, a bag of 0 messages, so that the corrected command is refused ('--bag: B exists
# already'): wire-sim run --duration 0.002 --bag B --law fuzzy; fixed in 3078def.
@fuzz(1)
@given(law=st.sampled_from(["fuzzy", "nolaw"]))
@example(law="fuzzy")
def test_a_run_refused_by_the_controller_leaves_no_bag(sandboxes, run_env, law):
    """wire-sim run --bag --law LAW the controller refuses: exit 2, one line, no bag."""
    with sandboxes() as sandbox:
        result = subprocess.run(["wire-sim", "run", "--duration", "0.002", "--bag", "newbag", "--law", law],
                                env=run_env, cwd=sandbox.root, capture_output=True, text=True, timeout=120)
        assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
        assert not (sandbox.root / "newbag").exists(), "the refused run left its bag"


# [16] wire-sim run --rerun-connect with an unclosed IPv6 bracket crashes: ValueError 'Invalid IPv6 URL'
# (dashboard.viewer_problem: urlsplit outside its try): wire-sim run --rerun-connect 'rerun+http://[::1/proxy';
# fixed in 3078def.
@fuzz(4)
@given(url=st.sampled_from(["rerun+http://[::1/proxy", "rerun+http://[", "rerun+https://[::1:9876/proxy",
                            "rerun://[fe80::1/proxy"]))
@example(url="rerun+http://[::1/proxy")
def test_a_malformed_viewer_url_is_refused_in_one_line(sandboxes, url):
    """wire-sim run --rerun-connect URL: one line."""
    argv = ["run", "--duration", "0.002", "--rerun-connect", url]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


# [17] a sample period above about 3.6e304 s overflows the tick count: OverflowError 'cannot convert float
# infinity to integer' (validation.whole_multiple: round(period / tick)), not a ConfigError:
# validation.sample_period('x', 1e305); a coefficient file 'sample_period: 1e305' (wire_sim.law, wire-sim
# compare --laws, the controller's files); fixed in 3078def.
@fuzz(5)
@given(where=st.sampled_from(["rule", "file"]), period=st.floats(3.6e304, 1.79e308))
@example(where="rule", period=1e305)
def test_a_sample_period_too_large_to_count_is_refused_in_one_line(sandboxes, where, period):
    """sample_period of an astronomically long period: one ConfigError."""
    text = (REPO / "config/controllers/pd.yaml").read_text().replace("sample_period: 0.0002",
                                                                     f"sample_period: {period!r}")
    with sandboxes(text.encode()) as sandbox:
        api(sandbox, (lambda: sample_period("x", period)) if where == "rule" else (lambda: ws.law("fuzzed.yaml")))


# [18] a YAML tag of a scalar type on a value it cannot convert is no ConfigError: '!!float abc' and '!!int 1.5'
# ValueError, '!!timestamp abc' AttributeError, '!!bool maybe' KeyError (validation.read_yaml catches
# yaml.YAMLError only; PyYAML's constructors raise these): a parameter file 'motor_mass: !!float heavy' -> wire-
# sim run --params, wire_sim.plant(FILE); a coefficient file the same; fixed in 3078def.
@fuzz(8)
@given(kind=st.sampled_from(["parameters", "coefficients"]),
       value=st.sampled_from(["!!float heavy", "!!int 1.5", "!!timestamp abc", "!!bool maybe", "!!float 2e-4x"]))
@example(kind="parameters", value="!!float heavy")
def test_a_scalar_tag_that_does_not_fit_is_refused_in_one_line(sandboxes, kind, value):
    """A parameter or coefficient file with '!!float heavy': one ConfigError naming the file."""
    from wire_bringup.parameter_files import read_parameter_file
    if kind == "parameters":
        text = f"wire_plant:\n  ros__parameters:\n    motor_mass: {value}\n"
    else:
        text = (REPO / "config/controllers/pd.yaml").read_text().replace("kp: 6.0", f"kp: {value}")
    with sandboxes(text.encode()) as sandbox:
        api(sandbox, (lambda: read_parameter_file(Path("fuzzed.yaml"))) if kind == "parameters"
            else (lambda: ws.law("fuzzed.yaml")))


# [19] wire-sim bag info and replay of a file that begins with the MCAP magic but is shorter than MCAP's footer
# crash: OSError [Errno 22] Invalid argument (mcap's get_summary seeks before the start; bagfile.bag_info does
# not catch OSError): printf '\x89MCAP0\r\n' > x.mcap; wire-sim bag info x.mcap (rrd and read_bag refuse it in
# one line); fixed in 3078def.
@fuzz(5)
@given(command=st.sampled_from([["bag", "info"], ["replay"], ["bag", "info", "--json"]]),
       tail=st.binary(max_size=20))
@example(command=["bag", "info"], tail=b"")
def test_a_file_cut_inside_the_mcap_header_is_refused_in_one_line(sandboxes, command, tail):
    """wire-sim bag info / replay of a file that is the MCAP magic and a few bytes: one line."""
    with sandboxes(b"\x89MCAP0\r\n" + tail) as sandbox:
        argv = [*command[:2], "fuzzed.yaml", *command[2:]]
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


# -- holes found in the fixes of 3078def, fixed since: [20] compare's figure of a one-tick run (TypeError on
# its n/a overshoot), [21] a bag name longer than NAME_MAX (OSError in bagfile.bag_file), [22] an API refusal
# naming a newline (a message of two lines; ConfigError's message is one line since) --

@fuzz(3, phases=NO_SHRINKING, report_multiple_bugs=False)
@given(law=st.sampled_from(["pd", "hinf", "smc"]), shape=st.sampled_from(["square", "sine", "step"]))
@example(law="pd", shape="square")
def test_compare_of_a_one_tick_run_writes_its_report(sandboxes, law, shape):
    """wire-sim compare --duration 0.0002: the report and its figure (metrics n/a)."""
    argv = ["compare", "--laws", law, "--reference", shape, "--duration", "0.0002", "--out", "new.md"]
    with sandboxes() as sandbox:
        assert_answered(sandbox, argv, wire_sim(sandbox, argv))


@fuzz(5, phases=NO_SHRINKING, report_multiple_bugs=False)
@given(command=st.sampled_from([["bag", "info"], ["replay"], ["rrd"], ["identify"], ["read_bag"]]),
       name=st.sampled_from(LONG))
@example(command=["bag", "info"], name="x" * 300)
def test_a_bag_name_too_long_is_refused_in_one_line(sandboxes, command, name):
    """A bag command or read_bag of a name the file system cannot hold: one line."""
    with sandboxes() as sandbox:
        if command == ["read_bag"]:
            api(sandbox, lambda: ws.read_bag(name))
        else:
            assert_answered(sandbox, [*command, name], wire_sim(sandbox, [*command, name]))


@fuzz(5, phases=NO_SHRINKING, report_multiple_bugs=False)
@given(call=st.sampled_from(["plant", "law", "read_bag", "law_dir"]), name=st.sampled_from(["no\nsuch.yaml", "a\n"]))
@example(call="plant", name="no\nsuch.yaml")
def test_an_api_refusal_naming_a_newline_is_one_line(sandboxes, call, name):
    """wire_sim.plant, law, read_bag of a missing name holding a newline: a ConfigError of one line."""
    calls = {"plant": lambda: ws.plant(name), "law": lambda: ws.law(name), "read_bag": lambda: ws.read_bag(name),
             "law_dir": lambda: ws.law("pd", name)}
    with sandboxes() as sandbox:
        api(sandbox, calls[call])


@fuzz(5)
@given(noise=st.floats(0.0, 8.0), offset=st.floats(-50.0, 50.0), gain=st.floats(-0.05, 0.05),
       outliers=st.sampled_from([0.0, 1e-4, 1e-3, 1e-2]), drift=st.sampled_from([0.0, 1.0, 4.0]),
       seconds=st.sampled_from([1.5, 3.0, 5.5]), seed_=st.integers(0, 2 ** 32 - 1),
       span=st.sampled_from([1.0, 0.5, 0.25]))
def test_identify_on_imperfect_short_recordings_gives_a_model_or_one_line(noise, offset, gain, outliers, drift, seconds,
                                                                          seed_, span):
    """Issue 31: random sensor noise, offsets, gains, wild codes and low-frequency noise (noise, offset and
    drift in sensor steps) on short records of the identify law on its sweep, the output sensor's ADC
    spanning ``span`` of its range (below 1 it clips the +-10 rad sweep): identify from the readings
    gives a finite model or one ConfigError line, never another exception."""
    import dataclasses
    from wire_core.controller import Controller
    from wire_core.dsp import Dsp, DspConfig
    from wire_core.excitation import Triangle
    from wire_core.identification import Recording, identify
    from wire_core.laws import load_law_file
    from wire_core.plant import PlantParameters, WirePlant
    from wire_core.reference import Reference
    from wire_core.simulation import simulate
    config = DspConfig(noise_seed=seed_)
    channels = [dataclasses.replace(channel, noise=noise * channel.resolution, offset=offset * channel.resolution,
                                    gain_error=gain, outlier_rate=outliers, drift=drift * channel.resolution)
                for channel in (config.motor_sensor, config.load_sensor)]
    channels[1] = dataclasses.replace(channels[1], full_scale=span * channels[1].full_scale)
    dsp = config.replace(motor_sensor=channels[0], load_sensor=channels[1])
    law = load_law_file(REPO / "config/controllers/identify.yaml")
    sweep = Reference("triangle", 0.2, 10.0, 0.0)
    trace = simulate(WirePlant(PlantParameters.identified(), tick=2e-4), Dsp(dsp, 2e-4),
                     Controller({"identify": law}, sweep), round(seconds / 2e-4))
    record = Recording.from_trace(trace, law.excitation, dsp, readings=True)
    note(f"dsp {dsp}")
    try:
        result = identify(record, law.signal, None, None, sweep=Triangle(10.0, 8.0, 0.0, 2))
    except ConfigError as error:
        assert str(error).startswith("identification: ") and "\n" not in str(error), error
    else:
        assert all(np.isfinite(getattr(result.plant, name)) for name in ("motor_mass", "load_mass", "wire_stiffness"))
