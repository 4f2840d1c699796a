"""Each lockstep node's tick in one compiled call: the input message's bytes in, the outputs' bytes out.

Per tick a node takes one message, computes and publishes one or two. Done in the interpreter,
that is a few dozen Python calls a message (decode, checks, the plant step or the law, encode);
here it is one call of a numba kernel, over the core's own state arrays (``WirePlant.io``,
``Dsp.counts``, ``Controller.io``, the law's state) and the same compiled functions the
interpreted path and the offline loops use (``plant_step``, ``adc_counts``, ``dac_code``,
``law_output``, ``law_advance``, ``reference_value``), so both paths give the same samples to the
bit and either can take any tick. Each kernel returns what happened:

- ``DONE``: the tick is computed and its outputs are in the node's buffers (``cdr.FixedMessage``);
- ``FOREIGN``: the input's stamp is off this run's timeline (another graph's message): nothing changed;
- ``INTERPRETED``: a tick the kernel does not take (a message of another shape, a value the
  interpreted path refuses in words, a diagnostics report due, a first sample or a law switch):
  nothing changed, and the node runs the tick through the core's Python objects;
- ``SAMPLED`` / ``HELD`` (the bridge's state): the DSP sampled (ADC sample and measurement out),
  or held its output (PWM out);
- ``ZENO`` (the plant): Zeno-like switching, the run fails as ``WirePlant.step`` says.

Faults, SIL and plug-in laws in Python take the interpreted path on every tick; the sensors'
imperfections (noise, offset, gain, low-frequency noise, outliers) are in the bridge's kernel, by the
same ``sensor_reading`` and from the same blocks of draws as the interpreted path (``Dsp.sensor_code``).
"""

import math

from .jit import njit
import numpy as np

from .cdr import BILLION, get_f64, get_i32, get_stamp, get_u, matches, put_f64, put_stamp, put_u
from .dsp import dac_code, pwm_command, read_code, takes_draws
from .laws.base import law_advance, law_output
from .plant import MAX_EVENTS_PER_SUBSTEP, actuator_force, plant_step, wire_force
from .reference import reference_value

DONE, FOREIGN, INTERPRETED, SAMPLED, HELD, ZENO = range(6)

# WirePlant.io
MOTOR_POSITION, MOTOR_VELOCITY, LOAD_POSITION, LOAD_VELOCITY, APPLIED = range(5)
# Dsp.counts
NEXT_SAMPLE, HELD_CODE, HELD_DELAYED, NEXT_STATE, PENDING, SAMPLES, MOTOR_DRAW, LOAD_DRAW = range(8)
# Controller.io (float64) and Controller.counts (int64)
OFFSET, OFFSET_DECAY, LAST_COMMAND, NEXT_SWITCH, LIMIT, FREQUENCY, AMPLITUDE, REFERENCE_OFFSET = range(8)
CONTROLLER_SAMPLES, LAST_SAMPLE, SHAPE = range(3)


@njit(cache=True)
def plant_encode(io, ticks, p, tick_ns, k_t, state, state_at, clock, clock_at, scratch):
    """/clock and wire/joint_states at t = ticks * tick: positions (y_m, k_t y_p), velocities
    (v_m, k_t v_p), efforts (F_motor of the applied command, F_w / k_t) (simulation.joint_state)."""
    now = ticks * tick_ns
    put_stamp(clock, clock_at, now)
    put_stamp(state, state_at, now)
    x = (io[0], io[1], io[2], io[3])
    put_f64(state, state_at[2], x[0], scratch)
    put_f64(state, state_at[3], x[2] * k_t, scratch)
    put_f64(state, state_at[4], x[1], scratch)
    put_f64(state, state_at[5], x[3] * k_t, scratch)
    put_f64(state, state_at[6], actuator_force(io[APPLIED], p), scratch)
    put_f64(state, state_at[7], wire_force(x, p) / k_t, scratch)


@njit(cache=True)
def plant_node_tick(pwm, pwm_template, pwm_constant, pwm_at, pwm_unpadded, io, counts, vector, tables, delays,
               tick, tick_ns, substeps, max_events, k_t, state, state_at, clock, clock_at, scratch):
    """The plant's tick on dsp/pwm: check its stamp (this tick's), step ``WirePlant.step`` with
    its command (+duty with SIGN, else -duty) switching in at its delay (``tables[i]`` for
    ``delays[i]``), encode the next tick's /clock and state (``plant_encode``)."""
    if not matches(pwm, pwm_template, pwm_constant, pwm_unpadded):
        return INTERPRETED
    if get_stamp(pwm, pwm_at) != counts[0] * tick_ns:
        return FOREIGN
    duty = get_f64(pwm, pwm_at[3], scratch)
    command = duty if pwm[pwm_at[4]] != 0 else -duty
    delay = get_f64(pwm, pwm_at[5], scratch)
    previous = io[APPLIED]
    if not (math.isfinite(command) and math.isfinite(previous) and 0.0 <= delay <= tick):
        return INTERPRETED
    if delay == delays[0]:
        table = tables[0]
    elif delay == delays[1]:
        table = tables[1]
    else:
        return INTERPRETED
    p = (vector[0], vector[1], vector[2], vector[3], vector[4], vector[5], vector[6], vector[7], vector[8],
         vector[9])
    if not plant_step(io, actuator_force(command, p), actuator_force(previous, p), delay, tick, substeps, p, table,
                      max_events):
        return ZENO
    io[APPLIED] = command
    counts[0] += 1
    plant_encode(io, counts[0], p, tick_ns, k_t, state, state_at, clock, clock_at, scratch)
    return DONE


@njit(cache=True)
def encode_pwm(pwm, pwm_at, stamp, code, dac_zero, delay, sampled, scratch):
    """dsp/pwm of a DAC code: duty |u| and SIGN (u >= 0) of ``pwm_command``, its delay, sampled."""
    command = pwm_command(code, dac_zero)
    put_stamp(pwm, pwm_at, stamp)
    put_u(pwm, pwm_at[2], 2, code)
    put_f64(pwm, pwm_at[3], abs(command), scratch)
    pwm[pwm_at[4]] = code >= dac_zero
    put_f64(pwm, pwm_at[5], delay, scratch)
    pwm[pwm_at[6]] = sampled


@njit(cache=True)
def bridge_state_tick(data, template, constant, at, unpadded, counts, channels, codes, imperfections, drift_state,
                      draws, tick_ns, ticks_per_report, dac_zero, adc, adc_at, measured, measured_at, pwm, pwm_at,
                      scratch):
    """The bridge on wire/joint_states: check its stamp (the next tick's); between samples the
    DAC held (dsp/pwm, delay 0: ``Dsp.hold``), on a sample tick both positions as their sensors
    read them (``sensor_reading`` of ``imperfections``, ``drift_state``, ``draws``: ``Dsp.sensor_code``)
    through their ADC channels (``channels``: resolution and lsb, ``codes``: zero and top code, of
    the motor's then the load's) into dsp/adc and dsp/measured_joint_states (``Dsp.sample``), the
    sample then ``PENDING``. A tick with a diagnostics report, or a sample whose draws are used up
    (``Dsp.next_draws`` refills them), is left to the interpreter."""
    if not matches(data, template, constant, unpadded):
        return INTERPRETED
    now = get_stamp(data, at)
    if now != counts[NEXT_STATE]:
        return FOREIGN
    tick_index = now // tick_ns
    if tick_index % ticks_per_report == 0:
        return INTERPRETED
    sampling = tick_index >= counts[NEXT_SAMPLE]
    if sampling and ((takes_draws(imperfections[0]) and counts[MOTOR_DRAW] >= draws.shape[2])
                     or (takes_draws(imperfections[1]) and counts[LOAD_DRAW] >= draws.shape[2])):
        return INTERPRETED
    counts[NEXT_STATE] += tick_ns
    if not sampling:
        encode_pwm(pwm, pwm_at, now, counts[HELD_CODE], dac_zero, 0.0, False, scratch)
        return HELD
    motor = read_code(get_f64(data, at[2], scratch), 0, imperfections, drift_state, draws, counts, channels, codes)
    load = read_code(get_f64(data, at[3], scratch), 1, imperfections, drift_state, draws, counts, channels, codes)
    put_stamp(adc, adc_at, now)
    put_u(adc, adc_at[2], 2, motor)
    put_u(adc, adc_at[3], 2, load)
    put_stamp(measured, measured_at, now)
    put_f64(measured, measured_at[2], (motor - codes[0]) * channels[1], scratch)
    put_f64(measured, measured_at[3], (load - codes[2]) * channels[3], scratch)
    counts[PENDING] = now
    return SAMPLED


@njit(cache=True)
def command_fields(data, scratch):
    """(ok, stamp ns, command, sample_period) of an ActuatorCommand with an empty frame_id and a
    law name of any length (CDR: the name's length at 36, its bytes and NUL from 40, then
    sample_period aligned to 8 and saturated); ok False for any other shape."""
    size = len(data)
    if size < 45 or data[0] != 0 or data[1] != 1 or data[2] != 0 or data[3] != 0 or get_u(data, 12, 4) != 1:
        return False, 0, 0.0, 0.0
    name = get_u(data, 36, 4)
    end = 40 + name                        # after the NUL
    period_at = end + (-(end - 4)) % 8
    unpadded = period_at + 9                 # after saturated
    if name < 1 or (size != unpadded and size != unpadded + (-(unpadded - 4)) % 4):
        return False, 0, 0.0, 0.0
    if data[16] != 0 or data[end - 1] != 0:
        return False, 0, 0.0, 0.0
    stamp = get_i32(data, 4) * BILLION + get_u(data, 8, 4)
    return True, stamp, get_f64(data, 20, scratch), get_f64(data, period_at, scratch)


@njit(cache=True)
def bridge_command_tick(data, counts, tick, dac_zero, dac_top, output_delay, pwm, pwm_at, periods, scratch):
    """The bridge on controller/command for the pending sample: the DAC code of the command, held
    from ``output_delay`` on until the next sample, its sample_period after this one (``Dsp.write``
    without faults), into dsp/pwm; the command's sample_period kept in ``periods[0]``. A command
    for another sample, or one whose sample_period the interpreter refuses in words (no whole
    number of ticks), is left to the interpreter."""
    ok, stamp, command, period = command_fields(data, scratch)
    if not ok or stamp != counts[PENDING]:
        return INTERPRETED
    ratio = period / tick
    if not (period > 0.0 and math.isfinite(ratio)):
        return INTERPRETED
    whole = round(ratio)
    if whole < 1 or abs(ratio - whole) > 1e-9 * max(1.0, ratio):
        return INTERPRETED
    code = dac_code(command, dac_zero, dac_top)
    counts[PENDING] = -1
    counts[SAMPLES] += 1
    counts[NEXT_SAMPLE] += whole
    counts[HELD_CODE] = code
    counts[HELD_DELAYED] = 1
    periods[0] = period
    encode_pwm(pwm, pwm_at, stamp, code, dac_zero, output_delay, True, scratch)
    return DONE


@njit(cache=True)
def controller_tick(data, template, constant, at, unpadded, io, counts, A, B, C, D, F, G, S, T, eta, phi, hold, delta,
                    x, previous, w, sample_period, command_message, command_at, scratch):
    """The controller on dsp/measured_joint_states, a steady sample of a LawForm law (no switch
    due, the law active since an earlier sample): u = law(r(t), y_m, y) (``law_output``, x
    advanced by ``law_advance``), the bumpless offset decayed, u + offset saturated to +-limit,
    the state redone with the command applied (``Controller.sample``), into controller/command."""
    if not matches(data, template, constant, unpadded):
        return INTERPRETED
    now_ns = get_stamp(data, at)
    if now_ns <= counts[LAST_SAMPLE]:
        return FOREIGN
    now = now_ns * 1e-9
    if now >= io[NEXT_SWITCH]:
        return INTERPRETED
    target = reference_value(counts[SHAPE], io[FREQUENCY], io[AMPLITUDE], io[REFERENCE_OFFSET], now)
    w[0], w[1], w[2] = target, get_f64(data, at[2], scratch), get_f64(data, at[3], scratch)
    u = law_output(C, D, S, T, eta, phi, x, w)
    if not math.isfinite(u):
        return INTERPRETED
    counts[LAST_SAMPLE] = now_ns
    previous[:] = x
    law_advance(A, B, F, G, hold, delta, previous, w, u, u, x)
    offset = io[OFFSET] * io[OFFSET_DECAY]
    io[OFFSET] = offset
    wanted = u + offset
    limit = io[LIMIT]
    command = min(max(wanted, -limit), limit)
    applied = command - offset
    if applied != u:
        law_advance(A, B, F, G, hold, delta, previous, w, u, applied, x)
    io[LAST_COMMAND] = command
    counts[CONTROLLER_SAMPLES] += 1
    put_stamp(command_message, command_at, now_ns)
    put_f64(command_message, command_at[2], command, scratch)
    put_f64(command_message, command_at[3], target, scratch)
    put_f64(command_message, command_at[4], sample_period, scratch)
    command_message[command_at[5]] = command != wanted
    return DONE


def _warm_up_buffers():
    """A message of no known shape and scratch buffers: a kernel called on them computes nothing."""
    data, scratch, buffer, at = bytes(64), np.zeros(8, np.uint8), np.zeros(64, np.uint8), np.zeros(8, np.int64)
    return data, (buffer, np.zeros(64, np.bool_), at, 64), scratch, buffer, at


def warm_up_plant(plant) -> None:
    """The plant node's kernels once, with the argument types of its calls (``kernels.load_kernels``)."""
    data, shape, scratch, buffer, at = _warm_up_buffers()
    outputs = (buffer, at, buffer.copy(), at, scratch)
    plant_encode(plant.io, plant.counts[0], plant.vector, 200_000, 1.0, *outputs)
    plant_node_tick(data, *shape, plant.io, plant.counts, plant.vector, plant.table_pair, plant.pair_delays,
                    plant.tick, 200_000, plant.substeps, MAX_EVENTS_PER_SUBSTEP, 1.0, *outputs)


def warm_up_bridge(dsp) -> None:
    """The bridge node's kernels once, as ``warm_up_plant``."""
    data, shape, scratch, buffer, at = _warm_up_buffers()
    bridge_state_tick(data, *shape, dsp.counts, *dsp.kernel_arguments(), 200_000, 500, 2048, buffer, at, buffer, at,
                      buffer, at, scratch)
    bridge_command_tick(data, dsp.counts, 2e-4, 2048, 4095, 1e-5, buffer, at, np.zeros(1), scratch)


def warm_up_controller(controller) -> None:
    """The controller node's kernel once (a controller that has sampled), as ``warm_up_plant``."""
    data, shape, scratch, buffer, at = _warm_up_buffers()
    controller_tick(data, *shape, controller.io, controller.counts, *controller.steady(), buffer, at, scratch)
