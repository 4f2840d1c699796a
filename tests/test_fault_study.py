"""The offline fault study (wire-sim faults): which runs are unstable, and what docs/faults.png shows."""

import numpy as np
import pytest

from wire_core.fault_study import FAULT_TIME, figure, run_fault_case
from wire_core.plant import PlantParameters

from conftest import REPO

CASES = [("pd", "no fault"), ("observer", "no fault"), ("pd", "load sensor stuck"), ("observer", "load sensor stuck")]


@pytest.fixture(scope="module")
def study():
    return [run_fault_case(str(REPO / f"config/controllers/{law}.yaml"), scenario, 3.0) for law, scenario in CASES]


def test_an_open_loop_drift_is_unstable(study):
    """A stuck output sensor opens the loop: the observer law drives the load away at a steady rate,
    still inside 20 rad after 3 s but far outside the 0 to 1 rad wave: not bounded, unstable."""
    drifting = study[3]
    assert 2.0 < np.max(np.abs(drifting.trace.load_angle)) < 20.0
    assert not drifting.metrics["stable"] and not drifting.metrics["tracks"]
    assert study[0].metrics["stable"] and study[0].metrics["tracks"]


def test_the_figure_explains_itself(study):
    fig = figure(study)
    legend = [text.get_text() for text in fig.legends[0].get_texts()]
    force = PlantParameters.identified().force_constant
    assert force == 17.0                          # the paper: "The maximum force of this motor is about 17N"
    assert legend == ["reference r", "output y (drawn within -0.5 to 1.5 rad)", f"fault onset, t = {FAULT_TIME:g} s",
                      "command u (u = 1 is 17 N)", "saturation u = \u00b11 (\u00b117 N)"]
    grid = np.array(fig.axes).reshape(4, 2)      # (no fault, stuck) x (response, command) rows, 2 law columns
    assert [ax.get_ylabel() for ax in grid[:, 0]] == ["angle [rad]", "u"] * 2
    assert grid[-1, 0].get_xlabel() == "time [s]"
    names = [(ax.get_title(loc="left"), ax.title.get_fontsize()) for ax in grid[0::2, 0]]
    assert [name for name, _ in names] == ["no fault", "load sensor stuck"]
    assert all(size >= 10 for _, size in names)
    marked = [[text.get_text() for text in ax.texts] for ax in grid[0::2].ravel()]
    assert marked == [["pd"], ["observer"], ["unstable"], ["unstable"]]   # the column heads; the unstable runs
    assert [not result.metrics["stable"] for result in study] == [False, False, True, True]
    for ax in grid[1::2].ravel():                # the command panels: u and the +-1 saturation lines
        levels = sorted(line.get_ydata()[0] for line in ax.lines if line.get_linestyle() == ":")
        assert levels == [-1.0, 1.0]
    onsets = [[line.get_xdata()[0] for line in ax.lines if line.get_linestyle() == "--"] for ax in grid[:, 0]]
    assert onsets == [[], [], [FAULT_TIME], [FAULT_TIME]]
