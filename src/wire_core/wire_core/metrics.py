"""Tracking metrics of a run: overshoot, settling time, steady-state error, RMS error."""

import math

import numpy as np


SETTLING_BAND = 0.02       # fraction of the step size
STEADY_STATE_TAIL = 0.1    # fraction of each plateau averaged for the steady-state error


SQUARES_BLOCK = 1 << 16    # samples summed together for the RMS error (the same figure however a run is given)
NO_METRIC = dict.fromkeys(("rms_error", "max_abs_error", "overshoot_percent", "settling_time", "steady_state_error"))


def tracking_metrics(time, reference_signal, output, reference) -> dict:
    """Metrics of output (rad) against reference_signal (rad), both sampled at ``time`` (s).

    Square and step: per plateau of ``reference``, overshoot = peak beyond the level in
    the step's direction / step size (%), settling = time to stay within 2 % of the step,
    steady-state error = mean |r - y| over the plateau's last 10 %; the worst overshoot
    and settling time and the mean steady-state error are reported. Sine: steady-state
    error = peak |r - y| over the last period; overshoot and settling do not apply.
    A plateau shorter than its tail's 10 % (a wave near the Nyquist frequency) uses its last
    sample; a plateau no sample falls in is skipped; no sample at all gives no metric (None).
    ``reference``: a Reference, or a recorded one (``recorded_run.RecordedReference``: its
    plateaus are its stretches of equal values, as ``TrackingMetrics`` reads them block by block).
    """
    time, reference_signal, output = (np.asarray(a, dtype=float) for a in (time, reference_signal, output))
    if len(time) == 0:
        return dict(NO_METRIC)
    if hasattr(reference, "values"):   # a recorded reference: the streaming form, given the whole run at once
        metrics = TrackingMetrics(reference.sine, reference.frequency)
        metrics.add(time, reference_signal, output, reference.values[:len(time)])
        return metrics.result()
    error = reference_signal - output
    duration = float(time[-1] - time[0]) + (float(time[1] - time[0]) if len(time) > 1 else 0.0)
    result = {"rms_error": _rms(error), "max_abs_error": float(np.max(np.abs(error)))}
    plateaus = reference.plateaus(duration)
    if not plateaus:
        tail = time >= time[-1] - 1.0 / reference.frequency
        result.update(overshoot_percent=None, settling_time=None,
                      steady_state_error=float(np.max(np.abs(error[tail]))))
        return result
    figures = []
    previous_level = float(output[0])
    for start, end, level in plateaus:
        first, stop = np.searchsorted(time, (start, end))   # the samples start <= t < end
        figures.append(plateau_figures(time[first:stop], output[first:stop], start, end, level, previous_level))
        previous_level = level
    return {**result, **_summary(figures)}


def _rms(error: np.ndarray) -> float:
    squares = [float(np.sum(error[start:start + SQUARES_BLOCK] ** 2)) for start in range(0, len(error), SQUARES_BLOCK)]
    return math.sqrt(sum(squares) / len(error))


def plateau_figures(t, y, start: float, end: float, level: float, previous_level: float):
    """(overshoot %, settling time, steady-state error) of the samples ``t``, ``y`` of one plateau
    [start, end) at ``level`` after one at ``previous_level``; None when it has no sample or no step."""
    step = level - previous_level
    if len(t) == 0 or step == 0.0:
        return None
    overshoot = 100.0 * max(0.0, float(np.max((y - level) * math.copysign(1.0, step)))) / abs(step)
    outside = np.nonzero(np.abs(y - level) > SETTLING_BAND * abs(step))[0]
    if len(outside) == 0:
        settling = 0.0
    elif outside[-1] + 1 < len(t):
        settling = float(t[outside[-1] + 1] - start)
    else:
        settling = math.inf
    tail = np.searchsorted(t, min(t[-1], end - STEADY_STATE_TAIL * (end - start)))
    return overshoot, settling, float(np.mean(np.abs(level - y[tail:])))


def _summary(figures: list) -> dict:
    """The worst overshoot and settling time and the mean steady-state error of the plateaus'."""
    figures = [entry for entry in figures if entry is not None]
    overshoots, settlings, steady = ([entry[index] for entry in figures] for index in range(3))
    settling = max(settlings) if settlings else None
    return {"overshoot_percent": max(overshoots) if overshoots else None,
            "settling_time": None if settling is None or math.isinf(settling) else settling,
            "steady_state_error": float(np.mean(steady)) if steady else None}


class TrackingMetrics:
    """``tracking_metrics`` of a run against its recorded reference, given in order a block at a
    time (``add``: the samples' time, reference, output and the recorded reference's values, whose
    stretches of equal values are the plateaus), then ``result``: the same figures to the bit, in
    memory bounded by the longest plateau (a square's half period) and, for a wave without
    plateaus (``sine``: a sine or a triangle), by its longest period. ``frequency`` (Hz) is the
    wave's; ``wave(sine, frequency)`` tells a change during the run (from the next block on)."""

    def __init__(self, sine: bool, frequency: float):
        self.sine, self.frequency, self.window = sine, frequency, 1.0 / frequency
        self.count, self.squares, self.pending_squares, self.max_abs = 0, [], [], 0.0
        self.first_time = self.second_time = self.last_time = None
        self.figures, self.previous_level = [], None
        self.plateau = None             # (start, level, [t blocks], [y blocks]) of the plateau going on
        self.tail = (np.zeros(0), np.zeros(0))   # (t, |r - y|) of the last ``window`` s

    def wave(self, sine: bool, frequency: float) -> None:
        self.sine = self.sine or sine
        self.frequency = frequency
        self.window = max(self.window, 1.0 / frequency)

    def add(self, time, reference_signal, output, levels) -> None:
        time, output, levels = (np.asarray(a, dtype=float) for a in (time, output, levels))
        if not len(time):
            return
        error = np.asarray(reference_signal, dtype=float) - output
        if self.first_time is None:
            self.first_time, self.previous_level = float(time[0]), float(output[0])
        if self.second_time is None:
            self.second_time = float(time[1]) if len(time) > 1 else (float(time[0]) if self.count else None)
        self.count += len(time)
        self.last_time = float(time[-1])
        self.max_abs = max(self.max_abs, float(np.max(np.abs(error))))
        self._squares(error)
        t, magnitude = np.concatenate([self.tail[0], time]), np.concatenate([self.tail[1], np.abs(error)])
        keep = np.searchsorted(t, t[-1] - self.window)
        self.tail = (t[keep:], magnitude[keep:])
        if not self.sine:
            self._plateaus(time, output, levels)

    def _squares(self, error) -> None:
        """The squared errors summed SQUARES_BLOCK samples at a time, counted from the first."""
        pending = np.concatenate([*self.pending_squares, error])
        whole = len(pending) - len(pending) % SQUARES_BLOCK
        self.squares += [float(np.sum(pending[start:start + SQUARES_BLOCK] ** 2))
                         for start in range(0, whole, SQUARES_BLOCK)]
        self.pending_squares = [pending[whole:]]

    def _plateaus(self, time, output, levels) -> None:
        edges = np.flatnonzero(np.diff(levels)) + 1
        if self.plateau is None or levels[0] != self.plateau[1]:
            edges = np.concatenate([[0], edges])
        else:
            self.plateau[2].append(time[:edges[0] if len(edges) else None])
            self.plateau[3].append(output[:edges[0] if len(edges) else None])
        for number, edge in enumerate(edges.tolist()):   # a plateau starts at its first tick's time
            stop = edges[number + 1] if number + 1 < len(edges) else None
            self._close(float(time[edge]))
            self.plateau = (float(time[edge]), float(levels[edge]), [time[edge:stop]], [output[edge:stop]])

    def _close(self, end: float) -> None:
        if self.plateau is None:
            return
        start, level, times, outputs = self.plateau
        t = np.concatenate(times)
        inside = np.searchsorted(t, end)          # its samples start <= t < end
        self.figures.append(plateau_figures(t[:inside], np.concatenate(outputs)[:inside], start, end, level,
                                            self.previous_level))
        self.previous_level = level
        self.plateau = None

    def result(self) -> dict:
        if not self.count:
            return dict(NO_METRIC)
        pending = np.concatenate(self.pending_squares)
        squares = self.squares + ([float(np.sum(pending ** 2))] if len(pending) else [])
        result = {"rms_error": math.sqrt(sum(squares) / self.count), "max_abs_error": self.max_abs}
        if self.sine:
            t, magnitude = self.tail
            return {**result, "overshoot_percent": None, "settling_time": None,
                    "steady_state_error": float(np.max(magnitude[t >= t[-1] - 1.0 / self.frequency]))}
        duration = self.last_time - self.first_time + ((self.second_time - self.first_time)
                                                       if self.second_time is not None else 0.0)
        self._close(duration)
        return {**result, **_summary(self.figures)}
