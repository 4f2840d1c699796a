"""Control laws: discretization against scipy, coefficient-file validation, saturation."""

import math

import re

import numpy as np
import pytest
import scipy.signal
import yaml

from wire_core.controller import Controller
from wire_core.laws import Measurement, build_law, load_law_file
from wire_core.reference import Reference
from wire_core.validation import ConfigError

from conftest import REPO

PD = {"law": "pd", "sample_period": 0.0002,
      "coefficients": {"kp": 6.0, "kd": 0.01, "derivative_time_constant": 0.003}}


def test_pd_matches_the_bilinear_discretization_from_scipy():
    """u = kp (r - y) - kd s/(tau s + 1) y, discretized by scipy's bilinear transform."""
    law = build_law(PD)
    kp, kd, tau, period = 6.0, 0.01, 0.003, 0.0002
    numerator, denominator, _ = scipy.signal.cont2discrete(([kd, 0.0], [tau, 1.0]), period, method="bilinear")
    angles = 0.3 * np.sin(np.arange(400) * 0.05) + 0.01 * np.cos(np.arange(400) * 1.3)
    derivative = scipy.signal.lfilter(np.ravel(numerator), denominator, angles - angles[0])
    law.reset(Measurement(0.0, angles[0]), 0.0, 0.0)
    commands = [law.update(Measurement(0.0, y), 0.2) for y in angles]
    assert np.allclose(commands, kp * (0.2 - angles) - derivative, rtol=0, atol=1e-12)


def test_controller_saturates_and_reports_it():
    small = Controller(build_law(PD), Reference("step", amplitude=0.025, offset=0.025))
    output = small.sample(0.0, Measurement(0.0, 0.0))
    assert output.command == pytest.approx(6.0 * 0.05, rel=1e-12) and not output.saturated
    for offset, limit in ((0.5, 1.0), (-1.0, -1.0)):
        large = Controller(build_law(PD), Reference("step", amplitude=0.5, offset=offset))
        output = large.sample(0.0, Measurement(0.0, 0.0))  # 6x full force asked for
        assert output.command == limit and output.saturated


def test_shipped_pd_file_loads():
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    assert law.name == "pd" and law.sample_period == 0.0002


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(law="fuzzy"), "law: unknown law 'fuzzy'"),
    (lambda d: d["coefficients"].update(kq=1.0), "coefficients.kq: unknown coefficient"),
    (lambda d: d["coefficients"].pop("kd"), "coefficients.kd: missing"),
    (lambda d: d["coefficients"].update(kp=math.nan), "coefficients.kp: must be finite"),
    (lambda d: d["coefficients"].update(kd=-math.inf), "coefficients.kd: must be finite"),
    (lambda d: d["coefficients"].update(kp=[1.0, 2.0]), "coefficients.kp: must have shape ()"),
    (lambda d: d["coefficients"].update(derivative_time_constant=0.0), "derivative_time_constant: must be > 0"),
    (lambda d: d.update(sample_period=-1), "sample_period: must be > 0"),
    (lambda d: d.update(gains=1), "gains: unknown key"),
])
def test_bad_coefficient_files_are_refused_naming_file_and_key(tmp_path, change, message):
    document = yaml.safe_load(yaml.safe_dump(PD))
    change(document)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError) as error:
        load_law_file(path)
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value)
    assert "\n" not in str(error.value)


def test_malformed_yaml_names_the_file_and_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("law: pd\ncoefficients: {kp: [1, 2\n")
    with pytest.raises(ConfigError, match=r"broken.yaml: malformed YAML at line \d"):
        load_law_file(path)


# Typical mistakes, each made on one line of the shipped pd.yaml (numbered from 1): the line named
# must be that one, not the one where PyYAML noticed (often the next).
PD_LINES = (REPO / "config/controllers/pd.yaml").read_text().splitlines(keepends=True)
MISTAKES = {
    "missing colon, top-level key": (5, lambda line: line.replace("sample_period:", "sample_period")),
    "missing colon, key opening a mapping": (6, lambda line: line.replace("coefficients:", "coefficients")),
    "missing colon, first nested key": (7, lambda line: line.replace("kp:", "kp")),
    "missing colon, middle nested key": (8, lambda line: line.replace("kd:", "kd")),
    "missing colon, last key": (9, lambda line: line.replace("constant:", "constant")),
    "indented too deep": (8, lambda line: " " + line),
    "indented too little": (8, lambda line: line[1:]),
    "unclosed bracket": (7, lambda line: line.replace("6.0", "[6.0, 1")),
    "unclosed brace": (7, lambda line: line.replace("6.0", "{a: 6.0")),
    "unclosed quote": (4, lambda line: line.replace("pd", "'pd")),
    "tab indentation": (8, lambda line: "\t" + line.lstrip()),
}


@pytest.mark.parametrize("comments", [True, False], ids=["with comments", "without"])
@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_malformed_yaml_names_the_line_of_the_mistake(tmp_path, mistake, comments):
    number, edit = MISTAKES[mistake]
    lines = [line if comments or line.startswith("#") else line.split("#")[0].rstrip() + "\n"
             for line in PD_LINES]
    lines[number - 1] = edit(lines[number - 1])
    path = tmp_path / "broken.yaml"
    path.write_text("".join(lines))
    with pytest.raises(ConfigError) as error:
        load_law_file(path)
    assert str(error.value) == f"{path}: malformed YAML at line {number}"


def test_yaml_is_loaded_safely(tmp_path):
    path = tmp_path / "code.yaml"
    path.write_text("law: !!python/object/apply:os.system ['true']\nsample_period: 0.0002\ncoefficients: {}\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_law_file(path)


def test_numbers_are_read_as_ros_parameter_files_read_them(tmp_path):
    """2e-4 (no dot, a string to PyYAML's YAML 1.1) is a number, as in ROS 2 parameter files;
    a quoted "0.0002" is a string, refused."""
    text = (REPO / "config/controllers/pd.yaml").read_text()
    path = tmp_path / "pd.yaml"
    path.write_text(text.replace("sample_period: 0.0002", "sample_period: 2e-4").replace("kd: 0.01 ", "kd: 1e-2 "))
    law, shipped = load_law_file(path), load_law_file(REPO / "config/controllers/pd.yaml")
    assert law.sample_period == 2e-4
    assert [law.update(Measurement(0.0, y), 0.5) for y in (0.1, 0.2, 0.3)] == \
        [shipped.update(Measurement(0.0, y), 0.5) for y in (0.1, 0.2, 0.3)]
    path.write_text(text.replace("sample_period: 0.0002", 'sample_period: "0.0002"'))
    with pytest.raises(ConfigError, match="sample_period: must be a number"):
        load_law_file(path)


@pytest.mark.parametrize("value", ['"6.0"', "true", "null", "[6.0]", '{a: 1}'])
def test_a_coefficient_that_is_no_number_is_refused(tmp_path, value):
    """kp: "6.0" (quoted), kp: true, kp: null, a list or a mapping where a number is meant: refused
    in one line naming the file and the coefficient, as docs/bad-input.md says (numpy would read the
    first two as 6.0 and 1.0)."""
    path = tmp_path / "pd.yaml"
    text = (REPO / "config/controllers/pd.yaml").read_text()
    path.write_text(re.sub(r"(?m)^(  kp: )\S+", rf"\g<1>{value}", text))
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: coefficients.kp: must (be numeric|have shape)") as error:
        load_law_file(path)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("content, reason", [
    (b"law: pd\nsample_period: 0.0002\ncoefficients: {kp: \xff}\n", "not a text file (byte 0xff at offset 49 is not UTF-8)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "not a text file (byte 0x89 at offset 0 is not UTF-8)"),
    (b"law: pd\x00\n", "not a text file (it holds a NUL byte at offset 7)"),
])
def test_a_file_that_is_not_text_is_one_line(tmp_path, content, reason):
    path = tmp_path / "binary.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: {re.escape(reason)}$"):
        load_law_file(path)
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(tmp_path))}: is a folder, not a file$"):
        load_law_file(tmp_path)


@pytest.mark.parametrize("change, reason", [
    (dict(D=[1.0, 2.0]), "LawForm.D: must have 3 entries, a row or a column (got shape (2,))"),
    (dict(B=[[1.0, 0.0, 0.0]]), "LawForm.B: must have shape (2, 3) (got (1, 3))"),
    (dict(A=[[1.0, 0.0]]), "LawForm.A: must be a square matrix (got shape (1, 2))"),
    (dict(C=[float("nan"), 0.0]), "LawForm.C: must be finite"),
    (dict(phi=0.0), "LawForm.phi: must be > 0 (got 0.0)"),
    (dict(eta=-1.0), "LawForm.eta: must be >= 0 (got -1.0)"),
    (dict(T=["1", 0.0, 0.0]), "LawForm.T: must be numeric"),
])
def test_a_law_form_of_the_wrong_shape_is_one_line(change, reason):
    """A LawForm (a plug-in's, or a law of one's own) is checked against the order of A when it is
    made: a D of two entries for the three inputs (r, y_m, y) is refused, not broadcast."""
    from wire_core.laws.base import LawForm
    form = dict(A=np.eye(2), B=np.zeros((2, 3)), C=np.zeros(2), D=np.zeros(3))
    form.update(change)
    with pytest.raises(ConfigError, match=f"^{re.escape(reason)}"):
        LawForm(**form)


SHIPPED = sorted((REPO / "config/controllers").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_linear_model_reproduces_update_in_the_linear_region(path):
    """Every shipped law: small random inputs (no saturation) through update() and through linear_model()."""
    law = load_law_file(path)
    a, b, c, d = (np.atleast_2d(m) for m in law.linear_model())
    rng = np.random.default_rng(7)
    start = Measurement(0.0, 0.0)
    law.reset(start, 0.0, 0.0)
    state = np.zeros(a.shape[0])
    worst = 0.0
    for _ in range(300):
        r, y_m, y = 1e-4 * rng.normal(size=3)
        inputs = np.array([r, y_m, y])
        expected = float((c @ state + d @ inputs)[0]) if a.size else float((d @ inputs)[0])
        worst = max(worst, abs(law.update(Measurement(y_m, y), r) - expected))
        state = a @ state + b @ inputs if a.size else state
    assert worst < 1e-9
