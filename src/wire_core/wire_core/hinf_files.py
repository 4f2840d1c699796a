"""The H-infinity design's coefficient files (``wire-sim design``): the ``lti`` document of a
design with its provenance, the paper's eq. (21) as one, and the deterministic YAML they are
written in (keys in order, floats as ``repr``: reruns are byte-identical).
"""

import math

import numpy as np
import scipy

import control as ct

from .hinf import PAPER_EQ21, DesignResult, balanced_realization, discretize, paper_controller, paper_finding


def _matrix(m) -> list:
    return [[float(v) for v in row] for row in np.atleast_2d(np.asarray(m, dtype=float))]


def _margins_doc(m: dict) -> dict:
    keys = ("gain_margin_db", "gain_margin_frequency_rad_s", "lower_gain_margin_db", "phase_margin_deg",
            "crossover_rad_s", "gain_crossovers_rad_s", "phase_crossovers_rad_s")
    return {key: m[key] for key in keys}


def tool_versions() -> dict:
    import slycot
    return {"python-control": ct.__version__, "slycot": slycot.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__}


def _poles(values) -> list:
    return [[float(complex(p).real), float(complex(p).imag)] for p in values]


def controller_document(result: DesignResult, design_file: str | None = None, plant_source: dict | None = None) -> dict:
    """The lti coefficient file of a design: discrete 4th-order controller e_m -> u, provenance.
    ``plant_source``: {parameters} (and {file, sha256} of the plant parameter file) of the 2-mass
    plant the design's plant is eq. (1) of, instead of the design file's transfer function."""
    inputs, analysis = result.inputs, result.analysis
    A, B, C, D = result.discrete
    plant = {"numerator": list(inputs.plant_numerator), "denominator": list(inputs.plant_denominator),
             "input": "u, normalized command (1 = 17 N)", "output": "y_p, wire position (m)",
             "output_gain_rad_per_m": inputs.output_gain}
    if plant_source is not None:
        plant = {**plant_source, "transfer_function": "eq. (1) of these 2-mass parameters", **plant}
    provenance = {
        "generator": "wire-sim design hinf (wire_core.hinf.design)",
        "design_file": design_file,
        "plant": plant,
        "factorization": {"a": inputs.a, "P2": "(s + a)/s", "P1": "P/P2"},
        "weights": {"rho": inputs.rho, "sensitivity": "W_S = rho / prod(s - p) * P2",
                    "sensitivity_poles": list(inputs.sensitivity_poles),
                    "complementary": "W_T = gain prod(s - z) / (1 + s/p)^n",
                    "complementary_gain": inputs.complementary_gain,
                    "complementary_zeros": list(inputs.complementary_zeros),
                    "complementary_proper_pole": inputs.complementary_proper_pole,
                    "control_weight": inputs.control_weight},
        "synthesis": {"tool": "control.hinfsyn (SLICOT SB10AD)", "gamma": result.gamma,
                      "order": int(result.full.nstates),
                      "norm_two_block": analysis["norm_full"]["two_block"]},
        "reduction": {"method": "residualize |p| > fast_mode_limit, keep |p| < slow_mode_limit, "
                                "balanced truncation (control.balred) of the rest",
                      "fast_mode_limit": inputs.fast_mode_limit, "slow_mode_limit": inputs.slow_mode_limit,
                      "residualized_poles": _poles(result.reduction.residualized),
                      "order_after_residualization": result.reduction.intermediate_order,
                      "order": int(result.reduced.nstates),
                      "hankel_singular_values": result.reduction.hankel_singular_values,
                      "gain_error": result.analysis["gain_error"],
                      "continuous_poles": _poles(sorted(np.linalg.eigvals(result.reduced.A).tolist(),
                                                        key=lambda p: (abs(p), p.imag))),
                      "continuous_zeros": _poles(sorted(np.asarray(result.reduced.zeros()).tolist(),
                                                        key=lambda p: (abs(p), p.imag)))},
        "discretization": {"method": inputs.discretization_method, "sample_period": inputs.sample_period},
        "loop": {"plant": "linear nominal plant, eq. (2)" if plant_source is None else
                 f"linear plant of {plant_source.get('file', 'the given 2-mass parameters')}",
                 "continuous": _margins_doc(analysis["continuous"]),
                 "discrete_zoh_plant": _margins_doc(analysis["discrete"]),
                 "closed_loop_discrete_max_modulus": analysis["closed_loop_discrete_max_modulus"],
                 "closed_loop_continuous_max_real_part": analysis["closed_loop_max_real_part"]},
        "tools": tool_versions(),
    }
    if design_file is None:
        del provenance["design_file"]
    return {"law": "lti", "sample_period": inputs.sample_period,
            "coefficients": {"A": _matrix(A), "B": _matrix(B), "C": _matrix(C), "D": _matrix(D),
                             "error_scale": inputs.error_scale,
                             "discretization_period": inputs.sample_period},
            "provenance": provenance}


def paper_document(period: float = 200e-6, output_gain: float = 200.0) -> dict:
    """Eq. (21) as an lti coefficient file: bilinear at ``period``, provenance with the finding."""
    C = balanced_realization(paper_controller())
    A, B, Cm, D = discretize(C, period, "bilinear")
    finding = paper_finding(period)
    summary = {}
    for label, data in finding.items():
        summary[label] = {"numerator": data["numerator"], "closed_loop_stable": data["stable"],
                          "closed_loop_max_real_part": data["closed_loop_max_real_part"],
                          "sampled_loop_stable": data["discrete_stable"],
                          "closed_loop_discrete_max_modulus": data["closed_loop_discrete_max_modulus"],
                          "continuous": _margins_doc(data["continuous"]),
                          "discrete_zoh_plant": _margins_doc(data["discrete"])}
    return {"law": "lti", "sample_period": period,
            "coefficients": {"A": _matrix(A), "B": _matrix(B), "C": _matrix(Cm), "D": _matrix(D),
                             "error_scale": 1.0 / output_gain, "discretization_period": period},
            "provenance": {
                "generator": "wire-sim design hinf_paper (wire_core.hinf_files.paper_document)",
                "source": "paper eq. (21), continuous 4th-order H-infinity controller, e_m (m) -> u",
                "numerator": list(PAPER_EQ21[0]), "denominator": list(PAPER_EQ21[1]),
                "realization": "slow mode kept apart, the rest balanced (wire_core.hinf.balanced_realization)",
                "discretization": {"method": "bilinear", "sample_period": period},
                "finding": summary,
                "tools": tool_versions()}}


def _scalar(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        mantissa, e, exponent = text.partition("e")
        if "." not in mantissa:   # YAML 1.1 (PyYAML) reads a float only with a dot: 8e-09 -> 8.0e-09
            mantissa += ".0"
        return mantissa + e + exponent
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {value!r}")


def _flow(value) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    return _scalar(value)


def _emit(value, indent: int, lines: list) -> None:
    pad = "  " * indent
    for key, item in value.items():
        if isinstance(item, dict):
            lines.append(f"{pad}{key}:")
            _emit(item, indent + 1, lines)
        elif isinstance(item, (list, tuple)) and item and all(isinstance(v, (list, tuple)) for v in item) \
                and len(item) > 1:
            lines.append(f"{pad}{key}:")
            lines.extend(f"{pad}  - {_flow(row)}" for row in item)
        else:
            lines.append(f"{pad}{key}: {_flow(item)}")


def dump_yaml(document: dict, header: str = "") -> str:
    """Deterministic YAML: keys in insertion order, floats as repr, matrices one row per line."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    _emit(document, 0, lines)
    return "\n".join(lines) + "\n"


HEADER = ("Generated by `wire-sim design hinf` from {source}; do not edit by hand.\n"
          "Discrete LTI controller (law lti): e_m = error_scale (r - y), u = C x + D e_m, x+ = A x + B e_m.\n"
          "See docs/hinf-design.md.")
PAPER_HEADER = ("Generated by `wire-sim design hinf_paper`: the paper's eq. (21), bilinear at the DSP period.\n"
                "Do not edit by hand. Closed loop on eq. (2)'s plant is UNSTABLE: see provenance.finding\n"
                "and docs/hinf-design.md. Kept for the comparison only.")
