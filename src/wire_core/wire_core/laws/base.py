"""The one interface every control law implements, and the coefficient schema checks.

Life cycle, as in ros2_control: a law is *configured* from a coefficient file
(construction validates every coefficient), *activated* by ``reset`` from the current
measurement and the last applied command (bumpless), then *updated* once per sample.
"""

import copy
from dataclasses import dataclass, field
from typing import ClassVar, Mapping

import numpy as np
from ..jit import njit

from ..validation import PRECISIONS, REALIZATIONS, ConfigError, finite, numeric_array, one_of, positive


@dataclass(frozen=True)
class Measurement:
    """What the DSP hands the law at a sample: motor position (m), output angle (rad)."""

    motor_position: float
    load_angle: float


@dataclass(frozen=True)
class Coefficient:
    """Schema of one coefficient: its shape (() for a scalar) and an optional lower bound."""

    shape: tuple = ()
    minimum: float | None = None
    strict: bool = False  # True: value must be > minimum, False: >= minimum
    doc: str = ""

    def check(self, name: str, value) -> np.ndarray:
        """The value as a float array of the schema's shape, numbers only (validation.numeric_array:
        a quoted "6.0" or a true is refused, as in a ROS parameter file), finite, above the bound."""
        array = numeric_array(name, value, self.shape)
        if self.minimum is not None:
            bad = array <= self.minimum if self.strict else array < self.minimum
            if np.any(bad):
                relation = ">" if self.strict else ">="
                raise ConfigError(f"{name}: must be {relation} {self.minimum:g} (got {value!r})")
        return array


NUMBER_TYPES = dict(zip(PRECISIONS, (np.float64, np.float32)))   # C's double, the DSP's 32-bit float


@dataclass
class LawForm:
    """The discrete form every law is written in, with w = (r, y_m, y) (rad, m, rad):

        u   = C x + D w - eta sat((S x + T w) / phi)       (sat: clip to [-1, 1])
        x+  = A x + B w + F u_a + G u                       (u_a: the command actually applied)

    and, when ``hold_when_saturated``, x+ = x whenever u_a != u (conditional integration).
    A linear law has eta = 0; the sliding-mode law puts its reaching term in eta, S, T. With
    ``delta_operator`` the kernels compute the same x+ as x + ((A - I) x + B w + F u_a + G u),
    A - I stored (``realize``: a pole near z = 1 keeps the digits of its distance from 1).

    Activation (bumpless reset from the measurement w and the last command u_c):

        x = reset_map w + delta reset_direction,   delta: the smallest |delta| with u(x, w) = u_c

    (``law_reset``; u is piecewise linear in delta). With no direction (all zeros), x = reset_map w
    and the controller carries the remaining step as its decaying offset.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    F: np.ndarray = None
    G: np.ndarray = None
    S: np.ndarray = None
    T: np.ndarray = None
    eta: float = 0.0
    phi: float = 1.0
    hold_when_saturated: bool = False
    delta_operator: bool = False
    reset_map: np.ndarray = None
    reset_direction: np.ndarray = None
    order: int = field(init=False)

    def __post_init__(self):
        """Every matrix checked against the order n of A (validation.numeric_array): A (n, n),
        B and reset_map (n, 3), C, F, G, S, reset_direction n entries, D, T 3 entries (a row or a
        column), finite; eta >= 0 and phi > 0: a plug-in's form is refused in one line, not run
        with broadcast shapes."""
        A = numeric_array("LawForm.A", self.A)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ConfigError(f"LawForm.A: must be a square matrix (got shape {A.shape})")
        self.order = n = A.shape[0]

        def vector(name, value, length):
            array = numeric_array(f"LawForm.{name}", value)
            if array.size != length or sum(size > 1 for size in array.shape) > 1:
                raise ConfigError(f"LawForm.{name}: must have {length} entries, a row or a column "
                                  f"(got shape {array.shape})")
            return np.ascontiguousarray(array.ravel())
        self.A = np.ascontiguousarray(A)
        self.B = np.ascontiguousarray(numeric_array("LawForm.B", self.B, (n, 3)))
        self.C, self.D = vector("C", self.C, n), vector("D", self.D, 3)
        self.F, self.G, self.S = (np.zeros(n) if value is None else vector(name, value, n)
                                  for name, value in (("F", self.F), ("G", self.G), ("S", self.S)))
        self.T = np.zeros(3) if self.T is None else vector("T", self.T, 3)
        self.reset_map = np.ascontiguousarray(np.zeros((n, 3)) if self.reset_map is None else
                                              numeric_array("LawForm.reset_map", self.reset_map, (n, 3)))
        self.reset_direction = (np.zeros(n) if self.reset_direction is None
                                else vector("reset_direction", self.reset_direction, n))
        self.eta, self.phi = finite("LawForm.eta", self.eta), positive("LawForm.phi", self.phi)
        if self.eta < 0.0:
            raise ConfigError(f"LawForm.eta: must be >= 0 (got {self.eta!r})")

    @property
    def stored_A(self) -> np.ndarray:
        """The state matrix as the kernels and the generated code hold it: A, or A - I in the
        delta-operator form."""
        return self.A - np.eye(self.order) if self.delta_operator else self.A

    def kernel_arguments(self, precision: str = "double") -> tuple:
        """(stored_A, B, C, D, F, G, S, T, eta, phi, hold_when_saturated, delta_operator) as
        ``law_output`` and ``law_advance`` take them, every number rounded to the ``precision``
        (PRECISIONS: "float" is the DSP's 32-bit arithmetic)."""
        kind = NUMBER_TYPES[one_of("precision", precision, PRECISIONS)]
        return (*(kind(m) if np.ndim(m) == 0 else np.ascontiguousarray(m, dtype=kind)
                  for m in (self.stored_A, self.B, self.C, self.D, self.F, self.G, self.S, self.T, self.eta,
                            self.phi)),
                self.hold_when_saturated, self.delta_operator)

    def transformed(self, basis: np.ndarray, delta_operator: bool) -> "LawForm":
        """The same law in the state z with x = basis z: A' = V^-1 A V, B', F', G', reset_map',
        reset_direction' = V^-1 (.), C', S' = (.) V."""
        inverse = np.linalg.inv(basis)
        return LawForm(A=inverse @ self.A @ basis, B=inverse @ self.B, C=self.C @ basis, D=self.D,
                       F=inverse @ self.F, G=inverse @ self.G, S=self.S @ basis, T=self.T, eta=self.eta,
                       phi=self.phi, hold_when_saturated=self.hold_when_saturated, delta_operator=delta_operator,
                       reset_map=inverse @ self.reset_map, reset_direction=inverse @ self.reset_direction)

    def linear_model(self):
        """(A, B, C, D) inside the boundary layer and without saturation (u_a = u):
        u = (C - k S) x + (D - k T) w, x+ = (A + (F + G) C_l) x + (B + (F + G) D_l) w, k = eta / phi."""
        k = self.eta / self.phi
        c, d = self.C - k * self.S, self.D - k * self.T
        fg = self.F + self.G
        return self.A + np.outer(fg, c), self.B + np.outer(fg, d), c[None, :], d[None, :]


@njit(cache=True)
def law_output(C, D, S, T, eta, phi, x, w):
    """u = C x + D w - eta sat((S x + T w) / phi), in the arrays' precision (float64, or float32
    as on the DSP: every constant is of that type)."""
    one = x.dtype.type(1.0)
    u = D[0] * w[0] + D[1] * w[1] + D[2] * w[2]
    for i in range(x.shape[0]):
        u += C[i] * x[i]
    if eta != 0.0:
        s = T[0] * w[0] + T[1] * w[1] + T[2] * w[2]
        for i in range(x.shape[0]):
            s += S[i] * x[i]
        u -= eta * min(max(s / phi, -one), one)
    return u


@njit(cache=True)
def law_advance(A, B, F, G, hold, delta, x, w, u, applied, out):
    """out = A x + B w + F u_a + G u (``delta``: x + (A x + ...), A holding A - I), or x when
    ``hold`` and u_a != u."""
    n = x.shape[0]
    if hold and applied != u:
        out[:] = x
        return
    for i in range(n):
        value = B[i, 0] * w[0] + B[i, 1] * w[1] + B[i, 2] * w[2] + F[i] * applied + G[i] * u
        for j in range(n):
            value += A[i, j] * x[j]
        out[i] = x[i] + value if delta else value


@njit(cache=True)
def law_reset(C, D, S, T, eta, phi, reset_map, direction, w, command, out):
    """out = the activated state (LawForm): x0 = reset_map w, then x0 + delta direction with the
    smallest |delta| giving u = command on one of u's three pieces along the direction,
    u(delta) = linear + delta slope - eta sat((layer + delta slope_layer) / phi); x0 if none does."""
    zero, one = w.dtype.type(0.0), w.dtype.type(1.0)
    n = out.shape[0]
    for i in range(n):
        out[i] = reset_map[i, 0] * w[0] + reset_map[i, 1] * w[1] + reset_map[i, 2] * w[2]
    linear = D[0] * w[0] + D[1] * w[1] + D[2] * w[2]
    layer = T[0] * w[0] + T[1] * w[1] + T[2] * w[2]
    slope = slope_layer = zero
    for i in range(n):
        linear += C[i] * out[i]
        layer += S[i] * out[i]
        slope += C[i] * direction[i]
        slope_layer += S[i] * direction[i]
    best, found = zero, False
    gain = slope - eta * slope_layer / phi        # inside the boundary layer (the only piece when eta = 0)
    if gain != 0.0:
        delta = (command - linear + eta * layer / phi) / gain
        if abs((layer + delta * slope_layer) / phi) <= one:
            best, found = delta, True
    if slope != 0.0 and eta != 0.0:
        for side in (-one, one):                  # sat = -1, +1: u = linear + delta slope - eta side
            delta = (command - linear + eta * side) / slope
            if side * ((layer + delta * slope_layer) / phi) >= one and (not found or abs(delta) < abs(best)):
                best, found = delta, True
    for i in range(n):
        out[i] += best * direction[i]


def realize(form: LawForm, realization: str) -> LawForm:
    """``form`` in one of REALIZATIONS, the same law (in double its commands differ in the last bits):

    - designed: the LawForm as the law builds it;
    - schur: x = Z z, Z the orthogonal Schur vectors of A: A upper (quasi-)triangular, each pole
      on its diagonal, rounded on its own;
    - delta: the Schur basis in delta-operator form: A - I stored, x+ = x + ((A - I) x + ...), a
      pole near z = 1 rounded as its distance from 1.
    """
    one_of("realization", realization, REALIZATIONS)
    if realization == "designed" or form.order == 0:
        return form
    import scipy.linalg   # here: a process that runs a law as designed does without scipy's import
    triangular, vectors = scipy.linalg.schur(form.A, output="real")
    schur = form.transformed(vectors, delta_operator=realization == "delta")
    schur.A = np.ascontiguousarray(triangular)   # exactly triangular: the transform's A to rounding
    return schur


LAWS: dict = {}  # law name -> class; filled by ControlLaw subclasses that set ``name``


class ControlLaw:
    """Base of every law: a discrete system run at ``sample_period``.

    A subclass that sets ``name`` registers itself in LAWS, so a new law is one new module.
    """

    name: ClassVar[str]
    schema: ClassVar[Mapping[str, Coefficient]]
    source: tuple | None = None   # (coefficient file, sha256 of its bytes) of a law read from a file

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__:
            LAWS[cls.name] = cls

    def __init__(self, coefficients: Mapping, sample_period: float):
        self.sample_period = float(sample_period)
        unknown = sorted(set(coefficients) - set(self.schema))
        if unknown:
            raise ConfigError(f"coefficients.{unknown[0]}: unknown coefficient for law {self.name} "
                              f"(expected {', '.join(self.schema)})")
        missing = [key for key in self.schema if key not in coefficients]
        if missing:
            raise ConfigError(f"coefficients.{missing[0]}: missing for law {self.name}")
        self.coefficients = {key: spec.check(f"coefficients.{key}", coefficients[key])
                             for key, spec in self.schema.items()}
        self.configure(**{key: (float(v) if v.ndim == 0 else v) for key, v in self.coefficients.items()})

    def configure(self, **coefficients) -> None:
        """Build ``self.form`` (a LawForm) from validated coefficients; the state starts at rest (x = 0).
        A law without a LawForm keeps what its own ``update`` and ``track`` need instead."""
        raise NotImplementedError

    @property
    def compiled(self) -> bool:
        """Whether the compiled loops can run the law: it gives a LawForm and its update is that
        form's (a subclass with an update of its own runs step by step)."""
        return (hasattr(self, "_form") and type(self).update is ControlLaw.update
                and type(self).track is ControlLaw.track)

    @property
    def compiled_form(self) -> LawForm:
        """The LawForm for a compiled loop; ConfigError in one line for a law with a Python update."""
        if not self.compiled:
            kind = "an update of its own over its LawForm" if hasattr(self, "_form") else "no LawForm"
            raise ConfigError(f"law {self.name}: {kind} (its update is Python), so no compiled loop; "
                              "run it step by step (simulation.simulate, experiment.offline_run) or in the graph")
        return self._form

    @property
    def loop_compiled(self) -> bool:
        """Whether the compiled offline loop (``closed_loop``) can run the law (``loop_parts``)."""
        return self.compiled

    @property
    def loop_parts(self) -> tuple:
        """(LawForm, excitation r_k or None) of the compiled offline loop: the law's form, no
        excitation; ConfigError in one line for a law with a Python update."""
        return self.compiled_form, None

    @property
    def form(self) -> LawForm:
        """The LawForm the compiled loops run; a law whose update is Python only has none."""
        try:
            return self._form
        except AttributeError:
            raise ConfigError(f"law {self.name}: no LawForm (its update is Python only)") from None

    @form.setter
    def form(self, form: LawForm) -> None:
        self._form = form
        self._stored_A = form.stored_A
        self.x = np.zeros(form.order)
        self._previous = self.x
        self._w = np.zeros(3)
        self._output = 0.0

    def reset(self, measurement: Measurement, reference: float, command: float) -> None:
        """Set the state x so that the next update continues from ``command`` (bumpless): the
        LawForm's activation (``law_reset``); a law without a LawForm gives its own."""
        f = self.form
        w = np.array([reference, measurement.motor_position, measurement.load_angle])
        self.x = np.empty(f.order)
        law_reset(f.C, f.D, f.S, f.T, f.eta, f.phi, f.reset_map, f.reset_direction, w, float(command), self.x)

    def update(self, measurement: Measurement, reference: float) -> float:
        """One sample: the command u before saturation; x advances as if u were applied."""
        f = self._form
        w = np.array([reference, measurement.motor_position, measurement.load_angle])
        u = law_output(f.C, f.D, f.S, f.T, f.eta, f.phi, self.x, w)
        self._previous, self._w, self._output = self.x, w, u
        self.x = np.empty(f.order)
        law_advance(self._stored_A, f.B, f.F, f.G, f.hold_when_saturated, f.delta_operator, self._previous, w, u, u,
                    self.x)
        return u

    def track(self, applied: float) -> None:
        """The command actually applied after saturation: the state update is redone with it."""
        if applied != self._output:
            f = self._form
            law_advance(self._stored_A, f.B, f.F, f.G, f.hold_when_saturated, f.delta_operator, self._previous,
                        self._w, self._output, applied, self.x)

    def generated_parts(self) -> tuple:
        """(LawForm, excitation table or None): what the generated C runs (wire_core.codegen). The
        law's update, track and reset must be its LawForm's, so that the C reproduces it exactly;
        ConfigError in one line otherwise."""
        if not hasattr(self, "_form"):
            raise ConfigError(f"law {self.name}: no LawForm (its update is Python), so no C code; export and --sil "
                              "take a law given as a LawForm (docs/plugins.md)")
        own = [method for method in ("update", "track", "reset")
               if getattr(type(self), method) is not getattr(ControlLaw, method)]
        if own:
            raise ConfigError(f"law {self.name}: {' and '.join(own)} of its own in Python over its LawForm, so no "
                              "C code (the C would not do what the law does); give the reset as the LawForm's "
                              "reset_map and reset_direction (docs/plugins.md)")
        return self._form, None

    def realized(self, realization: str) -> "ControlLaw":
        """A copy of the law with its LawForm in another ``realization`` (REALIZATIONS, ``realize``):
        the same law in another state basis, for 32-bit arithmetic; ConfigError for a law whose
        update is Python."""
        law = copy.copy(self)
        law.form = realize(self.compiled_form, realization)
        return law

    def linear_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the law in its linear region, discrete at ``sample_period``:
        x+ = A x + B [r, y_m, y],  u = C x + D [r, y_m, y] (reference rad, motor position m, angle rad).
        A law with a Python update only has none unless it gives one (ConfigError)."""
        if not hasattr(self, "_form"):
            raise ConfigError(f"law {self.name}: no linear model (no LawForm, and no linear_model of its own)")
        return self._form.linear_model()
