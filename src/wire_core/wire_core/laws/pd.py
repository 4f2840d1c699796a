"""PD position law on the output angle (the outer loop of the paper's observer-based controller).

u = k_p (r - y) - k_d * s/(tau s + 1) y   (derivative on the measurement: no kick at a
reference step), discretized by the bilinear transform at the sample period.
"""

import numpy as np

from .base import Coefficient, ControlLaw, LawForm


class PdLaw(ControlLaw):
    name = "pd"
    schema = {
        "kp": Coefficient(minimum=0.0, doc="proportional gain (1/rad)"),
        "kd": Coefficient(minimum=0.0, doc="derivative gain (s/rad)"),
        "derivative_time_constant": Coefficient(minimum=0.0, strict=True,
                                                doc="low-pass time constant of the derivative (s)"),
    }

    def configure(self, kp, kd, derivative_time_constant):
        """State x = (d_{k-1}, y_{k-1}), Tustin derivative d_k = a d_{k-1} + b (y_k - y_{k-1}):
        u = kp (r - y) - kd d_k = -kd a d + kd b y_prev + kp r - (kp + kd b) y. Reset: the
        derivative starts at 0 from the present angle, x = (0, y) (PD has no state to absorb a
        step: the controller's offset carries it)."""
        self.kp, self.kd = kp, kd
        two_tau, period = 2.0 * derivative_time_constant, self.sample_period
        a = (two_tau - period) / (two_tau + period)
        b = 2.0 / (two_tau + period)
        self.form = LawForm(A=np.array([[a, -b], [0.0, 0.0]]),
                            B=np.array([[0.0, 0.0, b], [0.0, 0.0, 1.0]]),
                            C=np.array([-kd * a, kd * b]), D=np.array([kp, 0.0, -kp - kd * b]),
                            reset_map=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
