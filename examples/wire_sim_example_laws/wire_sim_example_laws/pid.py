"""A PID law given as a LawForm: it runs compiled (closed_loop, sweeps, tuning) and in the graph.

u = k_p (r - y) + k_i i - k_d d,  with
  i_{k+1} = i_k + T (r_k - y_k) + (T / T_t) (u_a - u) / k_i    (integral, back-calculation anti-windup)
  d_k     = a d_{k-1} + b (y_k - y_{k-1})                       (derivative on the measurement, Tustin
                                                                 of s / (tau s + 1): a = (2 tau - T) / (2 tau + T),
                                                                 b = 2 / (2 tau + T))
"""

import numpy as np

from wire_core.laws import Coefficient, ControlLaw
from wire_core.laws.base import LawForm


class PidLaw(ControlLaw):
    name = "example_pid"   # the entry point's name in pyproject.toml
    schema = {
        "kp": Coefficient(minimum=0.0, doc="proportional gain (1/rad)"),
        "ki": Coefficient(minimum=0.0, strict=True, doc="integral gain (1/(rad s))"),
        "kd": Coefficient(minimum=0.0, doc="derivative gain (s/rad)"),
        "derivative_time_constant": Coefficient(minimum=0.0, strict=True, doc="derivative low-pass (s)"),
        "tracking_time_constant": Coefficient(minimum=0.0, strict=True, doc="anti-windup T_t (s)"),
    }

    def configure(self, kp, ki, kd, derivative_time_constant, tracking_time_constant):
        """State x = (i, d_{k-1}, y_{k-1}), w = (r, y_m, y)."""
        period = self.sample_period
        self.kp, self.ki = kp, ki
        two_tau = 2.0 * derivative_time_constant
        a, b = (two_tau - period) / (two_tau + period), 2.0 / (two_tau + period)
        windup = period / (tracking_time_constant * ki)
        self.form = LawForm(A=np.array([[1.0, 0.0, 0.0], [0.0, a, -b], [0.0, 0.0, 0.0]]),
                            B=np.array([[period, 0.0, -period], [0.0, 0.0, b], [0.0, 0.0, 1.0]]),
                            C=np.array([ki, -kd * a, kd * b]), D=np.array([kp, 0.0, -kp - kd * b]),
                            F=np.array([windup, 0.0, 0.0]), G=np.array([-windup, 0.0, 0.0]),
                            # bumpless reset: the derivative 0 from the present angle, x = (i, 0, y),
                            # the integral i such that the first output is the last command
                            reset_map=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                            reset_direction=np.array([1.0, 0.0, 0.0]))
