"""An adaptive-gain PD law written as a Python update only (no LawForm: the gain varies with
the error, so the law is not one fixed linear form). It runs step by step (simulation.simulate,
the graph's controller node), not in the compiled loops.

u_k     = g_k (r_k - y_k) - k_d d_k                  (d_k: the derivative of pd.py)
g_{k+1} = clip(g_k + T (gamma e_k^2 - sigma (g_k - k_p)), k_p, g_max)

The gain grows with the squared tracking error and leaks back to k_p (sigma modification); it
does not grow on a sample whose command saturated.
"""

from wire_core.laws import Coefficient, ControlLaw, Measurement


class AdaptiveGainLaw(ControlLaw):
    name = "example_adaptive"
    schema = {
        "kp": Coefficient(minimum=0.0, doc="initial and least proportional gain (1/rad)"),
        "max_gain": Coefficient(minimum=0.0, doc="largest proportional gain (1/rad)"),
        "adaptation_rate": Coefficient(minimum=0.0, doc="gamma (1/(rad^3 s))"),
        "leakage": Coefficient(minimum=0.0, doc="sigma (1/s)"),
        "kd": Coefficient(minimum=0.0, doc="derivative gain (s/rad)"),
        "derivative_time_constant": Coefficient(minimum=0.0, strict=True, doc="derivative low-pass (s)"),
    }

    def configure(self, kp, max_gain, adaptation_rate, leakage, kd, derivative_time_constant):
        self.kp, self.max_gain, self.gamma, self.sigma, self.kd = kp, max_gain, adaptation_rate, leakage, kd
        two_tau, period = 2.0 * derivative_time_constant, self.sample_period
        self.a, self.b = (two_tau - period) / (two_tau + period), 2.0 / (two_tau + period)
        self.gain, self.derivative, self.previous_angle = kp, 0.0, 0.0
        self._gain_before = self._output = 0.0

    def reset(self, measurement: Measurement, reference: float, command: float) -> None:
        """Start again from k_p with the derivative at 0 from the present angle (the controller
        carries the remaining step as its decaying bumpless offset)."""
        self.gain, self.derivative, self.previous_angle = self.kp, 0.0, measurement.load_angle

    def update(self, measurement: Measurement, reference: float) -> float:
        angle = measurement.load_angle
        self.derivative = self.a * self.derivative + self.b * (angle - self.previous_angle)
        self.previous_angle = angle
        error = reference - angle
        self._output = self.gain * error - self.kd * self.derivative
        self._gain_before = self.gain
        step = self.sample_period * (self.gamma * error * error - self.sigma * (self.gain - self.kp))
        self.gain = min(max(self.gain + step, self.kp), self.max_gain)
        return self._output

    def track(self, applied: float) -> None:
        """A sample whose command the actuator limit cut does not adapt the gain."""
        if abs(applied - self._output) > 1e-9:   # not the rounding of the controller's bumpless offset
            self.gain = self._gain_before
