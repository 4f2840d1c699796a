"""Discrete LTI law on the tracking error: the one mechanism for every state-space controller.

    e_k = error_scale (r_k - y_k)          (y: output angle, rad; e in the design's units, here m)
    u_k = C x_k + D e_k
    x_k+1 = A x_k + B e_k

Coefficients: A (n x n), B (n x 1), C (1 x n), D (1 x 1), error_scale (> 0) and
discretization_period, the period the matrices were discretized for, which must equal the
file's sample_period. The poles of A must lie in the closed unit disc (|z| <= 1: an integrator
is allowed).

Bumpless activation (``reset``, the LawForm's ``reset_direction``): the state is put on the DC
direction x_dc = (I - A)^-1 B, the state a constant error settles to (for a controller with a
(near-)integrator, the direction of the integrator), scaled so that the first output C x + D e
equals the given command for the current error. Where I - A is singular (an exact integrator) the eigenvector of the eigenvalue
closest to 1 is used; where that direction does not reach the output (C x_dc = 0) the
minimum-norm state C^+ (command - D e) is used.

Anti-windup (``track``): the conditioned form of Hanus et al. (1987). When the applied command
u_a differs from the computed u, the state update is redone with the *realizable* error
e_r = e + (u_a - u) / D, the error that would have produced u_a: x_k+1 = A x_k + B e_r. During
saturation the state then follows the controller's zero dynamics A - B D^-1 C driven by u_a,
so it stays bounded when those are stable. The law checks this at configuration; if D = 0
or the zero dynamics are not inside the unit circle it falls back to conditional integration
(the state is held while the command saturates).
"""

import numpy as np

from ..validation import ConfigError
from .base import Coefficient, ControlLaw, LawForm

UNIT_CIRCLE_TOLERANCE = 1e-9   # |z| up to 1 + this counts as on the circle (an integrator)
PERIOD_TOLERANCE = 1e-9        # relative


class Matrix(Coefficient):
    """A real, finite, two-dimensional array whose shape the law checks against the others."""

    def check(self, name: str, value) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}: must be a numeric matrix (a list of rows) (got {value!r})") from None
        if array.ndim != 2 or array.size == 0:
            raise ConfigError(f"{name}: must be a non-empty matrix (a list of rows) (got shape {array.shape})")
        if not np.all(np.isfinite(array)):
            raise ConfigError(f"{name}: must be finite (got {value!r})")
        return array


class LtiLaw(ControlLaw):
    name = "lti"
    schema = {
        "A": Matrix(doc="state matrix (n x n), discrete"),
        "B": Matrix(doc="input matrix (n x 1): from the scaled error"),
        "C": Matrix(doc="output matrix (1 x n): to the command"),
        "D": Matrix(doc="feedthrough (1 x 1)"),
        "error_scale": Coefficient(minimum=0.0, strict=True,
                                   doc="error units per rad of output angle (m/rad: 1/k_t)"),
        "discretization_period": Coefficient(minimum=0.0, strict=True,
                                             doc="s, the period A, B, C, D were discretized for"),
    }

    def configure(self, A, B, C, D, error_scale, discretization_period):
        n = A.shape[0]
        for key, matrix, shape in (("A", A, (n, n)), ("B", B, (n, 1)), ("C", C, (1, n)), ("D", D, (1, 1))):
            if matrix.shape != shape:
                raise ConfigError(f"coefficients.{key}: must have shape {shape} (got {matrix.shape})")
        radius = float(np.max(np.abs(np.linalg.eigvals(A))))
        if radius > 1.0 + UNIT_CIRCLE_TOLERANCE:
            raise ConfigError(f"coefficients.A: discrete pole at |z| = {radius:.6g} outside the unit circle")
        if abs(discretization_period - self.sample_period) > PERIOD_TOLERANCE * self.sample_period:
            raise ConfigError(f"coefficients.discretization_period: {discretization_period:g} s does not match "
                              f"sample_period {self.sample_period:g} s")
        self.A, self.B, self.C = A, B[:, 0].copy(), C[0].copy()
        self.D = float(D[0, 0])
        self.error_scale = float(error_scale)
        self.order = n
        self.anti_windup = "freeze"
        if self.D != 0.0:
            zero_dynamics = A - np.outer(self.B, self.C) / self.D
            if np.max(np.abs(np.linalg.eigvals(zero_dynamics))) < 1.0:
                self.anti_windup = "hanus"
        gains = np.array([self.error_scale, 0.0, -self.error_scale])   # e = es (r - y) from w = (r, y_m, y)
        realizable = self.B / self.D if self.anti_windup == "hanus" else np.zeros(n)
        self.form = LawForm(A=A, B=np.outer(self.B, gains), C=self.C, D=self.D * gains,
                            F=realizable, G=-realizable, hold_when_saturated=self.anti_windup == "freeze",
                            reset_direction=self._dc_direction())

    def _dc_direction(self) -> np.ndarray:
        n = self.order
        I_A = np.eye(n) - self.A
        if np.linalg.cond(I_A) < 1e12:
            direction = np.linalg.solve(I_A, self.B)
        else:
            values, vectors = np.linalg.eig(self.A)
            direction = np.real(vectors[:, int(np.argmin(np.abs(values - 1.0)))])
        if abs(self.C @ direction) <= 1e-12 * np.linalg.norm(self.C) * np.linalg.norm(direction):
            direction = self.C / (self.C @ self.C)
        return direction / abs(self.C @ direction)   # C direction = ±1
