"""Processor in the loop (wire_core.codegen.target, emulator, cycles, pil, firmware): the float C
built for a Cortex-M4F part by the cross compiler, run on the emulated core as the law, offline and
in the graph, its firmware's interrupt, its bad inputs.

References: the same C compiled for this machine by gcc and run through ctypes (software in the
loop, float: an independent compiler and processor), its bytes on every lockstep topic; the
Cortex-M4 cycle model's table, applied by hand to a block; the part's memory sizes.
"""

import importlib.util
import json
import subprocess

import numpy as np
import pytest
import yaml

from wire_core.codegen import cycles, generate, target
from wire_core.codegen.dsp_target import replay, sampled
from wire_core.codegen.emulator import Core, TargetFault
from wire_core.codegen.firmware import interrupt_steps
from wire_core.codegen.pil import TargetLaw
from wire_core.codegen.sil import GeneratedLaw
from wire_core.controller import Controller
from wire_core.experiment import offline_run
from wire_core.laws import Measurement, load_law_file
from wire_core.reference import Reference
from wire_core.validation import REALIZATIONS, ConfigError

from conftest import REPO
from test_sil_graph import EVERY_LAW, lockstep_messages, run

SHIPPED = sorted(path.stem for path in (REPO / "config/controllers").glob("*.yaml"))


def law(name):
    return load_law_file(REPO / "config/controllers" / f"{name}.yaml")


@pytest.mark.parametrize("name", SHIPPED)
def test_the_target_gives_float_sil_commands_to_the_bit_and_takes_over_bumplessly(name):
    """Every shipped law, every realization: the samples of its square-wave run through the step on
    the emulated core and through the same C compiled by gcc, then a reset (a takeover from the
    command 0.3) and more samples: the commands and the outputs before the limit identical to the bit."""
    shipped = law(name)
    inputs = sampled(offline_run(shipped, Reference(), 0.4), shipped.sample_period)[0]
    half = len(inputs) // 2
    for realization in REALIZATIONS:
        pil, sil = TargetLaw(shipped, realization), GeneratedLaw(shipped, "float", realization)
        assert np.array_equal(replay(pil, inputs[:half]), replay(sil, inputs[:half])), realization
        reference, motor, angle = inputs[half]
        for each in (pil, sil):
            each.reset(Measurement(motor, angle), reference, 0.3)
        raw = [[each.update(Measurement(m, y), r) for each in (pil, sil)] for r, m, y in inputs[half:]]
        assert all(a == b for a, b in raw), realization
        assert pil.profile().steps == half + len(raw) and pil.profile().overruns == 0


def test_pil_in_the_graph_records_the_bytes_of_float_sil_through_every_law(tmp_path, ros_env):
    """Every shipped law switched through in one run, on the target (--pil) and as float C on this
    machine (--sil --sil-precision float): the same bytes on every lockstep topic; the summary
    gives each law's step profile on the part, and no overrun at 168 MHz."""
    bags = {}
    for kind, flags in (("sil", ["--sil", "--sil-precision", "float"]), ("pil", ["--pil"])):
        bags[kind] = tmp_path / kind
        summary = run(ros_env, "--switch", EVERY_LAW, "--duration", "1.6", "--bag", str(bags[kind]), *flags)
        assert summary["lost_messages"] == 0
    pil = summary["pil"]
    assert pil["part"] == "stm32f407" and pil["overruns"] == 0 and sorted(pil["laws"]) == SHIPPED
    for name, profile in pil["laws"].items():
        assert profile["fault"] is None and profile["steps"] > 0, name
        low, median, high = profile["cycles"]
        assert 0 < low <= median <= high and profile["worst_step_time"] == pytest.approx(high / 168e6), name
    sil, on_target = lockstep_messages(bags["sil"]), lockstep_messages(bags["pil"])
    for topic in sil:
        assert len(on_target[topic]) >= 7000 and on_target[topic] == sil[topic], topic


def test_no_double_precision_instruction_or_soft_float_call_in_a_float_law():
    """The builds of every shipped law: no .f64 instruction and no __aeabi_* call. The check itself
    finds them in a law built as double, with the soft-float routines it calls given as stubs."""
    for name in SHIPPED:
        built = TargetLaw(law(name)).build
        assert built.float_violations() == [], name
        assert any(mnemonic.endswith(".f32") for _, mnemonic, _ in built.disassembly()[f"{name}_step"]), name


def test_the_check_finds_soft_float_calls_in_a_double_law(tmp_path):
    code = generate(law("pd"), "double")
    for file_name, text in code.files().items():
        (tmp_path / file_name).write_text(text)
    stubs = tmp_path / "stubs.c"
    stubs.write_text("".join(f"int __aeabi_{name}(void);\nint __aeabi_{name}(void) {{ return 0; }}\n"
                             for name in ("dadd", "dsub", "dmul", "ddiv", "dcmpgt", "dcmplt", "dcmpeq", "dcmpge",
                                          "dcmple", "dcmpun", "f2d", "d2f")))
    script = tmp_path / "law.ld"
    script.write_text(target.linker_script(target.PARTS["stm32f407"]))
    elf = tmp_path / "law.elf"
    subprocess.run([*target.cross_compiler(), *target.TARGET_FLAGS[:6], f"-Wl,-T,{script}", str(tmp_path / "pd.c"),
                    str(stubs), "-o", str(elf)], check=True, capture_output=True)
    found = target.read_elf(elf, target.PARTS["stm32f407"]).float_violations()
    assert any("__aeabi_d" in line for line in found), found


def test_the_cycle_model_counts_a_block_by_its_table():
    """Hand-assembled Thumb-2: vmul.f32, vmla.f32, vdiv.f32, ldr, push {r4-r7, lr}: 1 + 3 + 14 + 2 +
    (1 + 5) cycles by the Cortex-M4 TRM's classes."""
    code = bytes.fromhex("20ee010a" "00ee010a" "80ee010a" "0068" "f0b5")
    cost = cycles.block_cost(cycles.disassembler(), code, 0x0800_0000)
    assert cost == cycles.BlockCost(5, 1 + 3 + 14 + 2 + 6)


def test_the_firmware_interrupt_on_the_core_is_the_step_and_its_project_builds(tmp_path, ros_env):
    """`export --target`: the firmware project; its ELF on the emulated core from the reset handler,
    then its SysTick interrupt per sample (the mailbox's sensors in, the PWM's command out): the
    commands of the float C's own loop (gcc); `make` in the folder builds the same ELF."""
    out = tmp_path / "hinf"
    result = subprocess.run(["wire-sim", "export", "hinf", "--target", "stm32f407", "--out", str(out)], env=ros_env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert sorted(path.name for path in out.iterdir()) == sorted(
        ["hinf.h", "hinf.c", "startup.c", "main.c", "Makefile", "README.md", "hinf.ld", "hinf.elf", "hinf.map"])
    assert "overruns" not in result.stdout and "stack" in result.stdout
    shipped = law("hinf")
    inputs = sampled(offline_run(shipped, Reference(), 0.4), shipped.sample_period)[0]
    built = target.read_elf(out / "hinf.elf", target.PARTS["stm32f407"])
    assert built.address("vectors") == 0x0800_0000 and built.float_violations() == []
    steps = interrupt_steps(Core(built), inputs)
    assert [command for command, _, _ in steps] == list(replay(GeneratedLaw(shipped, "float"), inputs))
    made = subprocess.run(["make", "-C", str(out), "-B", "hinf.elf"], env=ros_env, capture_output=True, text=True,
                          timeout=300)
    assert made.returncode == 0, made.stderr
    assert target.read_elf(out / "hinf.elf", target.PARTS["stm32f407"]).segments == built.segments


def test_a_fault_of_the_core_fails_the_law_into_the_safe_state():
    """An undefined instruction over the step's first one (a corrupt flash): the controller's sample
    names the fault, the command is 0 (no law ran well before it), the law is refused until replaced."""
    pil = TargetLaw(law("pd"))
    pil.core.write(pil.build.address("pd_step"), b"\xff\xde" * 2)     # UDF #255
    with pytest.raises(TargetFault, match="pd_step: undefined instruction"):
        pil.step(0.0, 0.0, 0.0, 0.0)
    controller = Controller({"pd": pil}, Reference(), active="pd")
    output = controller.sample(0.0, Measurement(0.0, 0.0))
    assert output.command == 0.0 and "pd_step: undefined instruction (a hard fault)" in output.failure
    with pytest.raises(ConfigError, match="undefined instruction"):
        controller.request("pd")


def test_the_fault_reaches_the_summary():
    """The controller node's figures of its laws on the target (what /diagnostics and the composed
    graph carry) name the fault, and the summary's rows show it beside the overruns."""
    from types import SimpleNamespace
    from wire_bringup.cli import pil_rows
    from wire_controller_node.node import WireControllerNode
    pil = TargetLaw(law("pd"))
    controller = Controller({"pd": pil}, Reference(), active="pd")
    controller.sample(0.0, Measurement(0.0, 0.0))
    pil.core.write(pil.build.address("pd_step"), b"\xff\xde" * 2)
    controller.sample(2e-4, Measurement(0.0, 0.0))
    figures = json.loads(WireControllerNode.pil_figures(SimpleNamespace(controller=controller, pil=["pd"]))["pil"])
    assert figures["pd"]["steps"] == 1 and "pd_step: undefined instruction" in figures["pd"]["fault"]
    rows = dict(pil_rows({"part": "stm32f407", "realization": "designed", "laws": figures, "overruns": 0}))
    assert "pd_step: undefined instruction (a hard fault)" in rows["  pd fault"] and rows["  overruns"] == "0"


@pytest.mark.parametrize("args, reason", [
    (["run", "--pil", "--pil-part", "stm32x"], "argument --pil-part: must be one of stm32f301k8, stm32f407, stm32g474 (got 'stm32x')"),
    (["export", "pd", "--out", "x", "--target", "stm32x"], "argument --target: must be one of"),
    (["run", "--pil-part", "stm32g474"], "--pil-part: sets how the laws of --pil run, and there are none"),
    (["export", "pd", "--out", "x", "--target", "stm32f407", "--precision", "double"], "single-precision FPU"),
    (["run", "--law", "pd", "--sil", "pd", "--pil", "pd", "--duration", "0.1"], "law pd is in sil too"),
])
def test_bad_target_options_are_one_line(tmp_path, ros_env, args, reason):
    result = subprocess.run(["wire-sim", *args], env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and reason in result.stderr and len(result.stderr.splitlines()) == 1, result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_law_too_large_for_the_part_is_one_line_and_nothing_written(tmp_path, ros_env):
    """A dense LTI law of order 150 (90 KB of tables) on the STM32F301K8's 64 KB of flash."""
    order = 150
    big = tmp_path / "big.yaml"
    big.write_text(yaml.safe_dump({"law": "lti", "sample_period": 2e-4, "coefficients": {
        "A": (0.5 * np.eye(order) + 0.001).tolist(), "B": np.ones((order, 1)).tolist(),
        "C": np.ones((1, order)).tolist(), "D": [[1.0]], "error_scale": 1.0, "discretization_period": 2e-4}}))
    result = subprocess.run(["wire-sim", "export", str(big), "--target", "stm32f301k8", "--out", str(tmp_path / "out")],
                            env=ros_env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    assert "law big: does not fit the stm32f301k8's memory (64 KB flash, 16 KB RAM)" in result.stderr
    assert sorted(path.name for path in tmp_path.iterdir()) == ["big.yaml"]
    assert TargetLaw(load_law_file(big), chip="stm32f407").build.flash_used > 64 * 1024   # it fits a larger part


def test_no_cross_compiler_is_one_line_and_nothing_written(tmp_path, monkeypatch, capsys):
    from wire_bringup import cli
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *rest: None if name == "ziglang" else real(name, *rest))
    status = cli.main(["export", "pd", "--target", "stm32f407", "--out", str(tmp_path / "out")])
    error = capsys.readouterr().err
    assert status == 2 and error.splitlines() == [
        "wire-sim: no cross compiler for the Cortex-M4F: the Python package ziglang is not installed; make setup "
        "installs it (pip install ziglang==0.17.1)"]
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ConfigError, match="no cross compiler"):
        TargetLaw(law("pd"))


def test_the_pinned_cross_compiler_is_the_one_documented():
    pins = (REPO / "requirements.txt").read_text()
    assert "ziglang==0.17.1" in pins and target.INSTALL.endswith("(pip install ziglang==0.17.1)")
    flags = " ".join(target.TARGET_FLAGS)
    assert flags in (REPO / "docs/codegen.md").read_text()


def test_compare_on_the_target_is_compare_of_the_float_c(tmp_path, ros_env):
    """`compare --pil` and `compare --sil --precision float` of hinf: the same report, but for its
    line on the arithmetic."""
    reports = {}
    for kind, flags in (("pil", ["--pil"]), ("sil", ["--sil", "--precision", "float"])):
        out = tmp_path / f"{kind}.md"
        result = subprocess.run(["wire-sim", "compare", "--laws", "hinf", "--reference", "square", "--duration", "0.5",
                                 "--out", str(out), *flags], env=ros_env, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr
        reports[kind] = [line for line in out.read_text().splitlines() if "The laws ran as" not in line]
    assert reports["pil"] == reports["sil"]


def test_the_summary_names_the_target_and_its_figures(ros_env):
    summary = run(ros_env, "--law", "hinf", "--pil", "--pil-realization", "delta", "--duration", "0.4")
    assert summary["pil"]["realization"] == "delta" and summary["pil"]["laws"]["hinf"]["steps"] == 2000
    text = subprocess.run(["wire-sim", "run", "--law", "hinf", "--pil", "--duration", "0.2"], env=ros_env,
                          capture_output=True, text=True, timeout=120).stdout
    assert "on the target        stm32f407 at 168 MHz (designed), emulated" in text
    assert "overruns           0" in text
    json.dumps(summary)
