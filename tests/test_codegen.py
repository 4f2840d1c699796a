"""A law's generated C (wire_core.codegen, wire-sim export) and that C run as the law (wire_core.codegen.sil),
offline: every law of config/controllers and the example PID.

References: the Python law (the numba kernels the compiled loop and the graph run), a run's own
commands, the float32 compiled loop, the laws' bumpless property (the first output after a
reset is the command), hashlib for the header's sha256, and the C example of docs/codegen.md
compiled as it stands.
"""

import dataclasses
import hashlib
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
import yaml

import wire_sim as ws
from wire_core import codegen
from wire_core.controller import Controller, parse_schedule
from wire_core.dsp import Dsp, DspConfig
from wire_core.faults import DspFaults
from wire_core.codegen.dsp_target import replay, sampled
from wire_core.experiment import offline_run
from wire_core.laws import Measurement, build_law, load_law_file
from wire_core.laws.pd import PdLaw
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.codegen.sil import C_FLAGS, GeneratedLaw
from wire_core.simulation import simulate
from wire_core.validation import REALIZATIONS, ConfigError

from conftest import REPO

TICK = 200e-6
LAW_FILES = {**{path.stem: path for path in sorted((REPO / "config/controllers").glob("*.yaml"))},
             "example_pid": REPO / "examples/wire_sim_example_laws/controllers/example_pid.yaml"}
ADAPTIVE = REPO / "examples/wire_sim_example_laws/controllers/example_adaptive.yaml"
COMPILED = ("pd", "observer", "smc", "hinf", "hinf_paper", "identify_triangle", "example_pid")


def test_every_shipped_law_and_the_example_pid_are_covered():
    assert set(LAW_FILES) == {"pd", "observer", "smc", "hinf", "hinf_paper", "identify", "identify_triangle",
                              "example_pid"}


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("name", LAW_FILES)
def test_the_code_compiles_without_a_warning_in_every_realization(tmp_path, name, precision):
    law = load_law_file(LAW_FILES[name])
    for realization in REALIZATIONS:
        written = ws.export(law, tmp_path / realization, precision, realization)
        result = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wfloat-equal", "-Werror", "-pedantic", "-c",
                                 str(written[1]), "-o", str(tmp_path / f"{realization}.o")],
                                capture_output=True, text=True)
        assert result.returncode == 0 and not result.stderr, result.stderr


@pytest.mark.parametrize("precision", ["double", "float"])
def test_cpp_firmware_links_the_c_law_and_float_code_has_no_double_literal(tmp_path, precision):
    """The header in a C++ translation unit (g++ -Wall -Wextra -Werror -pedantic), linked against
    the C object: its functions have C linkage. In float, every literal of the header and the
    source is a float one (a double literal makes the C30's compiler do double arithmetic)."""
    header, source = ws.export(load_law_file(LAW_FILES["smc"]), tmp_path, precision)
    (tmp_path / "main.cpp").write_text(f'#include "{header.name}"\n'
                                       "int main() { smc_state s; smc_init(&s); "
                                       "return smc_step(&s, 1.0f, 0.0f, 0.0f, 0.0f) > 2 * SMC_LIMIT; }\n")
    subprocess.run(["gcc", *C_FLAGS, "-c", source.name, "-o", "law.o"], cwd=tmp_path, check=True)
    built = subprocess.run(["g++", "-Wall", "-Wextra", "-Werror", "-pedantic", "main.cpp", "law.o", "-o", "main"],
                           cwd=tmp_path, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    assert subprocess.run([str(tmp_path / "main")]).returncode == 0
    if precision == "float":
        code = re.sub(r"/\*.*?\*/", "", header.read_text() + source.read_text(), flags=re.S)   # the code, not its comments
        numbers = re.findall(r"(?<![\w.])\d+\.\d*(?:e[-+]?\d+)?f?|(?<![\w.])\d+e[-+]?\d+f?", code)
        assert numbers and all(number.endswith("f") for number in numbers), \
            [number for number in numbers if not number.endswith("f")]


@pytest.mark.parametrize("name", LAW_FILES)
def test_the_generated_double_code_gives_the_python_laws_commands_over_a_whole_run(name):
    """The paper's 4 s square run: the C law in the loop (step by step) against the Python law
    (compiled, or step by step for identify): to 1e-12 relative, and in fact to the bit."""
    law = load_law_file(LAW_FILES[name])
    python = offline_run(law, Reference("square"), 4.0)
    generated = offline_run(GeneratedLaw(law), Reference("square"), 4.0)
    relative = np.abs(generated.command - python.command) / np.maximum(np.abs(python.command), 1e-300)
    assert np.max(relative) <= 1e-12
    assert np.array_equal(generated.command, python.command) and np.array_equal(generated.load_angle,
                                                                                python.load_angle)


def test_conditional_integration_in_c_is_the_python_laws():
    """No shipped law holds its state while saturated; an H-infinity file with D = 0 makes the lti
    law fall back to conditional integration (lti.py): the C's hold gives the same samples."""
    document = yaml.safe_load((LAW_FILES["hinf"]).read_text())
    document["coefficients"]["D"] = [[0.0]]
    law = build_law(document)
    assert law.form.hold_when_saturated
    python = offline_run(law, Reference("square"), 0.5)
    assert 0.0 < np.mean(np.abs(python.command) == 1.0) < 1.0   # held while saturated, updated otherwise
    assert np.array_equal(offline_run(GeneratedLaw(law), Reference("square"), 0.5).command, python.command)


@pytest.mark.parametrize("name", ["hinf", "observer", "identify"])
def test_the_c_step_clips_the_command_and_takes_the_command_applied(name):
    """The run's sampled inputs through the C's own step (its limit, the command it returned
    fed back as applied) give the run's commands, which saturate in these runs."""
    law = load_law_file(LAW_FILES[name])
    run = offline_run(law, Reference("square"), 2.0)
    inputs, commands = sampled(run, law.sample_period)
    assert np.max(np.abs(commands)) == 1.0
    assert np.array_equal(replay(GeneratedLaw(law), inputs), commands)


@pytest.mark.parametrize("name", LAW_FILES)
def test_the_c_reset_is_the_python_reset_and_bumpless(name):
    rng = np.random.default_rng(11)
    law, generated = load_law_file(LAW_FILES[name]), GeneratedLaw(load_law_file(LAW_FILES[name]))
    form = law.generated_parts()[0]
    for _ in range(20):
        measurement = Measurement(float(rng.uniform(-0.01, 0.01)), float(rng.uniform(-1.0, 2.0)))
        reference, command = float(rng.uniform(0.0, 1.0)), float(rng.uniform(-1.0, 1.0))
        law.reset(measurement, reference, command)
        generated.reset(measurement, reference, command)
        state = law._excited.law.x if name == "identify" else law.x
        assert np.array_equal(np.ctypeslib.as_array(generated._state.x)[:form.order], state)
        first, first_c = law.update(measurement, reference), generated.update(measurement, reference)
        assert first_c == first
        if np.any(form.reset_direction):    # PD has no state to absorb a step: the controller's offset does
            assert first == pytest.approx(command, abs=1e-9)
        law.track(command)
        generated.track(command)
        assert generated.update(measurement, reference) == law.update(measurement, reference)


@pytest.mark.parametrize("name", COMPILED)
def test_the_float_code_is_the_float32_compiled_loop_in_every_realization(name):
    law = load_law_file(LAW_FILES[name])
    for realization in REALIZATIONS:
        compiled = offline_run(law.realized(realization), Reference("square"), 2.0, precision="float")
        generated = offline_run(GeneratedLaw(law, "float", realization), Reference("square"), 2.0)
        assert np.array_equal(generated.command, compiled.command), realization


@pytest.mark.parametrize("name", ["observer", "smc", "hinf", "identify"])
def test_the_realizations_are_the_same_law(name):
    """In double, the Schur and delta-operator realizations answer the designed law's inputs with
    its commands up to rounding."""
    law = load_law_file(LAW_FILES[name])
    inputs, commands = sampled(offline_run(law, Reference("square"), 2.0), law.sample_period)
    for realization in ("schur", "delta"):
        assert np.max(np.abs(replay(GeneratedLaw(law, "double", realization), inputs) - commands)) < 1e-9


def test_a_switch_schedule_between_c_and_python_laws_is_bumpless():
    """hinf and smc as their C, pd and observer in Python, through the controller's switches: the
    same samples as the Python laws alone, and no step in the command at a switch."""
    schedule = parse_schedule("0.3:hinf,0.6:pd,0.9:smc,1.2:observer,1.5:hinf")
    runs = {}
    for kind in ("python", "mixed"):
        laws = {name: load_law_file(LAW_FILES[name]) for name in ("pd", "observer", "smc", "hinf")}
        if kind == "mixed":
            laws = {name: GeneratedLaw(law) if name in ("hinf", "smc") else law for name, law in laws.items()}
        controller = Controller(laws, Reference(), active="pd", schedule=list(schedule))
        runs[kind] = simulate(WirePlant(PlantParameters.identified(), tick=TICK), Dsp(DspConfig(), TICK),
                              controller, 9000)
    assert np.array_equal(runs["mixed"].command, runs["python"].command)
    command = runs["mixed"].command
    for moment, _ in schedule:
        k = round(moment / TICK)
        assert abs(command[k] - command[k - 1]) < 1e-12, moment   # the switch's sample continues the command
        assert np.max(np.abs(np.diff(command[k:k + 25]))) > 0.0   # and the new law then acts


def test_the_export_is_byte_reproducible_and_names_its_coefficient_file(tmp_path):
    for folder in ("a", "b"):
        result = subprocess.run(["wire-sim", "export", "identify", "--out", str(tmp_path / folder),
                                 "--precision", "float"], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        assert re.fullmatch(r"wrote .*identify\.h and .*identify\.c: law identify \(identify\), float, designed; "
                            r"per sample \d+ multiplies, \d+ adds, \d+ compares: [\d.]+-[\d.]+ us on the "
                            r"TMS320C30-33 \(of 200 us\)\n", result.stdout)
    for name in ("identify.h", "identify.c"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    digest = hashlib.sha256((REPO / "config/controllers/identify.yaml").read_bytes()).hexdigest()
    header = (tmp_path / "a" / "identify.h").read_text()
    assert f" * Source: config/controllers/identify.yaml (sha256 {digest})\n" in header
    source = (tmp_path / "a" / "identify.c").read_text()
    assert "#define EXCITATION_PERIOD 2500UL" in source and "#define EXCITATION_DELAY 2500UL" in source
    assert "malloc" not in source and "#include <" not in source + header


def test_the_example_main_loop_gives_the_python_laws_commands(tmp_path):
    """The C block of docs/codegen.md's example, compiled as it stands against the exported hinf."""
    document = (REPO / "docs/codegen.md").read_text()
    example = re.search(r"### Example: the law in a C main loop\n\n```c\n(.*?)```", document, re.S).group(1)
    assert len([line for line in example.splitlines() if line.strip()]) <= 20
    ws.export("hinf", tmp_path)
    (tmp_path / "main.c").write_text(example)
    subprocess.run(["gcc", *C_FLAGS, "main.c", "hinf.c", "-o", "main"], cwd=tmp_path, check=True)
    printed = np.array(subprocess.run([str(tmp_path / "main")], capture_output=True, text=True,
                                      check=True).stdout.split(), dtype=float)
    law, expected = ws.law("hinf"), []
    for k in range(5000):
        r = 1.0 if k < 2500 else 0.0
        y = 0.9 * r
        expected.append(min(max(law.update(Measurement(y / 200.0, y), r), -1.0), 1.0))
        law.track(expected[-1])
    assert np.array_equal(printed, expected)


def test_a_plug_in_with_a_python_reset_over_its_law_form_is_refused():
    class OwnReset(PdLaw):
        name = "own_reset_pd"

        def reset(self, measurement, reference, command):
            self.x = np.zeros(2)
    law = OwnReset({"kp": 1.0, "kd": 0.01, "derivative_time_constant": 0.003}, TICK)
    with pytest.raises(ConfigError, match=r"^law own_reset_pd: reset of its own in Python over its LawForm, so no "
                                          r"C code .*reset_map and reset_direction"):
        codegen.generate(law)


WIRE_SIM = shutil.which("wire-sim")   # found before a test empties PATH


def wire_sim_line(args, env=None, cwd=None):
    result = subprocess.run([WIRE_SIM, *args], capture_output=True, text=True, env=env, cwd=cwd)
    return result.returncode, result.stdout, result.stderr.strip()


def test_bad_input_is_one_line_with_status_2(tmp_path):
    cases = [
        (["export", "fuzzy", "--out", str(tmp_path / "a")],
         r"wire-sim: law: no coefficient file .*/fuzzy\.yaml for law 'fuzzy'"),
        (["export", str(ADAPTIVE), "--out", str(tmp_path / "b")],
         r"wire-sim: law example_adaptive: no LawForm \(its update is Python\), so no C code; export and --sil "
         r"take a law given as a LawForm \(docs/plugins\.md\)"),
        (["export", "hinf", "--out", str(tmp_path / "c"), "--realization", "balanced"],
         r"wire-sim export: argument --realization: must be one of delta, designed, schur \(got 'balanced'\)"),
    ]
    for args, line in cases:
        code, _, stderr = wire_sim_line(args)
        assert code == 2 and re.fullmatch(line, stderr), stderr
        assert not any(tmp_path.iterdir())      # nothing written


def test_a_folder_that_holds_other_files_is_refused_and_left_as_it_was(tmp_path):
    (tmp_path / "hinf.h").write_text("mine\n")
    (tmp_path / "notes.txt").write_text("keep\n")
    code, _, stderr = wire_sim_line(["export", "hinf", "--out", str(tmp_path)])
    assert code == 2 and stderr == (f"wire-sim: --out: {tmp_path} exists already and holds files; name another, "
                                    "or give --overwrite to write into it")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hinf.h", "notes.txt"]
    assert (tmp_path / "hinf.h").read_text() == "mine\n"
    code, _, _ = wire_sim_line(["export", "hinf", "--out", str(tmp_path), "--overwrite"])
    assert code == 0 and (tmp_path / "notes.txt").read_text() == "keep\n"
    assert (tmp_path / "hinf.h").read_text().startswith("/* hinf.h")


def test_no_c_compiler_and_a_failing_compile_are_one_line(tmp_path, monkeypatch):
    empty = tmp_path / "bin"
    empty.mkdir()
    env = {**os.environ, "PATH": str(empty)}
    env.pop("CC", None)
    code, _, stderr = wire_sim_line(["compare", "--sil", "--laws", "pd", "--out", str(tmp_path / "r.md")], env=env)
    assert code == 2 and stderr == ("wire-sim: no C compiler: CC is not set and neither cc nor gcc is on PATH; "
                                    "install gcc (Debian: apt-get install gcc)")
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(ConfigError, match=r"^no C compiler: .*install gcc \(Debian: apt-get install gcc\)$"):
        ws.generated_law("pd")
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(ConfigError, match=r"^CC: 'no-such-cc' is not a program on PATH; set CC to a C compiler or "
                                          r"install gcc \(Debian: apt-get install gcc\)$"):
        ws.generated_law("pd")
    failing = empty / "broken-cc"
    failing.write_text("#!/bin/sh\necho \"$0: error: the compiler is broken\" >&2\nexit 1\n")
    failing.chmod(0o755)
    monkeypatch.setenv("CC", str(failing))
    with pytest.raises(ConfigError, match=r"^compiling pd\.c with .*broken-cc failed \(status 1\): .*broken-cc: "
                                          r"error: the compiler is broken$"):
        ws.generated_law("pd")


def test_the_api_runs_the_float_law_and_refuses_float_for_a_python_update():
    """The float law compiled (noisy sensors too) gives the generated C's commands, run step by
    step; an excitation, a Python update or a DSP with faults in float: one line."""
    noisy = DspConfig().replace(load_sensor=dataclasses.replace(DspConfig().load_sensor, noise=1e-3))   # hinf reads y
    for dsp in (None, noisy):
        run = ws.simulate("hinf", "square", 1.0, dsp=dsp, precision="float")
        double = ws.simulate("hinf", "square", 1.0, dsp=dsp)
        difference = np.max(np.abs(run.trace.command - double.trace.command))
        assert 0.0 < difference < 0.01 and run.metrics["stable"]
        assert np.array_equal(ws.simulate(ws.generated_law("hinf", "float"), "square", 1.0, dsp=dsp).trace.command,
                              run.trace.command)
    assert not np.array_equal(run.trace.command, ws.simulate("hinf", "square", 1.0, precision="float").trace.command)
    with pytest.raises(ConfigError, match=r"^precision: law identify's excitation runs in double in the compiled loop; "):
        ws.simulate("identify", "square", 0.1, precision="float")
    with pytest.raises(ConfigError, match=r"^precision: law example_adaptive has a Python update, which runs in double; "):
        ws.simulate(load_law_file(REPO / "examples/wire_sim_example_laws/controllers/example_adaptive.yaml"), "square",
                    0.1, precision="float")
    faulty = DspConfig().replace(faults=DspFaults(sensor="stuck"))
    with pytest.raises(ConfigError, match=r"^precision: this DSP \(faults: the compiled loop has no fault injection\) "
                                          r"runs step by step, in double; "):
        ws.simulate("hinf", "square", 0.1, dsp=faulty, precision="float")


class Counted(float):
    """A number that counts the arithmetic done with it (the kernels' pure-Python bodies run on it)."""

    counts = {"multiplies": 0, "adds": 0, "compares": 0, "divides": 0}

    def _count(self, kind, value):
        Counted.counts[kind] += 1
        return Counted(value)

    def __mul__(self, other):
        return self._count("multiplies", float(self) * float(other))

    def __add__(self, other):
        return self._count("adds", float(self) + float(other))

    def __sub__(self, other):
        return self._count("adds", float(self) - float(other))

    def __rsub__(self, other):
        return self._count("adds", float(other) - float(self))

    def __truediv__(self, other):
        return self._count("divides", float(self) / float(other))

    def __neg__(self):
        return Counted(-float(self))

    def _compare(self, result):
        Counted.counts["compares"] += 1
        return result

    def __gt__(self, other):
        return self._compare(float(self) > float(other))

    def __lt__(self, other):
        return self._compare(float(self) < float(other))

    def __ne__(self, other):
        return self._compare(float(self) != float(other))

    __radd__, __rmul__, __hash__ = __add__, __mul__, float.__hash__


@pytest.mark.parametrize("name", ["smc", "hinf", "observer", "pd"])
def test_the_cost_counts_the_operations_the_kernels_do(name):
    """The kernels' Python bodies (law_output, law_advance) run on counting numbers: their
    operations plus the step's own (the limit's two compares, the pending flag's one) are
    ``codegen.cost``; the sliding-mode term's division is the output's one."""
    from wire_core.laws.base import law_advance, law_output
    form = load_law_file(LAW_FILES[name]).generated_parts()[0]

    def counted(array):
        return np.vectorize(Counted, otypes=[object])(np.asarray(array, dtype=float))
    A, B, C, D, F, G, S, T = (counted(m) for m in (form.stored_A, form.B, form.C, form.D, form.F, form.G, form.S,
                                                    form.T))
    x, w = counted(np.full(form.order, 1e-7)), counted([1e-4, 0.0, 1e-4])   # inside the boundary layer
    Counted.counts.update(dict.fromkeys(Counted.counts, 0))
    u = law_output.py_func(C, D, S, T, form.eta, Counted(form.phi), x, w)
    applied = min(max(u, -1.0), 1.0)
    law_advance.py_func(A, B, F, G, form.hold_when_saturated, form.delta_operator, x, w, u, applied,
                        np.empty(form.order, dtype=object))
    count = codegen.cost(form)
    assert (count.multiplies, count.adds, count.divides) == (Counted.counts["multiplies"], Counted.counts["adds"],
                                                             Counted.counts["divides"])
    assert count.compares == Counted.counts["compares"] + 1    # the pending flag, an int
    source = codegen.generate(load_law_file(LAW_FILES[name])).source
    output = re.search(r"\nstatic \w+ output\(.*?\n}\n", source, re.S).group(0)
    assert re.sub(r"/\*.*?\*/", "", output, flags=re.S).count(" / ") == count.divides


def test_dsp_replaces_its_tables_and_keeps_the_prose_around_them(tmp_path):
    from wire_core.codegen.dsp_target import BEGIN, END
    page = tmp_path / "page.md"
    page.write_text(f"# Before\n\n{BEGIN}\nold tables\n{END}\n\nAfter.\n")
    code, _, stderr = wire_sim_line(["dsp", "--laws", "pd,hinf", "--duration", "0.2", "--out", str(page)])
    assert code == 2 and "exists already" in stderr and "old tables" in page.read_text()
    code, stdout, _ = wire_sim_line(["dsp", "--laws", "pd,hinf", "--duration", "0.2", "--out", str(page), "--overwrite"])
    text = page.read_text()
    assert code == 0 and text.startswith(f"# Before\n\n{BEGIN}\n") and text.endswith(f"{END}\n\nAfter.\n")
    assert "old tables" not in text and "| hinf | square |" in text and "| paper: 20th order, state space | 20 | 441 (0) | 421 |" in text
    assert (tmp_path / "page.png").stat().st_size > 10000
