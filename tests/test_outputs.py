"""The one output policy (wire_core.outputs), in itself and in every command that writes: an existing
target refused before any work (or replaced with --overwrite, atomically), a folder where a file is
meant and the reverse refused, an unwritable place refused, nothing half-written."""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

from wire_bringup.cli import main
from wire_core.codegen.dsp_target import BEGIN, END
from wire_core.outputs import Outputs
from wire_core.validation import ConfigError

from conftest import REPO


def snapshot(folder: Path) -> dict:
    """{relative path: bytes (None for a folder)} of everything under ``folder``."""
    return {path.relative_to(folder).as_posix(): None if path.is_dir() else path.read_bytes()
            for path in sorted(folder.rglob("*"))}


def test_an_existing_file_is_refused_and_replaced_only_when_asked(tmp_path):
    target = tmp_path / "report.md"
    target.write_text("old")
    with pytest.raises(ConfigError, match=rf"^--out: {target} exists already; name another, or give --overwrite "
                                          "to replace it$"):
        Outputs().file("--out", target)
    with Outputs(overwrite=True) as outputs:
        outputs.write(outputs.file("--out", target), "new")
    assert target.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_kinds_and_places_are_checked_before_any_work(tmp_path):
    folder, file = tmp_path / "folder", tmp_path / "file"
    folder.mkdir()
    file.write_text("x")
    for claim, path, message in ((Outputs(True).file, folder, f"{folder} is a folder; name a file"),
                                 (Outputs(True).folder, file, f"{file} is a file; name a folder"),
                                 (Outputs(True).file, file / "inside.csv", f"{file / 'inside.csv'}: {file} is a file, "
                                                                            "not a folder"),
                                 (Outputs().recording, folder, f"{folder} exists already; name a new bag")):
        with pytest.raises(ConfigError, match=f"^--x: {message}"):
            claim("--x", path)
    (folder / "held").write_text("y")
    with pytest.raises(ConfigError, match="holds files; name another, or give --overwrite to write into it"):
        Outputs().folder("--x", folder)
    Outputs(overwrite=True).folder("--x", folder)
    outputs = Outputs()
    outputs.file("--trace", tmp_path / "same.csv")
    with pytest.raises(ConfigError, match=rf"^--rrd: {tmp_path / 'same.csv'} is also the output of --trace$"):
        outputs.file("--rrd", tmp_path / "same.csv")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_folder_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    with pytest.raises(ConfigError, match="permission denied"):
        Outputs().file("--out", locked / "a.md")


def test_missing_parents_are_made_and_a_failed_command_leaves_nothing(tmp_path):
    target = tmp_path / "a" / "b" / "c.md"
    with pytest.raises(RuntimeError), Outputs() as outputs:
        outputs.write(outputs.file("--out", target), "half")
        raise RuntimeError("the command failed after its first file")
    assert not target.exists() and not [p for p in tmp_path.rglob("*") if p.is_file()]
    with Outputs() as outputs:
        outputs.write(outputs.file("--out", target), "whole")
    assert target.read_text() == "whole"


def test_a_target_that_appears_meanwhile_is_not_replaced(tmp_path):
    target = tmp_path / "late.md"
    outputs = Outputs()
    outputs.file("--out", target)
    outputs.write(target, "ours")
    target.write_text("theirs")          # another process wrote it after the claim
    with pytest.raises(ConfigError, match="appeared while the command ran; nothing was replaced"):
        outputs.commit()
    assert target.read_text() == "theirs" and sorted(p.name for p in tmp_path.iterdir()) == ["late.md"]


def test_an_interrupted_write_leaves_the_old_file(tmp_path):
    """SIGKILL while a command writes its file: the old file is whole, only a hidden temporary may be
    left beside it (a child writes 200 MB through the policy and is killed in the middle)."""
    target = tmp_path / "big.md"
    target.write_text("old")
    script = ("import sys; from wire_core.outputs import Outputs\n"
              "o = Outputs(True); o.file('--out', sys.argv[1])\n"
              "path = o.temporary(sys.argv[1]); print('writing', flush=True)\n"
              "with open(path, 'w') as h:\n"
              "    for _ in range(200): h.write('x' * 2**20); h.flush()\n"
              "o.commit()\n")
    child = subprocess.Popen([sys.executable, "-c", script, str(target)], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline() == "writing\n"
    time.sleep(0.05)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert target.read_text() == "old"


OFFLINE = [  # (command, its output options and the files they name, relative to the sandbox)
    (["compare", "--laws", "pd", "--reference", "square", "--duration", "0.01", "--out", "r.md"], ["r.md", "r.png"]),
    (["faults", "--laws", "pd", "--duration", "0.01", "--out", "f.md"], ["f.md", "f.png"]),
    (["dsp", "--laws", "pd", "--duration", "0.01", "--out", "c.md"], ["c.md", "c.png"]),
    (["design", "hinf", "--out", "h.yaml"], ["h.yaml", "h-sensitivity.png", "h-controller.png"]),
    (["design", "hinf_paper", "--out", "p.yaml"], ["p.yaml"]),
    (["sweep", "--laws", "pd", "--n", "1", "--duration", "0.01", "--workers", "1", "--out", "sw"],
     ["sw/sweep.json", "sw/sweep.md", "sw/sweep-map.png", "sw/sweep-metrics.png"]),
]


@pytest.mark.parametrize("words, written", OFFLINE, ids=lambda value: value[0] if isinstance(value[0], str) else "")
def test_every_offline_command_refuses_an_existing_target_and_replaces_it_with_overwrite(
        words, written, tmp_path, monkeypatch, capsys):
    """Each output exists: refused in one line before any work, every file as it was; with
    --overwrite every one is replaced and no temporary file is left; a folder in a file's place is
    refused even then."""
    monkeypatch.chdir(tmp_path)
    for name in written:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(f"earlier {name}\n{BEGIN}\nearlier tables\n{END}\n")   # dsp edits only those
    before = snapshot(tmp_path)
    assert main(words) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "exists already" in error and "--overwrite" in error, error
    assert snapshot(tmp_path) == before
    assert main([*words, "--overwrite"]) == 0, capsys.readouterr().err
    after = snapshot(tmp_path)
    assert sorted(after) == sorted(before) and all(after[name] != before[name] for name in written)
    shutil.rmtree(tmp_path / Path(written[0]).parts[0]) if "/" in written[0] else (tmp_path / written[0]).unlink()
    (tmp_path / written[0]).mkdir(parents=True)
    assert main([*words, "--overwrite"]) == 2
    assert "is a folder; name a file" in capsys.readouterr().err


def test_tune_refuses_its_existing_target_before_tuning(tmp_path, monkeypatch, capsys):
    from wire_core import tuning

    def no_tuning(*_args, **_kwargs):
        raise AssertionError("tuned before the target was claimed")
    monkeypatch.setattr(tuning, "tune", no_tuning)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "smc.yaml").write_text("mine")
    assert main(["tune", "smc", "--out", "smc.yaml"]) == 2
    assert "smc.yaml exists already" in capsys.readouterr().err
    assert (tmp_path / "smc.yaml").read_text() == "mine"


def test_the_default_targets_are_the_projects_files_and_refused_too(tmp_path, monkeypatch, capsys):
    """Without --out the commands write the project's own files (docs/results.md,
    config/controllers/hinf.yaml, ...): they exist, so a plain run is refused and changes nothing."""
    config = tmp_path / "config"
    shutil.copytree(REPO / "config", config)
    (tmp_path / "docs").mkdir()
    for name in ("results.md", "faults.md", "hinf-sensitivity.png"):
        (tmp_path / "docs" / name).write_text("committed")
    monkeypatch.setenv("WIRE_SIM_CONFIG", str(config))
    before = snapshot(tmp_path)
    for words in (["compare"], ["faults"], ["design", "hinf"], ["design", "hinf_paper"], ["tune", "observer"]):
        assert main(words) == 2, words
        assert "exists already" in capsys.readouterr().err
    assert snapshot(tmp_path) == before


def wire_sim(env, *args, cwd=None):
    return subprocess.run(["wire-sim", *map(str, args)], env=env, capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def test_a_run_refuses_its_existing_or_misplaced_targets_before_it_starts(tmp_path, ros_env):
    """--trace, --rrd (files) and --log-dir (a folder) that exist, or are of the other kind, are
    refused in one line before the graph starts; with --overwrite the files are replaced by the
    run's, whole, and the log folder takes the run's files beside the ones it held."""
    trace, rrd, logs = tmp_path / "trace.csv", tmp_path / "run.rrd", tmp_path / "logs"
    trace.write_text("earlier")
    rrd.write_text("earlier")
    logs.mkdir()
    (logs / "other.log").write_text("another run's")
    folder, file = tmp_path / "folder", tmp_path / "file"
    folder.mkdir()
    file.write_text("a file")
    before = snapshot(tmp_path)
    for option, target, reason in (("--trace", trace, "exists already"), ("--rrd", rrd, "exists already"),
                                   ("--log-dir", logs, "exists already and holds files"),
                                   ("--trace", folder, "is a folder; name a file"),
                                   ("--rrd", folder, "is a folder; name a file"),
                                   ("--log-dir", file, "is a file; name a folder")):
        result = wire_sim(ros_env, "run", "--duration", "0.05", option, target)
        assert result.returncode == 2 and result.stderr == f"wire-sim: {option}: {target} {reason}" + (
            "; name another, or give --overwrite to replace it\n" if reason == "exists already" else
            "; name another, or give --overwrite to write into it\n" if "holds" in reason else "\n"), result.stderr
    assert snapshot(tmp_path) == before
    result = wire_sim(ros_env, "run", "--duration", "0.05", "--trace", trace, "--rrd", rrd, "--log-dir", logs,
                      "--overwrite")
    assert result.returncode == 0, result.stderr
    assert len(trace.read_text().splitlines()) == 1 + 250 and rrd.read_bytes()[:4] == b"RRF2"
    assert (logs / "other.log").read_text() == "another run's" and (logs / "graph_parameters.yaml").is_file()
    assert not [path for path in tmp_path.rglob(".*partial*")]


def test_the_bag_tools_refuse_their_existing_targets(tmp_path, ros_env):
    """rrd -o and replay --law --out: an existing target refused in one line, as it was; replaced
    with --overwrite; a folder in its place refused."""
    bag = tmp_path / "bag"
    assert wire_sim(ros_env, "run", "--duration", "0.1", "--bag", bag).returncode == 0
    out = tmp_path / "out.png"   # a name both take: rrd any, replay --law a figure's
    for words in (["rrd", bag, "-o", out], ["replay", bag, "--law", "smc", "--out", out]):
        out.write_text("earlier")
        refused = wire_sim(ros_env, *words)
        assert refused.returncode == 2 and refused.stderr.count("\n") == 1 and "exists already" in refused.stderr
        assert out.read_text() == "earlier"
        assert wire_sim(ros_env, *words, "--overwrite").returncode == 0
        assert out.read_bytes() != b"earlier"
        out.unlink()
        out.mkdir()
        folder = wire_sim(ros_env, *words, "--overwrite")
        assert folder.returncode == 2 and folder.stderr == f"wire-sim: --out: {out} is a folder; name a file\n"
        out.rmdir()
