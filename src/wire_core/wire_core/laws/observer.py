"""Observer-based robust control (paper section 3.1, Figure 4): a disturbance observer on the
output angle with the nominal model P_M = k_n / s^2, inside the PD position loop.

    k_n   = k_f k_t / M_n                          (rad/s^2 per unit command; M_n = M + L)
    d_hat = Q(s) [ s^2 y / k_n - u ]               (disturbance, in units of the command)
    u     = u_pd - d_hat,   u_pd = k_p (r - y) - k_d s/(tau s + 1) y
    Q(s)  = w_q^n / (s + w_q)^n,  n >= 2           (makes Q s^2 / k_n proper)

Since 1 - Q ~ n s / w_q at low frequency, u = (u_pd - Q s^2 y / k_n) / (1 - Q) integrates
u_pd: a constant disturbance (Coulomb friction) is estimated and cancelled, and leaves no
steady-state error. Below the cutoff the loop from u_pd to y is a double integrator k P_M; k is
1 only where |Q P / P_M| >> |1 - Q| (for this damping-dominated plant k ~ 0.18, docs/laws.md).
The output angle is the observer's coordinate: its sensor is 67 times finer than the motor's.

Discretization at ``sample_period``: the observer filter, one state space with inputs
(y, u) and n states, by the exact zero-order hold (exact for the held command u; for the
sampled angle y it is the zero-order-hold approximation); the PD part as in ``pd.py``
(bilinear derivative). The filter is driven by the command actually applied (``track``),
which is the observer's anti-windup: during saturation d_hat stays the disturbance estimate.
"""

import numpy as np

from ..validation import ConfigError
from .base import Coefficient, ControlLaw, LawForm
from .pd import PdLaw

MAX_FILTER_ORDER = 4


def observer_filter(order: int, cutoff: float, nominal_gain: float):
    """Continuous (A, B, C, D) of d_hat = Q(s) [s^2 / k_n, -1] [y, u], Q = w^n / (s + w)^n.

    Observable canonical form: both inputs share the denominator (s + w)^n, so they share A and
    C; each input's column of B and D is that of its own transfer function.
    """
    denominator = np.poly(np.full(order, -cutoff))
    gain = cutoff ** order
    columns = []
    for numerator in ([gain / nominal_gain, 0.0, 0.0], [-gain]):
        a, b, c, d = controllable_form(numerator, denominator)
        columns.append((a.T, c.T, b.T, d))                        # its transpose: observable form
    a = columns[0][0]
    b = np.hstack([columns[0][1], columns[1][1]])
    c = columns[0][2]
    d = np.hstack([columns[0][3], columns[1][3]])
    return a, b, c, d


def controllable_form(numerator, denominator):
    """(A, B, C, D) of num(s)/den(s) (den monic, deg num <= deg den) in controllable canonical form:
    A's first row -den[1:], ones below the diagonal; B = e_1; C = num[1:] - num[0] den[1:]; D = num[0]."""
    n = len(denominator) - 1
    padded = np.concatenate([np.zeros(n + 1 - len(numerator)), numerator])
    a = np.eye(n, k=-1)
    a[0] = -np.asarray(denominator[1:], dtype=float)
    b = np.eye(n, 1)
    c = (padded[1:] - padded[0] * np.asarray(denominator[1:]))[None, :]
    return a, b, c, np.array([[padded[0]]])


def zero_order_hold(a, b, period: float):
    """(A_d, B_d) of x' = A x + B u with u held over ``period``: Phi = exp([[A, B], [0, 0]] T) by
    scaling and squaring of its Taylor series, kept as Phi - I through the squarings
    (Phi^2 - I = 2 (Phi - I) + (Phi - I)^2) so that they lose no accuracy."""
    n, m = b.shape
    generator = np.zeros((n + m, n + m))
    generator[:n, :n], generator[:n, n:] = a * period, b * period
    norm = np.abs(generator).sum(axis=1).max()
    squarings = int(np.ceil(np.log2(norm / 0.01))) if norm > 0.01 else 0
    scaled = generator / 2.0 ** squarings
    term, delta = np.eye(n + m), np.zeros((n + m, n + m))
    for order in range(1, 30):
        term = term @ scaled / order
        delta = delta + term
        if np.abs(term).max() <= 1e-20 * np.abs(delta).max():
            break
    for _ in range(squarings):
        delta = 2.0 * delta + delta @ delta
    phi = delta + np.eye(n + m)
    return phi[:n, :n], phi[:n, n:]


class ObserverLaw(ControlLaw):
    name = "observer"
    schema = {
        **PdLaw.schema,  # the outer PD position loop
        "filter_order": Coefficient(minimum=2.0, doc="order n of Q(s) = w^n/(s + w)^n, a whole number 2..4"),
        "filter_cutoff": Coefficient(minimum=0.0, strict=True, doc="cutoff w_q of Q, the observer bandwidth (rad/s)"),
        "nominal_mass": Coefficient(minimum=0.0, strict=True, doc="M_n of the nominal model (kg)"),
        "force_constant": Coefficient(minimum=0.0, strict=True, doc="k_f, force of a unit command (N)"),
        "angle_per_metre": Coefficient(minimum=0.0, strict=True, doc="k_t, output angle per wire metre (rad/m)"),
    }

    def configure(self, kp, kd, derivative_time_constant, filter_order, filter_cutoff, nominal_mass,
                  force_constant, angle_per_metre):
        if filter_order != round(filter_order) or not 2 <= filter_order <= MAX_FILTER_ORDER:
            raise ConfigError(f"coefficients.filter_order: must be a whole number 2..{MAX_FILTER_ORDER} "
                              f"(got {filter_order!r})")
        if filter_cutoff * self.sample_period >= np.pi:
            raise ConfigError(f"coefficients.filter_cutoff: must be below the Nyquist frequency "
                              f"{np.pi / self.sample_period:.6g} rad/s (got {filter_cutoff!r})")
        self.order = int(filter_order)
        self.nominal_gain = force_constant * angle_per_metre / nominal_mass
        self.pd = PdLaw({"kp": kp, "kd": kd, "derivative_time_constant": derivative_time_constant},
                        self.sample_period)
        continuous = observer_filter(self.order, filter_cutoff, self.nominal_gain)
        a, b = zero_order_hold(continuous[0], continuous[1], self.sample_period)
        c, d = continuous[2], continuous[3]
        self._a, self._by, self._bu = a, b[:, 0], b[:, 1]
        self._c, self._dy = c[0], float(d[0, 0])   # d[0, 1] = 0: the zero-order hold of a strictly proper path
        # State (PD: d_{k-1}, y_{k-1}; filter: n states). u = u_pd - d_hat, d_hat = c x_f + dy y;
        # x_f+ = a x_f + by y + bu u_a: the filter sees the command actually applied (anti-windup).
        # Reset (bumpless): the PD's, and the filter at its equilibrium x_f = (I - a)^-1 (by y + bu h)
        # for the present angle and the constant applied command h that makes d_hat = u_pd - command:
        # h = command - kp (r - y) (the PD's rate starts at 0), i.e. x_f = reset_map w + h0 direction
        # with the direction (I - a)^-1 bu, along which law_reset finds the first output = command.
        pd, n_pd, n = self.pd.form, self.pd.form.order, self.order
        pick_y = np.array([0.0, 0.0, 1.0])
        A = np.zeros((n_pd + n, n_pd + n))
        A[:n_pd, :n_pd], A[n_pd:, n_pd:] = pd.A, a
        equilibrium = np.linalg.inv(np.eye(n) - a)
        filter_map = equilibrium @ (np.outer(self._by, pick_y) + np.outer(self._bu, [-kp, 0.0, kp]))
        self.form = LawForm(A=A, B=np.vstack([pd.B, np.outer(self._by, pick_y)]),
                            C=np.concatenate([pd.C, -self._c]), D=pd.D - self._dy * pick_y,
                            F=np.concatenate([np.zeros(n_pd), self._bu]),
                            reset_map=np.vstack([pd.reset_map, filter_map]),
                            reset_direction=np.concatenate([np.zeros(n_pd), equilibrium @ self._bu]))
