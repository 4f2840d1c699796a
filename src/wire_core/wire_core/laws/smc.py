"""Sliding-mode control with an LQG-designed switching hyperplane (paper section 3.2, Figure 5).

On the nominal discrete model x+ = A x + B u, measurements z = C x = [y_m (m), y (rad)],
with x = [y_m, v_m, y_p, v_p] (m, m/s):

    Kalman estimate   x_hat = x_pred + M (z - C x_pred)          (steady-state filter gain M)
    error state       e = x_hat - x_r r                           (x_r: the rest state at r rad)
    sliding variable  s = S e                                     (the switching hyperplane S)
    equivalent control u_eq = -(S B)^-1 S (A - I) e               (keeps s constant: s+ = s)
    reaching law      u = u_eq - eta sat(s / phi)                 (boundary layer of width phi)
    prediction        x_pred+ = A x_hat + B u_applied

Inside the boundary layer s+ = (1 - S B eta / phi) s; on s = 0 the motion is that of the LQ
design of the hyperplane (see ``wire_core.tuning``). The law has no integral action: a constant
disturbance (Coulomb friction) is balanced at s = -phi d / eta, a steady-state error.

The coefficients are discrete matrices made for one period, ``design_period``; a file whose
``sample_period`` differs is refused. Anti-windup: the prediction uses the command actually
applied (``track``). Bumpless reset: the estimate starts at the measured positions, and its
(unmeasured) velocities are chosen so that the first output equals the given command.
"""

import math

import numpy as np

from ..validation import ConfigError
from .base import Coefficient, ControlLaw, LawForm, Measurement

STATES = 4


class SlidingModeLaw(ControlLaw):
    name = "smc"
    schema = {
        "design_period": Coefficient(minimum=0.0, strict=True, doc="period the matrices were made for (s)"),
        "model_a": Coefficient(shape=(STATES, STATES), doc="nominal model A (ZOH at design_period)"),
        "model_b": Coefficient(shape=(STATES,), doc="nominal model B"),
        "model_c": Coefficient(shape=(2, STATES), doc="measurements [y_m (m), y (rad)] = C x"),
        "kalman_gain": Coefficient(shape=(STATES, 2), doc="steady-state Kalman filter gain M"),
        "hyperplane": Coefficient(shape=(STATES,), doc="switching hyperplane S (s in rad)"),
        "reference_state": Coefficient(shape=(STATES,), doc="rest state x_r per rad of reference"),
        "switching_gain": Coefficient(minimum=0.0, doc="eta, reaching-law gain (command units)"),
        "boundary_layer": Coefficient(minimum=0.0, strict=True, doc="phi, boundary-layer width (rad)"),
    }

    def configure(self, design_period, model_a, model_b, model_c, kalman_gain, hyperplane, reference_state,
                  switching_gain, boundary_layer):
        if not math.isclose(design_period, self.sample_period, rel_tol=1e-9, abs_tol=0.0):
            raise ConfigError(f"coefficients.design_period: the matrices were made for {design_period!r} s, "
                              f"not for sample_period {self.sample_period!r} s")
        self.a, self.b, self.c = model_a, model_b, model_c
        self.m, self.s, self.x_r = kalman_gain, hyperplane, reference_state
        self.eta, self.phi = switching_gain, boundary_layer
        sb = float(self.s @ self.b)
        if not sb > 0.0:
            raise ConfigError(f"coefficients.hyperplane: S B must be > 0 so that u drives s (got {sb!r})")
        self.equivalent = self.s @ (self.a - np.eye(STATES)) / sb   # u_eq = -equivalent @ e
        self.reaching = 1.0 - sb * self.eta / self.phi              # s+ = reaching * s in the layer
        # State x = x_pred. x_hat = (I - M C) x + M z, z = (y_m, y) = w[1:]; e = x_hat - x_r r.
        correct = np.eye(STATES) - self.m @ self.c
        measure = np.hstack([np.zeros((STATES, 1)), self.m])           # M z as a map of w
        error_w = measure - np.outer(self.x_r, [1.0, 0.0, 0.0])        # e = correct x + error_w w
        # Reset: the estimate at the measured positions (zero innovation), x = (y_m, 0, y / k_t, 0), its
        # velocities along (0, 1, 0, 1) (both masses moving together) such that the first output is the
        # command (law_reset solves the piecewise-linear u along that direction).
        k_t = self.c[1, 2]
        self.form = LawForm(A=self.a @ correct, B=self.a @ measure, F=self.b,
                            C=-self.equivalent @ correct, D=-self.equivalent @ error_w,
                            S=self.s @ correct, T=self.s @ error_w, eta=self.eta, phi=self.phi,
                            reset_map=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0 / k_t],
                                                [0.0, 0.0, 0.0]]),
                            reset_direction=np.array([0.0, 1.0, 0.0, 1.0]))

    def sliding_variable(self, measurement: Measurement, reference: float) -> float:
        """s = S (x_hat - x_r r) that the next update would see (diagnostics; no state change)."""
        f = self.form
        w = np.array([reference, measurement.motor_position, measurement.load_angle])
        return float(f.S @ self.x + f.T @ w)
