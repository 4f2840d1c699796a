"""Tracking metrics of a run: overshoot, settling time, steady-state error, RMS error."""

import math

import numpy as np

from .reference import Reference

SETTLING_BAND = 0.02       # fraction of the step size
STEADY_STATE_TAIL = 0.1    # fraction of each plateau averaged for the steady-state error


def tracking_metrics(time, reference_signal, output, reference: Reference) -> dict:
    """Metrics of output (rad) against reference_signal (rad), both sampled at ``time`` (s).

    Square and step: per plateau of ``reference``, overshoot = peak beyond the level in
    the step's direction / step size (%), settling = time to stay within 2 % of the step,
    steady-state error = mean |r - y| over the plateau's last 10 %; the worst overshoot
    and settling time and the mean steady-state error are reported. Sine: steady-state
    error = peak |r - y| over the last period; overshoot and settling do not apply.
    A plateau shorter than its tail's 10 % (a wave near the Nyquist frequency) uses its last
    sample; a plateau no sample falls in is skipped; no sample at all gives no metric (None).
    """
    time, reference_signal, output = (np.asarray(a, dtype=float) for a in (time, reference_signal, output))
    if len(time) == 0:
        return dict.fromkeys(("rms_error", "max_abs_error", "overshoot_percent", "settling_time",
                              "steady_state_error"))
    error = reference_signal - output
    duration = float(time[-1] - time[0]) + (float(time[1] - time[0]) if len(time) > 1 else 0.0)
    result = {"rms_error": float(np.sqrt(np.mean(error ** 2))),
              "max_abs_error": float(np.max(np.abs(error)))}
    plateaus = reference.plateaus(duration)
    if not plateaus:
        tail = time >= time[-1] - 1.0 / reference.frequency
        result.update(overshoot_percent=None, settling_time=None,
                      steady_state_error=float(np.max(np.abs(error[tail]))))
        return result
    overshoots, settlings, steady = [], [], []
    previous_level = float(output[0])
    for start, end, level in plateaus:
        first, stop = np.searchsorted(time, (start, end))   # the samples start <= t < end
        step = level - previous_level
        previous_level = level
        if first == stop or step == 0.0:
            continue
        t, y = time[first:stop], output[first:stop]
        overshoots.append(100.0 * max(0.0, float(np.max((y - level) * math.copysign(1.0, step)))) / abs(step))
        outside = np.nonzero(np.abs(y - level) > SETTLING_BAND * abs(step))[0]
        if len(outside) == 0:
            settlings.append(0.0)
        elif outside[-1] + 1 < len(t):
            settlings.append(float(t[outside[-1] + 1] - start))
        else:
            settlings.append(math.inf)
        tail = np.searchsorted(t, min(t[-1], end - STEADY_STATE_TAIL * (end - start)))
        steady.append(float(np.mean(np.abs(level - y[tail:]))))
    settling = max(settlings) if settlings else None
    result.update(overshoot_percent=max(overshoots) if overshoots else None,
                  settling_time=None if settling is None or math.isinf(settling) else settling,
                  steady_state_error=float(np.mean(steady)) if steady else None)
    return result
