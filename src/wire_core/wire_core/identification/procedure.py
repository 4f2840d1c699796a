"""The identification procedure: which estimators run on which records (``identify``)."""

import numpy as np

from ..excitation import Triangle
from ..plant import PlantParameters
from ..validation import ConfigError
from .friction import friction_and_backlash, steady_mask
from .outliers import without_outliers
from .output_error import OUTPUT_ERROR_ITERATIONS, fit_output_error
from .record import FORCE_CONSTANT, Recording, _fail, refuse_clipped, refuse_saturated
from .response import excitation_response
from .results import TWO_MASS, Identification, TransferFunctionFit
from .transfer_function import fit_transfer_function
from .two_mass import fit_two_mass

__all__ = ["identify"]


def _for_record(name: str, function, *args):
    """function(*args), its refusal naming the record it was about."""
    try:
        return function(*args)
    except ConfigError as error:
        _fail(f"{name}: {str(error).removeprefix('identification: ')}")


def identify(excitation_record: Recording, signal, triangle_record: Recording | None, triangle: Triangle | None,
             sweep: Triangle | None = None, force_constant: float = FORCE_CONSTANT,
             max_iterations: int = OUTPUT_ERROR_ITERATIONS, base: PlantParameters | None = None) -> Identification:
    """``_identify``, whose linear algebra on a degenerate record (a singular or non-finite system:
    a fit that does not converge) is one line saying what to record instead."""
    try:
        return _identify(excitation_record, signal, triangle_record, triangle, sweep, force_constant, max_iterations,
                         base)
    except np.linalg.LinAlgError as error:
        _fail(f"a fit does not converge on these records ({error}): record with more amplitude or a longer run, "
              "or a better sensor")


def _identify(excitation_record: Recording, signal, triangle_record: Recording | None, triangle: Triangle | None,
              sweep: Triangle | None = None, force_constant: float = FORCE_CONSTANT,
              max_iterations: int = OUTPUT_ERROR_ITERATIONS, base: PlantParameters | None = None) -> Identification:
    """The paper's identification: the response (over the steady parts of ``sweep`` when the
    excitation rode on one) and its eq. (2) fit, then the plant:

    * from the plant's exact positions (``Recording.readings`` False): the two-mass fit of the
      excitation record, friction and backlash from the triangle record when there is one;
    * from the DSP's readings: the output-error fit (``output_error.fit_output_error``) of the
      excitation record and the triangle record together, started from a guess the records give
      (the eq. (2) fit's plant among its candidates).

    Refused: an excitation record without its excitation (the closed loop needs it as the
    instrument) and a record whose command is at the actuator's limit in more than
    SATURATED_SHARE of the samples (the loop did not apply the excitation), and readings of a sensor
    that clipped (``refuse_clipped``). ``base`` gives what is not fitted (k_f, F_max, r: the
    recorded run's plant)."""
    if excitation_record.excitation is None:
        _fail("the excitation record has no excitation r: the closed-loop estimate needs it as its instrument")
    for name, record in (("excitation", excitation_record), ("triangle", triangle_record)):
        if record is not None:
            refuse_saturated(name, record)
            refuse_clipped(name, record)
    outliers = {}
    if excitation_record.readings:     # the wild readings left out before any fit (``outliers``)
        excitation_record, outliers["excitation"] = without_outliers(excitation_record)
        if triangle_record is not None:
            triangle_record, outliers["triangle"] = without_outliers(triangle_record)
    keep = None if sweep is None else _for_record("the excitation record's sweep", steady_mask, excitation_record, sweep)
    response = excitation_response(excitation_record, signal, keep=keep)
    if excitation_record.readings:
        try:
            linear_fit = fit_transfer_function(response, force_constant)
        except ConfigError as error:      # the readings' response may be too noisy to fit: no candidate then
            linear_fit = TransferFunctionFit({}, None, 0, float("nan"), None, {}, str(error))
        candidates = [] if linear_fit.parameters is None else [
            {name: getattr(linear_fit.parameters, name) for name in TWO_MASS[:5]}]
        records = [excitation_record] + ([triangle_record] if triangle_record is not None else [])
        fit = fit_output_error(records, signal.band(excitation_record.sample_period), force_constant, candidates,
                               max_iterations, base)
        return Identification(response, linear_fit, None, None, fit.parameters, fit, outliers)
    linear_fit = fit_transfer_function(response, force_constant)
    two_mass = fit_two_mass(excitation_record, force_constant)
    model = two_mass.parameters
    if triangle_record is None:
        return Identification(response, linear_fit, two_mass, None, model)
    friction = _for_record("the triangle record", friction_and_backlash, triangle_record, triangle, model.motor_damping,
                           model.wire_stiffness, model.load_coulomb_friction, force_constant)
    plant = model.replace(coulomb_friction=max(friction.coulomb_friction, 0.0),
                          backlash=max(friction.backlash, 0.0))
    return Identification(response, linear_fit, two_mass, friction, plant)
