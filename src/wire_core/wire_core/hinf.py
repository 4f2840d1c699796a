"""H-infinity mixed-sensitivity design of the wire actuator (paper section 4), pure Python.

Pipeline (``design``):

1. Blocks: the plant P (u -> y_p, m) of eq. (2) is factored as P = P1 P2 with P2 = (s + a)/s
   (eq. 18) and P1 = P / P2 (eq. 17, with eq. (2)'s numerator). Weights: Ŵ_S of eq. (20),
   W_S = Ŵ_S P2; W_T of eq. (19), made biproper by far-away poles; a constant control weight ε.
2. The modified generalized plant of eqs. (12)-(16), built from the blocks' state-space
   realizations (eqs. 8-11), with z2 = W_T P1 u as eq. (6) says, and z3 = ε u.
3. ``control.hinfsyn`` (SLICOT SB10AD, γ-iteration) -> γ and the full-order controller K.
4. Reduction: modes faster than ``fast_mode_limit`` are residualized, modes slower than
   ``slow_mode_limit`` (the near-integrator at s = -0.02) are kept exactly, the rest is reduced
   by balanced truncation (``control.balred``) to the requested total order.
5. Discretization of the reduced controller at the DSP period (bilinear).
6. Analysis on the linear nominal plant: margins of L = C P (continuous, and discrete with the
   plant ZOH-discretized), closed-loop poles, the mixed-sensitivity norm by frequency sweep.

``hinf_files`` turns a result into the coefficient file of the ``lti`` law; ``hinf_figures``
draws it (the paper's Figures 8 and 9); ``margins`` computes the margins. No ROS import here.
"""

import contextlib
import ctypes
from dataclasses import dataclass, field
import glob
import math
import os
from pathlib import Path
import time

import numpy as np
import scipy.linalg
import scipy.signal

import control as ct

from .margins import frequency_function, loop_margins, state_space_function
from .validation import ConfigError, finite, non_negative, positive, read_yaml, whole_number

# -------------------------------------------------------------------------------------------
# Design inputs

REDUCTION_METHODS = ("balanced_truncation",)
DISCRETIZATION_METHODS = ("bilinear", "zoh")

_SCHEMA = {
    "plant": ("numerator", "denominator", "output_gain"),
    "factorization": ("a",),
    "weights": ("rho", "sensitivity_poles", "complementary_gain", "complementary_zeros",
                "complementary_proper_pole", "control_weight"),
    "reduction": ("order", "method", "slow_mode_limit", "fast_mode_limit"),
    "discretization": ("sample_period", "method"),
}


@dataclass(frozen=True)
class DesignInputs:
    """Everything the design depends on (config/design/hinf.yaml)."""

    plant_numerator: tuple = (5608.0, 7852444.0)                        # eq. (2), u -> y_p (m)
    plant_denominator: tuple = (1.0, 364.0, 320733.0, 43960000.0, 0.0)  # eq. (2)
    output_gain: float = 200.0             # k_t (rad/m): measured y = k_t y_p
    a: float = 50.0                        # P2 = (s + a)/s, eq. (18)
    rho: float = 1500.0                    # eq. (20)
    sensitivity_poles: tuple = (-0.02, -50.0)       # Ŵ_S = rho / prod(s - p), eq. (20)
    complementary_gain: float = 1.0 / (1000.0 * 50.0 ** 3)   # eq. (19)
    complementary_zeros: tuple = (-50.0, -50.0)              # eq. (19)
    complementary_proper_pole: float = 1.0e4   # rad/s: W_T / (1 + s/p)^n, n = excess of zeros
    control_weight: float = 1.5e-3         # ε of z3 = ε u (D12 full column rank)
    reduced_order: int = 4
    reduction_method: str = "balanced_truncation"
    slow_mode_limit: float = 1.0           # rad/s: |pole| below this is kept exactly
    fast_mode_limit: float = 5.0e3         # rad/s: |pole| above this is residualized
    sample_period: float = 200e-6          # s
    discretization_method: str = "bilinear"

    @property
    def error_scale(self) -> float:
        """m of wire position per rad of output angle: the law's e_m = error_scale (r - y)."""
        return 1.0 / self.output_gain

    def replace(self, **changes) -> "DesignInputs":
        values = {name: getattr(self, name) for name in self.__dataclass_fields__}
        values.update(changes)
        return DesignInputs(**values)


def _negative(name, value) -> float:
    number = finite(name, value)
    if number >= 0.0:
        raise ConfigError(f"{name}: must be < 0 (a stable, minimum-phase weight) (got {value!r})")
    return number


def _numbers(name, value, check=finite) -> tuple:
    if not isinstance(value, list):
        raise ConfigError(f"{name}: must be a list of numbers (got {value!r})")
    return tuple(check(f"{name}[{i}]", v) for i, v in enumerate(value))


def parse_design(document) -> DesignInputs:
    """DesignInputs from a parsed design file; ConfigError("<section>.<key>: reason") otherwise."""
    if not isinstance(document, dict):
        raise ConfigError(f"top level: must be a mapping with sections {', '.join(_SCHEMA)}")
    unknown = sorted(set(document) - set(_SCHEMA))
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown section (expected {', '.join(_SCHEMA)})")
    for section, keys in _SCHEMA.items():
        if section not in document:
            raise ConfigError(f"{section}: missing")
        if not isinstance(document[section], dict):
            raise ConfigError(f"{section}: must be a mapping")
        extra = sorted(set(document[section]) - set(keys))
        if extra:
            raise ConfigError(f"{section}.{extra[0]}: unknown key (expected {', '.join(keys)})")
        missing = [key for key in keys if key not in document[section]]
        if missing:
            raise ConfigError(f"{section}.{missing[0]}: missing")
    plant, fact, weights = document["plant"], document["factorization"], document["weights"]
    reduction, disc = document["reduction"], document["discretization"]
    numerator = _numbers("plant.numerator", plant["numerator"])
    denominator = _numbers("plant.denominator", plant["denominator"])
    if not numerator or not denominator or denominator[0] == 0.0:
        raise ConfigError("plant.denominator: leading coefficient must be non-zero")
    if denominator[-1] != 0.0:
        raise ConfigError("plant.denominator: must end in 0 (the plant integrator that P2 takes over) "
                          f"(got {denominator[-1]!r})")
    if len(numerator) >= len(denominator):
        raise ConfigError("plant.numerator: the plant must be strictly proper")
    order = whole_number("reduction.order", reduction["order"], 1)
    if reduction["method"] not in REDUCTION_METHODS:
        raise ConfigError(f"reduction.method: must be one of {', '.join(REDUCTION_METHODS)} "
                          f"(got {reduction['method']!r})")
    if disc["method"] not in DISCRETIZATION_METHODS:
        raise ConfigError(f"discretization.method: must be one of {', '.join(DISCRETIZATION_METHODS)} "
                          f"(got {disc['method']!r})")
    slow = non_negative("reduction.slow_mode_limit", reduction["slow_mode_limit"])
    fast = positive("reduction.fast_mode_limit", reduction["fast_mode_limit"])
    if fast <= slow:
        raise ConfigError(f"reduction.fast_mode_limit: must be > slow_mode_limit (got {fast!r})")
    return DesignInputs(
        plant_numerator=numerator, plant_denominator=denominator,
        output_gain=positive("plant.output_gain", plant["output_gain"]),
        a=positive("factorization.a", fact["a"]),
        rho=positive("weights.rho", weights["rho"]),
        sensitivity_poles=_numbers("weights.sensitivity_poles", weights["sensitivity_poles"], _negative),
        complementary_gain=positive("weights.complementary_gain", weights["complementary_gain"]),
        complementary_zeros=_numbers("weights.complementary_zeros", weights["complementary_zeros"], _negative),
        complementary_proper_pole=positive("weights.complementary_proper_pole", weights["complementary_proper_pole"]),
        control_weight=positive("weights.control_weight", weights["control_weight"]),
        reduced_order=order, reduction_method=reduction["method"], slow_mode_limit=slow,
        fast_mode_limit=fast,
        sample_period=positive("discretization.sample_period", disc["sample_period"]),
        discretization_method=disc["method"])


# The design file's key of each DesignInputs field
FILE_KEYS = {"plant_numerator": "plant.numerator", "plant_denominator": "plant.denominator",
             "output_gain": "plant.output_gain", "a": "factorization.a",
             **{name: f"weights.{name}" for name in _SCHEMA["weights"]},
             "reduced_order": "reduction.order", "reduction_method": "reduction.method",
             "slow_mode_limit": "reduction.slow_mode_limit", "fast_mode_limit": "reduction.fast_mode_limit",
             "sample_period": "discretization.sample_period", "discretization_method": "discretization.method"}


def load_design(path, **changes) -> DesignInputs:
    """Read and validate a design file, with ``changes`` (DesignInputs fields) to its values checked
    as the file's are; every error is one line starting with the file name or the change."""
    path = Path(path)
    document = read_yaml(path)
    try:
        inputs = parse_design(document)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    if not changes:
        return inputs
    for name, value in changes.items():
        if name not in FILE_KEYS:
            raise ConfigError(f"{name}: not a design input (expected one of {', '.join(FILE_KEYS)})")
        section, key = FILE_KEYS[name].split(".")
        document[section][key] = list(value) if isinstance(value, (tuple, list, np.ndarray)) else value
    try:
        return parse_design(document)
    except ConfigError as error:
        text = str(error)
        for name, key in FILE_KEYS.items():
            if text.startswith(key) and text[len(key):len(key) + 1] in (":", "["):
                raise ConfigError(f"{name}{text[len(key):]}") from None   # "rho: must be > 0 (got -1.0)"
        raise


# -------------------------------------------------------------------------------------------
# Blocks and the modified generalized plant


@dataclass(frozen=True)
class Blocks:
    """The transfer functions of section 4 (python-control TransferFunction, continuous)."""

    P: ct.TransferFunction       # u -> y_p (m), eq. (2)
    P1: ct.TransferFunction      # P / P2, eq. (17) with eq. (2)'s numerator
    P2: ct.TransferFunction      # (s + a)/s, eq. (18)
    Ws_hat: ct.TransferFunction  # Ŵ_S, eq. (20)
    Ws: ct.TransferFunction      # W_S = Ŵ_S P2
    WT: ct.TransferFunction      # W_T of eq. (19) made biproper
    WT_improper: tuple           # (numerator, denominator) of eq. (19) as printed
    control_weight: float        # ε


def blocks(inputs: DesignInputs) -> Blocks:
    """P, P1 = P/P2, P2, Ŵ_S, W_S and the proper W_T from the design inputs."""
    num = np.asarray(inputs.plant_numerator, dtype=float)
    den = np.asarray(inputs.plant_denominator, dtype=float)
    a = inputs.a
    # P / P2 = num s / (den (s + a)); den = s * den_reduced, so P1 = num / (den_reduced (s + a))
    P1 = ct.tf(num, np.polymul(den[:-1], [1.0, a]))
    P2 = ct.tf([1.0, a], [1.0, 0.0])
    Ws_hat = ct.tf([inputs.rho], np.real(np.poly(inputs.sensitivity_poles)))
    wt_num = inputs.complementary_gain * np.real(np.poly(inputs.complementary_zeros))
    excess = len(inputs.complementary_zeros)       # W_T of eq. (19) has no poles
    p = inputs.complementary_proper_pole
    wt_den = np.real(np.poly([-p] * excess)) / p ** excess if excess else np.array([1.0])  # (1 + s/p)^n
    return Blocks(P=ct.tf(num, den), P1=P1, P2=P2, Ws_hat=Ws_hat, Ws=Ws_hat * P2,
                  WT=ct.tf(wt_num, wt_den), WT_improper=(tuple(wt_num), (1.0,)),
                  control_weight=inputs.control_weight)


def _realization(system) -> tuple:
    """(A, B, C, D) of a SISO transfer function of order >= 1 (scipy's controllable canonical
    form): the block realizations of eqs. (8)-(11)."""
    num, den = ct.tfdata(system)
    A, B, C, D = scipy.signal.tf2ss(np.asarray(num[0][0], dtype=float), np.asarray(den[0][0], dtype=float))
    if A.size == 0:
        raise ValueError("a block of the generalized plant must have at least one state")
    return (np.asarray(A, dtype=float), np.asarray(B, dtype=float).reshape(-1, 1),
            np.asarray(C, dtype=float).reshape(1, -1), np.asarray(D, dtype=float).reshape(1, 1))


def generalized_plant(parts: Blocks) -> ct.StateSpace:
    """The modified generalized plant of eqs. (12)-(16), inputs [w, u], outputs [z1, z2, z3, y].

    State x = [x_P1, x_P2, x_Ŵs, x_WT]. With v = P1 u and e = w - v:
      y  = P2 e                       (measurement: the tracking error of P = P1 P2)
      z1 = Ŵ_S y = Ŵ_S P2 (w - P1 u)  (W_S S w in closed loop)
      z2 = W_T v = W_T P1 u           (W_T T w in closed loop), eq. (6)
      z3 = ε u                        (added: makes D12 full column rank)
    Rows 1 to 3 of A and B and rows z1 and y of C and D are eqs. (13)-(16) as printed (with
    D11 = D_Ŵs D_P2, which eq. (16) prints as D_Ŵs; D_P2 = 1 here). The W_T rows differ from
    the printed ones, which feed W_T with D_P2 u (z2 = W_T u) instead of P1's output.
    """
    A1, B1, C1, D1 = _realization(parts.P1)
    A2, B2, C2, D2 = _realization(parts.P2)
    As, Bs, Cs, Ds = _realization(parts.Ws_hat)
    At, Bt, Ct, Dt = _realization(parts.WT)
    n1, n2, ns, nt = len(A1), len(A2), len(As), len(At)
    Z = np.zeros
    A = np.block([
        [A1, Z((n1, n2)), Z((n1, ns)), Z((n1, nt))],
        [-B2 @ C1, A2, Z((n2, ns)), Z((n2, nt))],
        [-Bs @ D2 @ C1, Bs @ C2, As, Z((ns, nt))],
        [Bt @ C1, Z((nt, n2)), Z((nt, ns)), At]])
    B = np.block([
        [Z((n1, 1)), B1],
        [B2, -B2 @ D1],
        [Bs @ D2, -Bs @ D2 @ D1],
        [Z((nt, 1)), Bt @ D1]])
    C = np.block([
        [-Ds @ D2 @ C1, Ds @ C2, Cs, Z((1, nt))],
        [Dt @ C1, Z((1, n2)), Z((1, ns)), Ct],
        [Z((1, n1 + n2 + ns + nt))],
        [-D2 @ C1, C2, Z((1, ns)), Z((1, nt))]])
    D = np.block([
        [Ds @ D2, -Ds @ D2 @ D1],
        [Z((1, 1)), Dt @ D1],
        [Z((1, 1)), np.array([[parts.control_weight]])],
        [D2, -D2 @ D1]])
    return ct.ss(A, B, C, D, inputs=["w", "u"], outputs=["z1", "z2", "z3", "y"])


# -------------------------------------------------------------------------------------------
# Reduction


def _split(A, B, C, select):
    """Block-diagonalize (A, B, C) into the modes where select(eigenvalue) is True and the rest.

    Ordered real Schur form, then the Sylvester equation that removes the coupling block.
    Returns ((A1, B1, C1), (A2, B2, C2)) with A1 holding the selected modes.
    """
    T, U, count = scipy.linalg.schur(A, output="real", sort=select)
    if count in (0, len(A)):
        part = (T, U.T @ B, C @ U)
        empty = (np.zeros((0, 0)), np.zeros((0, B.shape[1])), np.zeros((C.shape[0], 0)))
        return (part, empty) if count else (empty, part)
    A11, A12, A22 = T[:count, :count], T[:count, count:], T[count:, count:]
    X = scipy.linalg.solve_sylvester(A11, -A22, -A12)   # A11 X - X A22 = -A12
    Bt, Ct = U.T @ B, C @ U
    B1 = Bt[:count] - X @ Bt[count:]
    C2 = Ct[:, count:] + Ct[:, :count] @ X
    return (A11, B1, Ct[:, :count]), (A22, Bt[count:], C2)


@dataclass
class Reduction:
    system: ct.StateSpace        # the reduced controller (continuous)
    residualized: list           # poles removed by singular perturbation (rad/s, complex)
    kept_exactly: list           # slow poles kept as they are
    hankel_singular_values: list # of the part that balanced truncation reduced
    intermediate_order: int      # order after residualization (before balanced truncation)


def hankel_singular_values(A, B, C) -> list:
    """Hankel singular values of a stable (A, B, C), largest first: sqrt(eig(Wc Wo)) from the
    Lyapunov Gramians; the tiny values of (nearly) cancelled modes are clipped at 0."""
    Wc = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    Wo = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    values = np.sqrt(np.clip(np.real(np.linalg.eigvals(Wc @ Wo)), 0.0, None))
    return [float(v) for v in sorted(values, reverse=True)]


def reduce_controller(K: ct.StateSpace, order: int, slow_limit: float, fast_limit: float) -> Reduction:
    """Order-``order`` approximation of a stable controller K.

    Modes with |pole| > fast_limit are residualized (their DC contribution goes into D: they
    act instantaneously at any frequency the loop uses); modes with |pole| < slow_limit are
    kept exactly (the near-integrator: its Hankel singular value dominates and balanced
    truncation of an ill-conditioned Gramian would only blur it); the rest, a stable and
    well-conditioned system, is reduced by balanced truncation (control.balred, 'truncate').
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (K.A, K.B, K.C, K.D))
    poles = np.linalg.eigvals(A)
    if np.any(poles.real >= 0.0):
        raise ValueError(f"controller has poles in the closed right half plane: {poles[poles.real >= 0]}")
    fast, rest = _split(A, B, C, lambda re, im: abs(complex(re, im)) > fast_limit)
    residualized = sorted(np.linalg.eigvals(fast[0]).tolist(), key=abs) if len(fast[0]) else []
    if len(fast[0]):
        D = D - fast[2] @ np.linalg.solve(fast[0], fast[1])
    slow, middle = _split(*rest, lambda re, im: abs(complex(re, im)) < slow_limit)
    n_slow, n_mid = len(slow[0]), len(middle[0])
    if order < n_slow:
        raise ValueError(f"order {order} is below the {n_slow} slow modes kept exactly")
    intermediate = n_slow + n_mid
    hsv = []
    if n_mid:
        mid = ct.ss(*middle, np.zeros_like(D))
        hsv = hankel_singular_values(*middle)
        if order - n_slow < n_mid:
            mid = ct.balred(mid, order - n_slow, method="truncate")
        middle = (np.asarray(mid.A), np.asarray(mid.B), np.asarray(mid.C))
    blocks_ = [part for part in (slow, middle) if len(part[0])]
    Ar = scipy.linalg.block_diag(*[part[0] for part in blocks_])
    Br = np.vstack([part[1] for part in blocks_])
    Cr = np.hstack([part[2] for part in blocks_])
    return Reduction(ct.ss(Ar, Br, Cr, D), residualized,
                     sorted(np.linalg.eigvals(slow[0]).tolist(), key=abs) if n_slow else [], hsv, intermediate)


def discretize(system: ct.StateSpace, period: float, method: str = "bilinear") -> tuple:
    """(A, B, C, D) of the discrete controller (scipy.signal.cont2discrete)."""
    A, B, C, D, _ = scipy.signal.cont2discrete(
        (np.asarray(system.A), np.asarray(system.B), np.asarray(system.C), np.asarray(system.D)),
        period, method=method)
    return tuple(np.asarray(m, dtype=float) for m in (A, B, C, D))


# -------------------------------------------------------------------------------------------
# Loop analysis on the linear nominal plant


def continuous_margins(controller, plant, w_min=1e-3, w_max=1e6) -> dict:
    """Margins of L(s) = C(s) P(s), both continuous LTI systems."""
    C, P = frequency_function(controller), frequency_function(plant)
    return loop_margins(lambda w: C(1j * w) * P(1j * w), w_min, w_max)


def plant_zoh(plant, period: float) -> tuple:
    """(A, B, C, D) of the plant P discretized with a zero-order hold at ``period``."""
    A, B, C, D = ct.ssdata(ct.ss(plant))
    A, B, C, D, _ = scipy.signal.cont2discrete((A, B, C, D), period, method="zoh")
    return A, B, C, D


def discrete_margins(controller: tuple, plant, period: float, w_min=1e-3) -> dict:
    """Margins of L(z) = C(z) P_zoh(z) on the unit circle up to the Nyquist frequency (where L is real)."""
    C, P = state_space_function(*controller), state_space_function(*plant_zoh(plant, period))
    nyquist = math.pi / period
    return loop_margins(lambda w: C(np.exp(1j * w * period)) * P(np.exp(1j * w * period)), w_min, nyquist,
                        nyquist=True)


def closed_loop_discrete(controller: tuple, plant: ct.TransferFunction, period: float) -> np.ndarray:
    """Poles of the sampled loop: ZOH plant, discrete controller on e = r - y_p, u = C x + D e."""
    Ap, Bp, Cp, Dp = plant_zoh(plant, period)
    Ac, Bc, Cc, Dc = controller
    if np.any(Dp):
        raise ValueError("plant must be strictly proper")
    A = np.block([[Ap - Bp @ Dc @ Cp, Bp @ Cc], [-Bc @ Cp, Ac]])
    return np.linalg.eigvals(A)


def closed_loop_continuous(controller, plant) -> np.ndarray:
    """Poles of the continuous loop C P with unity negative feedback."""
    return np.asarray(ct.feedback(ct.ss(controller) * ct.ss(plant), 1).poles())


def mixed_sensitivity_peak(controller, parts: Blocks, w) -> dict:
    """Peaks over the grid w of |[W_S S; W_T T]| (two_block), of |ε K S| (the added control
    channel) and of the three together, for the loop of ``controller`` on the plant P."""
    s = 1j * np.asarray(w, dtype=float)
    K = frequency_function(controller)(s)
    P = frequency_function(parts.P)(s)
    S = 1.0 / (1.0 + K * P)
    T = K * P * S
    ws = np.abs(frequency_function(parts.Ws)(s) * S)
    wt = np.abs(frequency_function(parts.WT)(s) * T)
    eps = np.abs(parts.control_weight * K * S)
    return {"two_block": float(np.max(np.hypot(ws, wt))),
            "three_block": float(np.max(np.sqrt(ws ** 2 + wt ** 2 + eps ** 2))),
            "sensitivity": float(np.max(ws)), "complementary": float(np.max(wt)), "control": float(np.max(eps))}


# -------------------------------------------------------------------------------------------
# The pipeline


@dataclass
class DesignResult:
    inputs: DesignInputs
    parts: Blocks
    generalized: ct.StateSpace
    gamma: float
    full: ct.StateSpace               # hinfsyn's controller, e_m (m) -> u
    reduction: Reduction
    reduced: ct.StateSpace            # continuous, order inputs.reduced_order
    discrete: tuple                   # (A, B, C, D) at inputs.sample_period
    analysis: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


def _gain_error(full, reduced, crossover: float) -> dict:
    """Gain of the reduced over the full controller (dB): at crossover and worst in [ωc/√10, ωc √10]."""
    band = np.logspace(math.log10(crossover) - 0.5, math.log10(crossover) + 0.5, 201)
    points = 1j * np.concatenate([[crossover], band])
    ratio = frequency_function(reduced)(points) / frequency_function(full)(points)
    errors = 20.0 * np.log10(np.abs(ratio))
    worst = 1 + int(np.argmax(np.abs(errors[1:])))
    return {"at_crossover_db": float(errors[0]), "phase_at_crossover_deg": float(np.degrees(np.angle(ratio[0]))),
            "worst_in_band_db": float(errors[worst]), "worst_frequency_rad_s": float(band[worst - 1])}


def analyse(controller_c, controller_d, parts: Blocks, period: float) -> dict:
    """Margins (continuous and sampled), closed-loop poles of a controller on the nominal plant."""
    poles_c = closed_loop_continuous(controller_c, parts.P)
    poles_d = closed_loop_discrete(controller_d, parts.P, period)
    return {"continuous": continuous_margins(controller_c, parts.P),
            "discrete": discrete_margins(controller_d, parts.P, period),
            "closed_loop_max_real_part": float(np.max(poles_c.real)),
            "closed_loop_discrete_max_modulus": float(np.max(np.abs(poles_d)))}


@contextlib.contextmanager
def single_threaded_slycot():
    """Run SLICOT with one OpenBLAS thread (best effort; no-op when the library is not found).

    slycot's wheel bundles its own OpenBLAS. On a busy 2-core machine its worker threads make
    the small SB10AD problem take 2 to 7 s instead of 0.2 s (measured), so synthesis runs
    single-threaded; the previous thread count is restored afterwards.
    """
    libraries = []
    try:
        import slycot
        folder = os.path.join(os.path.dirname(os.path.dirname(slycot.__file__)), "slycot.libs")
        for path in sorted(glob.glob(os.path.join(folder, "libscipy_openblas*.so"))):
            library = ctypes.CDLL(path)
            libraries.append((library, library.scipy_openblas_get_num_threads()))
            library.scipy_openblas_set_num_threads(1)
    except (ImportError, OSError, AttributeError):
        pass
    try:
        yield
    finally:
        for library, threads in libraries:
            library.scipy_openblas_set_num_threads(threads)


def design(inputs: DesignInputs) -> DesignResult:
    """Run the whole pipeline; timings (s) of synthesis, reduction and discretization included.
    ConfigError when SB10AD finds no controller (the plant has to have one integrator, which P2
    takes over, and no other pole or zero on the imaginary axis)."""
    from slycot.exceptions import SlycotError
    if len(inputs.plant_denominator) < 2 or inputs.plant_denominator[-2] == 0.0:
        raise ConfigError("the plant has more than one integrator (a double pole at s = 0: no motor damping "
                          "k_a?); P2 = (s + a)/s takes over exactly one")
    parts = blocks(inputs)
    G = generalized_plant(parts)
    with single_threaded_slycot():
        started = time.perf_counter()
        try:
            K, _, gamma, _ = ct.hinfsyn(G, 1, 1)
        except SlycotError as error:
            reason = " ".join(str(error).replace("::", "").split())
            raise ConfigError(f"hinfsyn (SLICOT SB10AD) finds no controller for this plant and these weights: "
                              f"{reason}") from None
        synthesis = time.perf_counter() - started
    started = time.perf_counter()
    reduction = reduce_controller(K, inputs.reduced_order, inputs.slow_mode_limit, inputs.fast_mode_limit)
    reducing = time.perf_counter() - started
    started = time.perf_counter()
    discrete = discretize(reduction.system, inputs.sample_period, inputs.discretization_method)
    discretizing = time.perf_counter() - started
    result = DesignResult(inputs, parts, G, float(gamma), K, reduction, reduction.system, discrete,
                          timings={"synthesis_s": synthesis, "reduction_s": reducing,
                                   "discretization_s": discretizing})
    analysis = analyse(reduction.system, discrete, parts, inputs.sample_period)
    full_margins = continuous_margins(K, parts.P)
    analysis["full_order_continuous"] = full_margins
    analysis["gain_error"] = _gain_error(K, reduction.system, full_margins["crossover_rad_s"])
    w = np.logspace(-3, 6, 3000)
    analysis["norm_full"] = mixed_sensitivity_peak(K, parts, w)
    analysis["norm_reduced"] = mixed_sensitivity_peak(reduction.system, parts, w)
    result.analysis = analysis
    return result


# -------------------------------------------------------------------------------------------
# The paper's controller, eq. (21)

PAPER_EQ21 = ((2183.5528, 852531.35, 722098600.0, 114823090000.0, 27193658000000.0),
              (1.0, 597.88482, 433674.55, 116623830.0, 2332305.0))
EQ17_NUMERATOR = (5608.0, 785244.0)


def paper_controller() -> ct.TransferFunction:
    return ct.tf(*PAPER_EQ21)


def balanced_realization(system, slow_limit: float = 1.0) -> ct.StateSpace:
    """A well-scaled realization of a stable SISO system: slow modes kept apart, the rest balanced."""
    K = ct.ss(system)
    return reduce_controller(K, K.nstates, slow_limit, math.inf).system


def paper_finding(period: float = 200e-6) -> dict:
    """Eq. (21) on the plant of eq. (2) and on the plant of eq. (17)'s numerator: stability, margins."""
    C = balanced_realization(paper_controller())
    Cd = discretize(C, period, "bilinear")
    finding = {}
    for label, numerator in (("eq2", DesignInputs().plant_numerator), ("eq17", EQ17_NUMERATOR)):
        plant = ct.tf(numerator, DesignInputs().plant_denominator)
        poles = closed_loop_continuous(C, plant)
        poles_d = closed_loop_discrete(Cd, plant, period)
        finding[label] = {
            "numerator": list(numerator),
            "stable": bool(np.max(poles.real) < 0), "closed_loop_max_real_part": float(np.max(poles.real)),
            "discrete_stable": bool(np.max(np.abs(poles_d)) < 1),
            "closed_loop_discrete_max_modulus": float(np.max(np.abs(poles_d))),
            "continuous": continuous_margins(C, plant), "discrete": discrete_margins(Cd, plant, period)}
    return finding
