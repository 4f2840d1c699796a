"""Controller core: law switching on sample boundaries, bumpless transfer, schedule, reload."""

import math

import pytest

from wire_core.controller import Controller, parse_schedule
from wire_core.laws import Measurement, build_law
from wire_core.reference import Reference
from wire_core.validation import ConfigError


def pd(kp, kd=0.0, period=2e-4):
    return build_law({"law": "pd", "sample_period": period,
                      "coefficients": {"kp": kp, "kd": kd, "derivative_time_constant": 0.003}})


def run(controller, times, angle=0.45):
    return [controller.sample(t, Measurement(0.0, angle)) for t in times]


def test_scheduled_switch_takes_effect_at_the_first_sample_at_or_after_its_time():
    controller = Controller({"soft": pd(0.5), "stiff": pd(1.5)}, Reference("step"), active="soft",
                            schedule=parse_schedule("0.001:stiff"), bumpless_time_constant=0.0)
    times = [k * 2e-4 for k in range(10)]
    outputs = run(controller, times)
    assert [o.law for o in outputs] == ["soft"] * 5 + ["stiff"] * 5
    # without bumpless transfer the command jumps by (1.5 - 0.5) * error at the switch
    assert outputs[5].command - outputs[4].command == pytest.approx(1.0 * 0.55, rel=1e-12)


def test_bumpless_switch_continues_from_the_last_command_and_the_offset_decays():
    tau = 0.02
    controller = Controller({"soft": pd(0.5), "stiff": pd(1.5)}, Reference("step"), active="soft",
                            schedule=[(0.001, "stiff")], bumpless_time_constant=tau)
    times = [k * 2e-4 for k in range(2000)]
    outputs = run(controller, times)
    before, after = outputs[4].command, outputs[5].command
    assert after == pytest.approx(before, abs=1e-15)
    # offset = before - stiff law output, decaying as exp(-(t - t_switch) / tau)
    stiff = 1.5 * 0.55
    for k in (50, 500, 1999):
        expected = stiff + (before - stiff) * math.exp(-(times[k] - times[5]) / tau)
        assert outputs[k].command == pytest.approx(expected, rel=1e-9)


def test_resume_joins_a_running_loop_from_the_command_in_effect():
    """A controller restarted after a fault starts from the safe state's command, then converges
    to the law's own output; a fresh one jumps straight to it."""
    tau = 0.02
    fresh = Controller(pd(1.5), Reference("step"), bumpless_time_constant=tau)
    resumed = Controller(pd(1.5), Reference("step"), bumpless_time_constant=tau)
    resumed.resume(0.0)
    times = [1.0 + k * 2e-4 for k in range(2000)]
    jumped, joined = run(fresh, times), run(resumed, times)
    assert jumped[0].command == pytest.approx(1.5 * 0.55, rel=1e-12)
    assert joined[0].command == pytest.approx(0.0, abs=1e-15)
    for k in (50, 500):
        expected = 1.5 * 0.55 * (1.0 - math.exp(-(times[k] - times[0]) / tau))
        assert joined[k].command == pytest.approx(expected, rel=1e-9)
    assert joined[-1].command == pytest.approx(jumped[-1].command, rel=1e-6)


def test_unknown_law_is_refused_and_changes_nothing():
    controller = Controller({"pd": pd(0.5)}, Reference("step"))
    with pytest.raises(ConfigError, match="law: unknown law 'fuzzy'"):
        controller.request("fuzzy")
    assert run(controller, [0.0])[0].law == "pd"


def test_reloaded_law_replaces_the_running_one_at_the_next_sample():
    controller = Controller({"pd": pd(0.5)}, Reference("step"), bumpless_time_constant=0.0)
    first = run(controller, [0.0])[0]
    controller.replace(pd(1.0), "pd")
    second = run(controller, [2e-4])[0]
    assert first.command == pytest.approx(0.5 * 0.55) and second.command == pytest.approx(1.0 * 0.55)


def test_the_output_carries_the_active_law_period():
    controller = Controller({"fast": pd(0.5), "slow": pd(0.5, period=1e-3)}, Reference("step"), active="fast",
                            schedule=[(0.0004, "slow")])
    assert [o.sample_period for o in run(controller, [0.0, 2e-4, 4e-4])] == [2e-4, 2e-4, 1e-3]


@pytest.mark.parametrize("text", ["1.0", "x:pd", "-1:pd", "1.0:"])
def test_bad_schedule_is_refused(text):
    with pytest.raises(ConfigError, match="^switch:"):
        parse_schedule(text)


class Failing:
    """A law that runs as ``law`` for ``good`` updates, then raises or returns ``bad``."""

    def __init__(self, law, good, bad=None):
        self.law, self.good, self.bad, self.updates = law, good, bad, 0

    def __getattr__(self, name):
        return getattr(self.law, name)

    def update(self, measurement, reference):
        self.updates += 1
        if self.updates > self.good:
            if self.bad is None:
                raise RuntimeError("estimate diverged")
            return self.bad
        return self.law.update(measurement, reference)


@pytest.mark.parametrize("bad, reason", [(None, "update raised RuntimeError: estimate diverged"),
                                         (math.nan, "update returned nan, not a finite command")])
def test_a_law_failing_mid_run_hands_the_same_sample_to_the_last_good_law(bad, reason):
    """The reference: the last good law (soft) switched to bumplessly at that sample, as a
    scheduled switch from stiff to soft at the same time would do."""
    times = [k * 2e-4 for k in range(40)]
    failing = Controller({"soft": pd(0.5), "stiff": Failing(pd(1.5), good=10, bad=bad)}, Reference("step"),
                         active="soft", schedule=[(0.001, "stiff")])
    reference = Controller({"soft": pd(0.5), "stiff": pd(1.5)}, Reference("step"), active="soft",
                           schedule=[(0.001, "stiff"), (0.003, "soft")])
    outputs, expected = run(failing, times), run(reference, times)
    assert [o.law for o in outputs] == [o.law for o in expected] == ["soft"] * 5 + ["stiff"] * 10 + ["soft"] * 25
    assert [o.command for o in outputs] == [o.command for o in expected]
    assert [o.failure for o in outputs if o.failure] == [f"law stiff failed: {reason}; back to law soft at t = 0.0030 s"]
    with pytest.raises(ConfigError, match=f"^law: law stiff failed: {reason} \\(reload its file to use it again\\)$"):
        failing.request("stiff")
    failing.replace(pd(1.5), "stiff")            # a reload makes it usable again
    failing.request("stiff")
    assert run(failing, [0.01])[0].law == "stiff"


def test_a_failing_law_with_none_to_hand_back_to_commands_the_safe_state_until_a_switch():
    controller = Controller({"first": Failing(pd(1.0), good=3), "other": pd(0.5)}, Reference("step"), active="first")
    outputs = run(controller, [k * 2e-4 for k in range(8)])
    assert [o.command for o in outputs[3:]] == [0.0] * 5 and outputs[2].command > 0.1
    assert [o.failure for o in outputs if o.failure] == [
        "law first failed: update raised RuntimeError: estimate diverged; command 0 (safe state) from t = 0.0006 s "
        "until a switch to a good law"]
    controller.request("other")
    after = run(controller, [0.002, 0.0022])
    assert [o.law for o in after] == ["other", "other"] and after[0].command == pytest.approx(0.0, abs=1e-12)
