"""An input is never an output (issue 29), and a target's place is tried before the work.

Each command is run with --overwrite where the issue's tour gave it (wire-sim's main in this
process; the interrupted ones as a user runs them): a target
that is one of the command's inputs (also through a link), a file inside a bag (its own input,
another bag, the bag the run is about to record), an MCAP file, and a user's markdown file without
generated tables are refused in one line with status 2, every file as it was and nothing left
behind. Places that cannot be written (/proc, as root too) are refused at claim time, in a second,
not after the work. References: the folder's bytes before and after, the clock.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import time

import pytest

from wire_bringup.cli import main
from wire_core.outputs import Outputs
from wire_core.validation import ConfigError

from conftest import REPO, claim_domain, ros_environment


def snapshot(folder: Path) -> dict:
    """{relative path: bytes, None for a folder, the target for a link} of everything under ``folder``."""
    return {path.relative_to(folder).as_posix(): (os.readlink(path) if path.is_symlink() else
                                                  None if path.is_dir() else path.read_bytes())
            for path in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    """A folder with a recorded bag G, a second bag OTHER (G's files under OTHER's names), a plant
    file and a link to it, design weights, a user's notes, and the environment of a domain of its
    own."""
    folder = tmp_path_factory.mktemp("inputs")
    claim = claim_domain()
    env = ros_environment(claim)
    recorded = subprocess.run(["wire-sim", "run", "--duration", "0.05", "--bag", "G", "--log-dir", "runlog"],
                              cwd=folder, env=env, capture_output=True, text=True, timeout=120)
    assert recorded.returncode == 0, recorded.stderr
    shutil.rmtree(folder / "runlog")
    (folder / "OTHER").mkdir()
    shutil.copy(folder / "G/G_0.mcap", folder / "OTHER/OTHER_0.mcap")
    (folder / "OTHER/metadata.yaml").write_text((folder / "G/metadata.yaml").read_text().replace("G_0.mcap",
                                                                                                 "OTHER_0.mcap"))
    (folder / "P.yaml").write_text("wire_plant:\n  ros__parameters:\n    coulomb_friction: 5.0\n")
    (folder / "L.yaml").symlink_to("P.yaml")
    shutil.copy(REPO / "config/design/hinf.yaml", folder / "W.yaml")
    (folder / "notes.md").write_text("# My notes\n\nNot generated.\n")
    yield folder, env
    claim.release()


def wire_sim(sandbox, *words, timeout=60):
    folder, env = sandbox
    return subprocess.run(["wire-sim", *words], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=timeout)


REFUSED = [  # (command, what the one line says)
    ("rrd G -o G/G_0.mcap --overwrite", "--out: G/G_0.mcap is inside G, an input of this command"),
    ("identify G --triangle G --out G/metadata.yaml --overwrite", "--out: G/metadata.yaml is inside G, an input"),
    ("replay G --law pd --out G/G_0.mcap --overwrite", "--out: G/G_0.mcap is inside G, an input"),
    ("run --trace OTHER/OTHER_0.mcap --overwrite", "--trace: OTHER/OTHER_0.mcap is inside the bag"),
    ("rrd G -o OTHER/OTHER_0.mcap --overwrite", "--out: OTHER/OTHER_0.mcap is inside the bag"),
    ("rrd G -o OTHER/new.rrd", "--out: OTHER/new.rrd is inside the bag"),
    ("rrd OTHER -o G/G_0.mcap --overwrite", "--out: G/G_0.mcap is inside the bag"),
    ("run --trace G/G_0.mcap --overwrite --duration 0.01", "--trace: G/G_0.mcap is inside the bag"),
    ("design hinf --plant P.yaml --out P.yaml --overwrite", "--out: P.yaml is an input of this command"),
    ("design hinf --plant P.yaml --out L.yaml --overwrite", "--out: L.yaml is an input of this command"),
    ("design hinf --plant L.yaml --figures . --out P.yaml --overwrite", "--out: P.yaml is an input"),
    ("design hinf --weights W.yaml --out W.yaml --overwrite", "--out: W.yaml is an input of this command"),
    ("run --params P.yaml --trace P.yaml --overwrite", "--trace: P.yaml is an input of this command"),
    ("dsp --out notes.md --overwrite --duration 0.01", "--out: notes.md holds no generated tables"),
    ("run --bag X --rrd X/X.rrd", "--rrd: X/X.rrd would be inside the bag of --bag"),
    ("run --bag X --log-dir X/logs", "--log-dir: X/logs would be inside the bag of --bag"),
    ("run --bag X.mcap --trace X/metadata.yaml", "--trace: X/metadata.yaml would be inside the bag of --bag"),
    ("run --bag OTHER", "--bag: OTHER exists already; name a new bag"),
    ("run --bag empty", "--bag: empty exists already; name a new bag"),
    ("run --trace /proc/x/t.csv --duration 8", "--trace: /proc/x/t.csv: cannot write there"),
    ("run --bag /proc/b", "--bag: /proc/b: cannot write there"),
    ("run --log-dir /proc/logs", "--log-dir: /proc/logs: cannot write there"),
    ("identify G --out /proc/x/p.yaml", "--out: /proc/x/p.yaml: cannot write there"),
    ("design hinf --out /proc/x/h.yaml", "--out: /proc/x/h.yaml: cannot write there"),
    ("design hinf --out h.yaml --rrd /proc/x.rrd", "--rrd: /proc/x.rrd: cannot write there"),
    ("replay G --law pd --out /proc/x.png", "--out: /proc/x.png: cannot write there"),
    ("compare --laws pd --duration 0.01 --out /proc/x.md", "--out: /proc/x.md: cannot write there"),
    ("sweep --laws pd --n 1 --duration 0.01 --out /proc/s", "--out: /proc/s: cannot write there"),
    ("export pd --out /proc/c", "--out: /proc/c: cannot write there"),
]


@pytest.mark.parametrize("words, message", REFUSED, ids=[words for words, _ in REFUSED])
def test_an_output_that_is_an_input_or_inside_a_bag_or_unwritable_is_refused_before_the_work(
        sandbox, words, message, monkeypatch, capsys):
    """wire-sim's main in this process, from the sandbox (a refusal comes before any node or pool)."""
    folder, env = sandbox
    (folder / "empty").mkdir(exist_ok=True)
    monkeypatch.chdir(folder)
    monkeypatch.setenv("ROS_DOMAIN_ID", env["ROS_DOMAIN_ID"])
    before = snapshot(folder)
    started = time.monotonic()
    code = main(words.split())
    out, err = capsys.readouterr()
    assert code == 2, out + err
    assert err.count("\n") == 1 and err.startswith(f"wire-sim: {message}"), err
    assert time.monotonic() - started < 5.0   # refused at claim time, not after an 8 s run
    assert snapshot(folder) == before


def test_default_outputs_of_a_bag_are_beside_it_never_inside(sandbox):
    folder, _ = sandbox
    bag = snapshot(folder / "G")
    rrd = wire_sim(sandbox, "rrd", "G")
    assert rrd.returncode == 0, rrd.stderr
    assert (folder / "G.rrd").is_file() and snapshot(folder / "G") == bag
    (folder / "G.rrd").unlink()


@pytest.mark.parametrize("words, made", [
    ("design hinf --out new/deeper/h.yaml", "new"),
    ("identify G --out made/here/p.yaml", "made"),           # fails after reading: no identify experiment
    ("rrd G -o gone/x/G.rrd", "gone"),
])
def test_a_failed_or_interrupted_command_leaves_no_folder_it_made(sandbox, words, made):
    """SIGINT 0.3 s after the start (the work under way), or the command's own failure after its
    claims: the parent folders the claim made are gone, nothing else changed."""
    folder, env = sandbox
    before = snapshot(folder)
    child = subprocess.Popen(["wire-sim", *words.split()], cwd=folder, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 10.0
    while not (folder / made).exists() and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(0.3)
    if child.poll() is None:
        child.send_signal(signal.SIGINT)
    _, stderr = child.communicate(timeout=60)
    if child.returncode == 0:   # done within 0.3 s: its output stays (and is removed here)
        shutil.rmtree(folder / made)
    else:
        assert child.returncode in (2, 130) and stderr.count("\n") == 1, stderr
    assert snapshot(folder) == before


def test_outputs_refuse_inputs_links_bags_and_mcap_files(tmp_path):
    """The policy itself: an input by its real path, a file inside a folder rosbag2 would take for a
    bag (metadata.yaml, or FOLDER_N.mcap of a recording not yet closed), a lone MCAP file, a target
    inside the recording claimed; with overwrite too. A folder of other .mcap files is no bag."""
    source = tmp_path / "in.yaml"
    source.write_text("x: 1\n")
    (tmp_path / "link.yaml").symlink_to(source)
    open_bag = tmp_path / "rec"
    open_bag.mkdir()
    (open_bag / "rec_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    lone = tmp_path / "lone.mcap"
    lone.write_bytes(b"\x89MCAP0\r\nrest")
    cases = [(tmp_path / "link.yaml", "is an input of this command"),
             (open_bag / "rec.rrd", "is inside the bag"),
             (lone, r"is an MCAP file \(a recording\): it is never replaced")]
    for target, message in cases:
        with pytest.raises(ConfigError, match=message):
            Outputs(overwrite=True, inputs=[source]).file("--out", target)
    claims = Outputs(overwrite=True)
    claims.recording("--bag", tmp_path / "new")
    with pytest.raises(ConfigError, match="would be inside the bag of --bag"):
        claims.file("--trace", tmp_path / "new" / "t.csv")
    claims = Outputs(overwrite=True)   # the other order: the recording around a file claimed first
    claims.file("--trace", tmp_path / "later" / "t.csv")
    with pytest.raises(ConfigError, match=f"would hold {tmp_path / 'later' / 't.csv'}, the output of --trace"):
        claims.recording("--bag", tmp_path / "later")
    claims.discard()
    loose = tmp_path / "loose"
    loose.mkdir()
    (loose / "some.mcap").write_bytes(b"\x89MCAP0\r\n")
    with Outputs() as outputs:
        outputs.write(outputs.file("--out", loose / "notes.md"), "kept")
    assert (loose / "notes.md").read_text() == "kept"
    assert not [path for path in tmp_path.rglob(".*partial*")]
