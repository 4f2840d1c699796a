"""The lockstep messages' CDR codecs against rclpy's own serializer (an independent reference)."""

import random

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, AdcSample, PwmCommand

from wire_core.laws.observer import controllable_form, observer_filter, zero_order_hold
from wire_graph import wire_format

NAMES = ("motor", "load")
rng = random.Random(7)


def stamps(count=20):
    """Stamps from 0 to beyond 2^31 ns, including the second boundaries."""
    fixed = [0, 1, 999_999_999, 1_000_000_000, 2 ** 31, 600 * 10 ** 9 - 200_000]
    return fixed + [rng.randrange(0, 10 ** 13) for _ in range(count)]


def values(count):
    special = [0.0, -0.0, 1e-300, -1.5e300, float("inf"), 0.1]
    return [rng.choice(special) if rng.random() < 0.2 else rng.uniform(-20, 20) for _ in range(count)]


def time_of(message_stamp):
    return message_stamp.sec * 1_000_000_000 + message_stamp.nanosec


def set_stamp(stamp, nanoseconds):
    stamp.sec, stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


@pytest.mark.parametrize("lengths", [(2, 2, 2), (2, 0, 0)])
def test_joint_state_bytes_decode_to_the_same_message_in_rclpy(lengths):
    for stamp in stamps():
        fields = [values(n) for n in lengths]
        data = wire_format.encode_joint_state(stamp, NAMES, *fields)
        message = deserialize_message(data, JointState)
        assert time_of(message.header.stamp) == stamp and message.header.frame_id == ""
        assert message.name == list(NAMES)
        assert [list(message.position), list(message.velocity), list(message.effort)] == fields
        # and rclpy's serialization of that message decodes to the same values (padding ignored)
        assert wire_format.decode_joint_state(serialize_message(message), NAMES, lengths) == (
            stamp, *map(tuple, fields))


def test_joint_state_of_another_shape_decodes_through_rclpy():
    message = JointState(name=["a", "bb", "ccc"], position=[1.0, 2.0, 3.0], velocity=[4.0])
    message.header.frame_id = "base"
    set_stamp(message.header.stamp, 5_000_000_007)
    decoded = wire_format.decode_joint_state(serialize_message(message), NAMES, (2, 2, 2))
    assert decoded == (5_000_000_007, (1.0, 2.0, 3.0), (4.0,), ())


@pytest.mark.parametrize("law", ["pd", "hinf", "smc", "observer", "hinf_paper", "x", "a_rather_longer_law_name"])
def test_command_round_trips_through_rclpy(law):
    for stamp in stamps(5):
        command, reference, period = values(3)
        saturated = rng.random() < 0.5
        data = wire_format.encode_command(stamp, command, reference, law, period, saturated)
        message = deserialize_message(data, ActuatorCommand)
        assert (time_of(message.header.stamp), message.command, message.reference, message.law,
                message.sample_period, message.saturated) == (stamp, command, reference, law, period, saturated)
        assert wire_format.decode_command(serialize_message(message)) == (stamp, command, reference, law, period,
                                                                          saturated)


def test_pwm_adc_and_clock_round_trip_through_rclpy():
    for stamp in stamps():
        counts, duty, delay = rng.randrange(4096), rng.random(), rng.uniform(0, 2e-4)
        sign, sampled = rng.random() < 0.5, rng.random() < 0.5
        message = deserialize_message(wire_format.encode_pwm(stamp, counts, duty, sign, delay, sampled), PwmCommand)
        assert (time_of(message.header.stamp), message.dac_counts, message.duty, message.sign, message.delay,
                message.sampled) == (stamp, counts, duty, sign, delay, sampled)
        assert wire_format.decode_pwm(serialize_message(message)) == (stamp, counts, duty, sign, delay, sampled)
        motor, load = rng.randrange(16384), rng.randrange(16384)
        adc = deserialize_message(wire_format.encode_adc(stamp, motor, load), AdcSample)
        assert (time_of(adc.header.stamp), adc.motor_counts, adc.load_counts) == (stamp, motor, load)
        assert wire_format.decode_adc(serialize_message(adc)) == (stamp, motor, load)
        clock = deserialize_message(wire_format.encode_clock(stamp), Clock)
        assert time_of(clock.clock) == stamp and wire_format.decode_clock(serialize_message(clock)) == stamp


def test_encoding_is_deterministic_with_zero_padding():
    """Equal values give equal bytes (rclpy's serializer leaves its padding undefined)."""
    first = wire_format.encode_pwm(3, 2048, 0.5, True, 1e-5, False)
    assert first == wire_format.encode_pwm(3, 2048, 0.5, True, 1e-5, False)
    # PwmCommand: stamp 8, frame_id 5, pad 1, uint16 at 14, pad to 16, duty, sign at 24, pad to 32, delay, sampled
    assert first[4 + 13] == 0 and first[4 + 25:4 + 32] == bytes(7)
    # the payload ends padded to 4 bytes, as Fast DDS sends it to another process
    assert len(first) == 48 and first[45:] == bytes(3)
    for data in (wire_format.encode_adc(1, 2, 3), wire_format.encode_command(1, 0.0, 0.0, "pd", 2e-4, True),
                 wire_format.encode_joint_state(1, NAMES, (0.0, 1.0)), wire_format.encode_clock(5)):
        assert len(data) % 4 == 0


def test_zero_order_hold_of_a_first_order_lag_is_the_analytic_one():
    """x' = -w x + w u held over T: A_d = exp(-w T), B_d = 1 - exp(-w T)."""
    for w in (10.0, 1500.0, 15000.0):
        a_d, b_d = zero_order_hold(np.array([[-w]]), np.array([[w]]), 2e-4)
        assert a_d[0, 0] == pytest.approx(np.exp(-w * 2e-4), rel=1e-14)
        assert b_d[0, 0] == pytest.approx(-np.expm1(-w * 2e-4), rel=1e-14)


@pytest.mark.parametrize("order", [2, 3, 4])
def test_observer_filter_discretization_matches_scipy(order):
    scipy_signal = pytest.importorskip("scipy.signal")
    for cutoff in (300.0, 1500.0, 6000.0):
        continuous = observer_filter(order, cutoff, 3.4)
        reference = scipy_signal.cont2discrete(continuous, 2e-4, method="zoh")
        a_d, b_d = zero_order_hold(continuous[0], continuous[1], 2e-4)
        assert np.allclose(a_d, reference[0], rtol=1e-9, atol=1e-12 * np.abs(reference[0]).max())
        assert np.allclose(b_d, reference[1], rtol=1e-9, atol=1e-12 * np.abs(reference[1]).max())
        numerator, denominator = [cutoff ** order, 0.0, 0.0], np.poly(np.full(order, -cutoff))
        for ours, theirs in zip(controllable_form(numerator, denominator), scipy_signal.tf2ss(numerator, denominator)):
            assert np.array_equal(ours, theirs)


def test_run_log_trace_equals_the_trace_of_the_messages():
    """RunLog's compact columns give the same Trace, laws and dashboard messages as the plain
    tuples and dicts of Trace.from_messages (an independent, straightforward implementation)."""
    from wire_core.simulation import RunLog, Trace
    log, states, commands, pwm = RunLog(), [], {}, {}
    for tick in range(300):
        stamp = tick * 200_000
        state = (stamp, tuple(values(2)), tuple(values(2)), tuple(values(2)))
        log.add_state(*state)
        states.append(state)
        if tick % 5 == 2 and tick < 280:           # samples every 5 ticks, none at the start or end
            law = "pd" if tick < 150 else "hinf"
            output = (*values(2), law)
            log.add_command(stamp, *output)
            commands[stamp] = output
        log.add_pwm(stamp, rng.random(), rng.random() < 0.5)
        pwm[stamp] = (log.duties[-1], bool(log.signs[-1]))
    expected, got = Trace.from_messages(states, commands), log.trace()
    for name in ("time", "motor_position", "load_angle", "motor_velocity", "load_rate", "motor_force",
                 "load_torque", "reference", "command"):
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name
    held, laws = "", []
    for stamp, *_ in states:
        held = commands.get(stamp, (0, 0, held))[2]
        laws.append(held)
    assert log.law_per_tick() == laws
    from wire_bringup.dashboard import ticks_from_log
    held = (0.0, 0.0, "")
    for stamp, *_ in states[:100]:
        held = commands.get(stamp, held)
    ticks, rows = ticks_from_log(log, 100, 5e-3, held), []
    for stamp, positions, _, efforts in states[100:]:
        held = commands.get(stamp, held)
        duty, sign = pwm.get(stamp, (0.0, True))
        rows.append((stamp * 1e-9, held[0], positions[1], positions[0], positions[1] * 5e-3, efforts[1] / 5e-3,
                     held[1], duty, float(sign), held[2]))
    columns = list(zip(*rows))
    for name, column in zip(("time", "reference", "output", "motor_position", "load_position", "wire_force",
                             "command", "duty", "sign"), columns):
        assert np.array_equal(getattr(ticks, name), np.array(column)), name
    assert ticks.laws == list(columns[-1])
    assert log.nbytes < 120 * len(log)
