"""What the estimators return: one frozen dataclass per estimator, and the resonance of a plant."""

from dataclasses import dataclass, field
import math

import numpy as np

from ..plant import PlantParameters

__all__ = ["TWO_MASS", "resonance", "FrequencyResponse", "TransferFunctionFit", "TwoMassFit", "FrictionBacklash",
           "ReplayedRecord", "OutputErrorFit", "Identification"]

# The physical parameters the time-domain estimators give (k_f is the free scale, fixed).
TWO_MASS = ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping",
            "coulomb_friction", "load_coulomb_friction", "backlash")


def resonance(params: PlantParameters) -> float:
    """rad/s: sqrt(k_j (1/M + 1/L)) (docs/plant-model.md)."""
    return math.sqrt(params.wire_stiffness * (1.0 / params.motor_mass + 1.0 / params.load_mass))


@dataclass(frozen=True)
class FrequencyResponse:
    """u -> y_m and u -> y_p (m per unit command) at ``frequency`` (Hz), continuous-time: the
    DAC's zero-order hold and the command delay are divided out. ``*_coherence`` is the coherence
    of each estimate (1: no noise or distortion uncorrelated with the instrument), ``*_variance``
    the variance of the complex estimate."""

    frequency: np.ndarray
    motor: np.ndarray
    output: np.ndarray
    motor_coherence: np.ndarray
    output_coherence: np.ndarray
    motor_variance: np.ndarray
    output_variance: np.ndarray
    averages: int
    estimator: str

    @property
    def omega(self) -> np.ndarray:
        return 2.0 * math.pi * self.frequency



@dataclass(frozen=True)
class TransferFunctionFit:
    """Eq. (2)'s structure fitted to a response: y_p/u = (b1 s + b0) / (s D(s)) and
    y_m/u = (c2 s^2 + b1 s + b0) / (s D(s)), D = s^3 + a2 s^2 + a1 s + a0 (eq. 1: c2 = k_f/M)."""

    coefficients: dict          # b1, b0, a2, a1, a0, c2
    covariance: np.ndarray      # of the coefficients, in transfer_function.COEFFICIENTS order
    points: int                 # response points fitted
    chi_square: float           # per degree of freedom: 1 if the residuals match the variances
    parameters: PlantParameters | None  # PlantParameters.identified((b1, b0), (1, a2, a1, a0, 0))
    standard_errors: dict       # of M, L, k_a, k_j, d_j and "resonance" (rad/s); {} without parameters
    problem: str = ""           # why there are no parameters: no 2-mass system has these coefficients



@dataclass(frozen=True)
class TwoMassFit:
    """The nonlinear 2-mass model (docs/plant-model.md) fitted to a record."""

    parameters: PlantParameters
    standard_errors: dict     # TWO_MASS names and "resonance" (rad/s): the scatter of the data only,
                              # not the stencils' own error (about 0.04 % on d_j on exact positions)
    motor_rows: int           # equations used: motor sliding, wire in one mode
    load_rows: int            # load sliding, wire in one mode
    residual: tuple           # rms (N) of the motor and the load equations



@dataclass(frozen=True)
class FrictionBacklash:
    """Coulomb friction on the motor and backlash of the wire from constant-speed sweeps."""

    coulomb_friction: float        # N
    coulomb_friction_error: float  # N, standard error over the sweeps
    backlash: float                # m
    backlash_error: float          # m
    speeds: np.ndarray             # m/s, motor speed of each sweep
    forces: np.ndarray             # N, mean actuator force k_f u of each sweep
    stretches: np.ndarray          # m, mean y_m - y_p of each sweep



@dataclass(frozen=True)
class ReplayedRecord:
    """One record replayed by the identified model (``output_error``): the model's positions at
    every sample (motor m, output rad), the sensors' offsets fitted with them, the residuals'
    rms per channel and the rms the readings' own noise has (third differences: ``noise_floor``)."""

    simulated: np.ndarray      # (samples, 2): y_m (m), y = k_t y_p (rad) of the model, before the offsets
    offsets: np.ndarray        # (2,): readings - model, on average: the sensors' zeros
    residual_rms: np.ndarray   # (2,)
    noise_floor: np.ndarray    # (2,)
    zeros: np.ndarray | None = None   # (samples, 2): the sensors' drifting zeros, when fitted so (else ``offsets``)


@dataclass(frozen=True)
class OutputErrorFit:
    """The hybrid 2-mass model fitted to the DSP's readings by output error (``output_error``)."""

    parameters: PlantParameters
    standard_errors: dict      # TWO_MASS names and "resonance": block sandwich (residuals correlated in time)
    naive_errors: dict         # the same from (J^T J)^-1 s^2, for comparison
    start: PlantParameters     # the starting guess, derived from the records themselves
    iterations: int            # Levenberg-Marquardt iterations over all stages
    simulations: int           # plant runs over whole records
    records: tuple             # one ReplayedRecord per record fitted


@dataclass(frozen=True)
class Identification:
    """Everything ``identify`` estimated; ``plant`` is the identified plant. From the plant's exact
    positions: the two-mass fit, with Coulomb friction and backlash from the triangle test when
    there was one (``friction`` None: the two-mass fit's own). From the DSP's readings: the
    output-error fit (``output_error``; ``two_mass`` and ``friction`` None)."""

    response: FrequencyResponse
    linear_fit: TransferFunctionFit
    two_mass: TwoMassFit | None
    friction: FrictionBacklash | None
    plant: PlantParameters
    output_error: OutputErrorFit | None = None
    outliers: dict = field(default_factory=dict)   # record -> (motor's, output's) wild readings left out

    @property
    def estimator(self) -> str:
        """"output error" (readings) or "two-mass fit" (exact positions)."""
        return "output error" if self.output_error is not None else "two-mass fit"

    @property
    def standard_errors(self) -> dict:
        """Of the plant written: TWO_MASS names and "resonance" (friction and backlash from the
        triangle's sweeps when they came from there)."""
        if self.output_error is not None:
            return dict(self.output_error.standard_errors)
        errors = dict(self.two_mass.standard_errors)
        if self.friction is not None:
            errors.update(coulomb_friction=self.friction.coulomb_friction_error, backlash=self.friction.backlash_error)
        return errors
