"""Gain and phase margins of a loop, one implementation for every analysis (the H-infinity
design's, the laws' linear loop, the tuning searches): crossings of |L| = 1 and of the negative
real axis found on a frequency grid and refined by Brent's method.
"""

import math

import control as ct
import numpy as np
import scipy.optimize


def frequency_function(system):
    """s -> G(s) for a SISO LTI system (python-control), vectorized over an array of s.

    Transfer functions are evaluated as polynomial ratios, state-space systems by batched
    solves of (s I - A) x = B.
    """
    if isinstance(system, ct.TransferFunction):
        num, den = ct.tfdata(system)
        num, den = np.asarray(num[0][0], dtype=float), np.asarray(den[0][0], dtype=float)
        return lambda s: np.polyval(num, s) / np.polyval(den, s)
    A, B, C, D = (np.asarray(m, dtype=float) for m in ct.ssdata(system))
    return state_space_function(A, B, C, D)


def state_space_function(A, B, C, D):
    n = len(A)
    if n == 0:
        return lambda s: np.full(np.shape(s), D[0, 0], dtype=complex)

    def evaluate(s):
        s = np.asarray(s, dtype=complex)
        M = s.reshape(-1, 1, 1) * np.eye(n) - A
        x = np.linalg.solve(M, np.broadcast_to(B, (M.shape[0], n, 1)))
        values = (C @ x)[:, 0, 0] + D[0, 0]
        return values.reshape(s.shape) if s.shape else complex(values[0])
    return evaluate


def crossings(function, grid, values) -> list:
    """Roots of a real function of frequency, bracketed by the sign changes of ``values`` (its
    values on ``grid``) and refined by Brent's method; where the sign change does not survive
    re-evaluation (rounding at a root), the grid point nearer to zero."""
    roots = []
    for i in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]:
        low, high = grid[i], grid[i + 1]
        f_low, f_high = function(low), function(high)
        if f_low == 0.0 or f_high == 0.0 or (f_low > 0.0) == (f_high > 0.0):
            roots.append(float(low if abs(f_low) <= abs(f_high) else high))
        else:
            roots.append(float(scipy.optimize.brentq(function, low, high, xtol=1e-12, rtol=1e-13)))
    return roots


def loop_margins(response, w_min: float, w_max: float, points: int = 6000, nyquist: bool = False) -> dict:
    """Gain and phase margins of a loop L(jω) given as ``response(w) -> complex`` (vectorized in w),
    on ``points`` log-spaced frequencies from ``w_min`` to ``w_max`` rad/s. ``nyquist``: ``w_max``
    is the Nyquist frequency of a sampled loop, where L(z = -1) is real: a phase crossover there
    when it is negative.

    Gain crossovers: |L| = 1; phase crossovers: Im L = 0 with Re L < 0. Phase margin: the
    smallest 180° + arg L over the gain crossovers (crossover_rad_s is where it occurs); gain
    margin: the smallest -20 log10 |L| over phase crossovers where |L| < 1 (upper margin, dB).
    Where |L| > 1 at a phase crossover the loop tolerates only a gain *reduction*, reported as
    ``lower_gain_margin_db`` (< 0, the one closest to 0 dB). Margins say nothing about stability
    by themselves: look at the closed-loop poles too.
    """
    grid = np.logspace(math.log10(w_min), math.log10(w_max), points)
    values = response(grid)
    scalar = lambda w: complex(response(np.array([w]))[0])
    gain_crossings = crossings(lambda w: math.log(abs(scalar(w))), grid, np.log(np.abs(values)))
    phase_crossings = [w for w in crossings(lambda w: scalar(w).imag, grid, values.imag)
                       if scalar(w).real < 0]
    if nyquist and values[-1].real < 0:
        phase_crossings.append(float(w_max))
    phase_margins = [(math.degrees(np.angle(scalar(w))) + 360.0) % 360.0 - 180.0 for w in gain_crossings]
    upper = [(-20.0 * math.log10(abs(scalar(w))), w) for w in phase_crossings if abs(scalar(w)) < 1.0]
    lower = [(-20.0 * math.log10(abs(scalar(w))), w) for w in phase_crossings if abs(scalar(w)) > 1.0]
    result = {"gain_crossovers_rad_s": gain_crossings, "phase_crossovers_rad_s": phase_crossings}
    if phase_margins:
        i = int(np.argmin(phase_margins))
        result.update(phase_margin_deg=phase_margins[i], crossover_rad_s=gain_crossings[i])
    else:
        result.update(phase_margin_deg=None, crossover_rad_s=None)
    result["gain_margin_db"], result["gain_margin_frequency_rad_s"] = min(upper) if upper else (None, None)
    result["lower_gain_margin_db"] = max(lower)[0] if lower else None
    return result
