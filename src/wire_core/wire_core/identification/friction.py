"""Coulomb friction and backlash from the slow triangle test, and the steady parts of a sweep."""

import math

import numpy as np

from ..excitation import Triangle
from .record import FORCE_CONSTANT, Recording, _fail
from .results import FrictionBacklash

__all__ = ["sweep_windows", "friction_and_backlash", "steady_mask"]


def _sweeps(recording: Recording, triangle: Triangle) -> list[tuple[int, int]]:
    """(first, last) sample of each sweep of the motor from one turn to the next. The motor turns
    later than the reference: at the reference's turn its force falls below the friction, it
    sticks at its extremum until the loop error has changed sign. A sweep runs from leaving one
    extremum (in one half period of the triangle) to arriving at the next; an extremum at the end
    of the record is no turn."""
    half = 0.5 * triangle.period
    plateaus, start, rising = [], triangle.period / 4.0, True   # the reference rises first
    while start < recording.time[-1]:
        window = np.nonzero((recording.time >= start) & (recording.time < start + half))[0]
        position = recording.motor_position[window] * (1.0 if rising else -1.0)
        at = window[np.nonzero(position == position.max())[0]]
        if at[-1] < window[-1]:
            plateaus.append((int(at[0]), int(at[-1])))
        start, rising = start + half, not rising
    return [(leave, arrive) for (_, leave), (arrive, _) in zip(plateaus[:-1], plateaus[1:])]


def sweep_windows(recording: Recording, triangle: Triangle, settle: float = 0.2) -> list[np.ndarray]:
    """Sample indices of the steady part of each sweep (``_sweeps``): from ``settle`` of the
    triangle's half period after the motor turned (the wire crosses its backlash, the loop
    settles) to 5 % of it before the next turn. At least two, one each way."""
    half = 0.5 * triangle.period
    sweeps = _sweeps(recording, triangle)
    if len(sweeps) < 2:
        _fail(f"the record holds {len(sweeps)} sweep(s) between turns of the motor; need at "
              f"least 2, one each way: {triangle.period / 4 + 2 * half:g} s or more of this "
              f"{triangle.period:g} s triangle, plus the loop's lag at each turn")
    t, windows = recording.time, []
    for first, last in sweeps:
        window = np.arange(first, last + 1)
        window = window[(t[window] >= t[first] + settle * half) & (t[window] <= t[last] - 0.05 * half)]
        if len(window) < 2:
            _fail(f"the triangle's sweep from {t[first]:.3g} s to {t[last]:.3g} s is too short to settle")
        windows.append(window)
    return windows


def friction_and_backlash(recording: Recording, triangle: Triangle, motor_damping: float,
                          wire_stiffness: float, load_friction: float,
                          force_constant: float = FORCE_CONSTANT, settle: float = 0.2) -> FrictionBacklash:
    """From the steady part of each sweep of the motor (``sweep_windows``): the motor speed v
    (slope of y_m), the mean actuator force F = k_f u and the mean stretch y_m - y_p. At constant
    speed both masses slide and nothing accelerates, so (docs/plant-model.md)
        F = (F_c + F_cL) sign(v) + k_a v,     y_m - y_p = sign(v) (b/2 + F_cL / k_j)
    (the wire pulls the load against its bearing friction F_cL). Hence
        F_c = sign(v) F - k_a |v| - F_cL,  b = |stretch_up - stretch_down| - 2 F_cL / k_j,
    with k_a, k_j and F_cL from the dynamic fit. Standard errors: spread over sweeps / sqrt(n).
    """
    windows = sweep_windows(recording, triangle, settle)
    t = recording.time
    speeds = np.array([np.polyfit(t[w] - t[w].mean(), recording.motor_position[w], 1)[0] for w in windows])
    forces = np.array([force_constant * float(np.mean(recording.command[w])) for w in windows])
    stretches = np.array([float(np.mean(recording.motor_position[w] - recording.load_position[w])) for w in windows])
    friction = np.sign(speeds) * forces - motor_damping * np.abs(speeds) - load_friction
    gaps = np.abs(np.diff(stretches)) - 2.0 * load_friction / wire_stiffness

    def error(values):
        return float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan
    return FrictionBacklash(float(np.mean(friction)), error(friction), float(np.mean(gaps)), error(gaps),
                            speeds, forces, stretches)



def steady_mask(recording: Recording, sweep: Triangle, settle: float = 0.1) -> np.ndarray:
    """Samples of the steady parts of the sweeps (``sweep_windows``): where both masses slide one
    way, so that the Coulomb frictions are constant forces and not distortions."""
    keep = np.zeros(len(recording.time), dtype=bool)
    for window in sweep_windows(recording, sweep, settle):
        keep[window] = True
    return keep
