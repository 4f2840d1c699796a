"""PD position law on the output angle (the outer loop of the paper's observer-based controller).

u = k_p (r - y) - k_d * s/(tau s + 1) y   (derivative on the measurement: no kick at a
reference step), discretized by the bilinear transform at the sample period.
"""

import numpy as np

from .base import Coefficient, ControlLaw, Measurement


class PdLaw(ControlLaw):
    name = "pd"
    schema = {
        "kp": Coefficient(minimum=0.0, doc="proportional gain (1/rad)"),
        "kd": Coefficient(minimum=0.0, doc="derivative gain (s/rad)"),
        "derivative_time_constant": Coefficient(minimum=0.0, strict=True,
                                                doc="low-pass time constant of the derivative (s)"),
    }

    def configure(self, kp, kd, derivative_time_constant):
        self.kp, self.kd = kp, kd
        two_tau, period = 2.0 * derivative_time_constant, self.sample_period
        # Tustin: d_k = a d_{k-1} + b (y_k - y_{k-1})
        self._a = (two_tau - period) / (two_tau + period)
        self._b = 2.0 / (two_tau + period)
        self._previous_angle = 0.0
        self._rate = 0.0

    def reset(self, measurement: Measurement, reference: float, command: float) -> None:
        self._previous_angle = measurement.load_angle
        self._rate = 0.0

    def update(self, measurement: Measurement, reference: float) -> float:
        angle = measurement.load_angle
        self._rate = self._a * self._rate + self._b * (angle - self._previous_angle)
        self._previous_angle = angle
        return self.kp * (reference - angle) - self.kd * self._rate

    def linear_model(self):
        """State x_k = (d_{k-1}, y_{k-1}): d_k = a d + b (y - y_prev), u = kp (r - y) - kd d_k."""
        a, b, kp, kd = self._a, self._b, self.kp, self.kd
        A = np.array([[a, -b], [0.0, 0.0]])
        B = np.array([[0.0, 0.0, b], [0.0, 0.0, 1.0]])
        C = np.array([[-kd * a, kd * b]])
        D = np.array([[kp, 0.0, -kp - kd * b]])
        return A, B, C, D
