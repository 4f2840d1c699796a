"""Nonparametric: the frequency response of a record, with the excitation as instrument."""

import math

import numpy as np

from ..excitation import Chirp, Multisine, Prbs
from ..validation import non_negative, positive
from .record import Recording, _fail
from .results import FrequencyResponse

__all__ = ["frequency_response", "excitation_response"]


def frequency_response(recording: Recording, band: tuple[float, float], segment: float,
                       window: str = "hann", skip: float = 0.0, lines=None, keep=None) -> FrequencyResponse:
    """Welch-averaged response over segments of ``segment`` s after ``skip`` s (only segments
    whose samples are all in ``keep``, a mask, when given).

    Closed loop, u = r - K y and y = G u + v (v: sensor quantization, friction, backlash, any
    output disturbance, all seen at the output): u = S r - K S v, y = G S r + S v. Averaged
    cross-spectra give H1 = S_uy / S_uu = (G Phi_r - K* Phi_v) / (Phi_r + |K|^2 Phi_v): unbiased
    only if nothing disturbs the loop (Phi_v = 0), pulled towards -1/K where v dominates. With the
    excitation r as instrument, S_ry / S_ru = G S Phi_r / (S Phi_r) = G for any v uncorrelated
    with r. So ``recording.excitation`` is used when present; without it the estimate is H1 and
    holds for an open-loop record only.

    window "hann" (50 % overlap) for any excitation, or "boxcar" (no overlap) with segments of
    whole periods of a periodic excitation (``lines``: its frequencies): then the averages are the
    periodic estimator, with no leakage. With boxcar a position's spectrum is that of its
    differences divided by (e^{jwT} - 1): the same where the position is periodic, and free of
    the leakage of its drift over the segment (the plant integrates). The coherence is that of
    the estimate: (1 - g^2)/g^2 = (1 - g_ry^2)/g_ry^2 + (1 - g_ru^2)/g_ru^2; the variance
    |G|^2 (1 - g^2) / (g^2 n) for n averages.
    """
    period = recording.sample_period
    size = round(positive("identification: segment", segment) / period)
    first = round(non_negative("identification: skip", skip) / period)
    if window not in ("hann", "boxcar"):
        _fail(f"window: must be hann or boxcar (got {window!r})")
    hop = size if window == "boxcar" else size // 2
    starts = np.arange(first, len(recording.time) - size + 1, hop)
    if keep is not None:
        kept = np.concatenate([[0], np.cumsum(np.asarray(keep, dtype=bool))])
        starts = starts[kept[starts + size] - kept[starts] == size]
    count = len(starts)
    if count < 2:
        _fail(f"record too short: {recording.duration:g} s holds {count} usable segment(s) of {segment:g} s "
              f"after the first {skip:g} s; need at least 2 (the lowest frequency asked sets the segment)")
    if lines is None:
        bins = np.fft.rfftfreq(size, period)
        selected = np.nonzero((bins >= band[0]) & (bins <= band[1]) & (bins > 0))[0]
    else:
        selected = np.rint(np.asarray(lines) * size * period).astype(int)
        if np.any(np.abs(selected - np.asarray(lines) * size * period) > 1e-6) or window != "boxcar":
            _fail(f"segment: {segment:g} s must hold a whole number of periods of every line, with window boxcar")
    if not selected.size:
        _fail(f"band: no frequency of {band[0]:g} .. {band[1]:g} Hz in segments of {segment:g} s")
    taper = np.hanning(size) if window == "hann" else np.ones(size)
    index = starts[:, None] + np.arange(size)
    turn = np.exp(2j * math.pi * selected / size)

    def spectra(signal, drifts=False):
        if drifts and window == "boxcar":
            following = signal[np.minimum(index + 1, len(signal) - 1)]
            if index[-1, -1] + 1 == len(signal):    # no sample after the last segment: periodic
                following[-1, -1] = signal[index[-1, 0]]
            steps = following - signal[index]
            return np.fft.rfft(steps, axis=1)[:, selected] / (turn - 1.0)
        segments = signal[index]
        return np.fft.rfft((segments - segments.mean(axis=1, keepdims=True)) * taper, axis=1)[:, selected]

    instrument = recording.excitation if recording.excitation is not None else recording.command
    I, U = spectra(instrument), spectra(recording.command)
    s_ii = np.mean(np.abs(I) ** 2, axis=0)
    s_uu = np.mean(np.abs(U) ** 2, axis=0)
    s_iu = np.mean(U * I.conj(), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g_iu = np.abs(s_iu) ** 2 / (s_ii * s_uu)
    frequency = selected / (size * period)
    omega = 2.0 * math.pi * frequency
    # the DAC's zero-order hold, its output delayed by command_delay
    hold = (np.exp(-1j * omega * recording.command_delay) * (1.0 - np.exp(-1j * omega * period))
            / (1j * omega * period))

    def channel(position):
        Y = spectra(position, drifts=True)
        s_yy = np.mean(np.abs(Y) ** 2, axis=0)
        s_iy = np.mean(Y * I.conj(), axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            g_iy = np.abs(s_iy) ** 2 / (s_ii * s_yy)
            odds = (1.0 - g_iy) / g_iy + (1.0 - g_iu) / g_iu      # (1 - g^2) / g^2
            response = s_iy / s_iu / hold
        odds = np.nan_to_num(odds, nan=np.inf, posinf=np.inf)
        coherence = 1.0 / (1.0 + odds)
        return response, coherence, np.abs(response) ** 2 * odds / count

    motor, motor_coherence, motor_variance = channel(recording.motor_position)
    output, output_coherence, output_variance = channel(recording.load_position)
    estimator = (("periodic" if window == "boxcar" else "Welch") + (", excitation as instrument: S_ry/S_ru"
                 if recording.excitation is not None else ", H1: S_uy/S_uu (open loop only)"))
    return FrequencyResponse(frequency, motor, output, motor_coherence, output_coherence,
                             motor_variance, output_variance, count, estimator)


def excitation_response(recording: Recording, signal, skip_periods: int = 1, keep=None) -> FrequencyResponse:
    """The response for the excitation that made the record: a multisine or a PRBS by whole
    periods (the periodic estimator at its lines), a chirp by Welch over a quarter of the sweep;
    ``keep`` as for ``frequency_response``."""
    period = recording.sample_period
    band = signal.band(period)
    if isinstance(signal, Multisine):
        return frequency_response(recording, band, signal.period, "boxcar", skip_periods * signal.period,
                                  signal.lines, keep)
    if isinstance(signal, Prbs):
        length = signal.clock_divider * (2 ** signal.order - 1) * period
        return frequency_response(recording, band, length, "boxcar", skip_periods * length, keep=keep)
    if isinstance(signal, Chirp):
        return frequency_response(recording, band, signal.duration / 4.0, "hann", keep=keep)
    _fail(f"excitation: expected a Chirp, Multisine or Prbs (got {type(signal).__name__})")

