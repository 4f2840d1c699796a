"""Identification of the wire actuator from a recorded experiment (paper section 2, eqs. 1-2;
docs/identification.md). numpy, scipy and the compiled plant.

The record (``record.Recording``): per sample the time, the command u actually applied
(normalized, after the DAC), the motor position y_m (m) and the output angle y (rad), either the
plant's exact positions (a simulation's /wire/joint_states) or the DSP's readings (/dsp/adc,
quantized and noisy), and, when known, the excitation r added at the actuator input of the
stabilizing loop (``excitation.ExcitedLaw``). The estimators, a module each:

* ``response.frequency_response``: u -> y_m and u -> y_p = y / k_t with coherence, the
  excitation r as the instrument of the closed loop (joint input-output approach).
* ``transfer_function.fit_transfer_function``: eq. (2)'s structure fitted to that response, and
  M, L, k_a, k_j, d_j from it (k_f the free scale). The best linear approximation of a plant with
  backlash: the motor side comes out right, the wire's parameters tens of per cent off.
* ``two_mass.fit_two_mass``: the nonlinear 2-mass model (friction, backlash, tension-only wire)
  in the time domain, linear in its parameters; needs the plant's exact positions.
* ``friction.friction_and_backlash``: Coulomb friction and backlash from the slow triangle test.
* ``output_error.fit_output_error``: the nonlinear 2-mass model fitted to the DSP's readings by
  output error, the compiled plant replaying the applied command for many parameter sets at once.
* ``outliers.without_outliers``: the DSP's wild readings found and left out, before any fit.
* ``procedure.identify``: all of these on one excitation record and one triangle record.

What they return is in ``results``. Every public name is re-exported here, as python-control
re-exports its modules' functions (``_models`` too: the report's figures draw eq. (2)'s structure).
"""

from .record import FORCE_CONSTANT, SATURATED, SATURATED_SHARE, Recording, refuse_clipped, refuse_saturated
from .results import (TWO_MASS, resonance, FrequencyResponse, TransferFunctionFit, TwoMassFit, FrictionBacklash,
                      ReplayedRecord, OutputErrorFit, Identification)
from .response import frequency_response, excitation_response
from .transfer_function import COEFFICIENTS, PHYSICAL, fit_transfer_function, _models
from .two_mass import fit_two_mass
from .friction import sweep_windows, friction_and_backlash, steady_mask
from .output_error import starting_guesses, fit_output_error, noise_floor, OUTPUT_ERROR_ITERATIONS
from .outliers import wild_readings, without_outliers
from .procedure import identify

__all__ = ["FORCE_CONSTANT", "SATURATED", "SATURATED_SHARE", "Recording", "refuse_clipped", "refuse_saturated",
           "TWO_MASS", "resonance",
           "FrequencyResponse", "TransferFunctionFit", "TwoMassFit", "FrictionBacklash", "ReplayedRecord",
           "OutputErrorFit", "Identification", "frequency_response", "excitation_response", "COEFFICIENTS", "PHYSICAL",
           "fit_transfer_function", "_models", "fit_two_mass", "sweep_windows", "friction_and_backlash", "steady_mask",
           "starting_guesses", "fit_output_error", "noise_floor", "OUTPUT_ERROR_ITERATIONS", "wild_readings",
           "without_outliers", "identify"]
