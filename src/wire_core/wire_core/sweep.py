"""Robustness sweep: a Monte Carlo over plant parameters for each law, on the compiled loop.

A variation is ``name=low:high``: absolute bounds in SI units (``friction=0:12``, N) or bounds
relative to the nominal value (``kj=-30%:+30%``). Samples are drawn uniformly with a seed; every
law sees the same plants. A chunk of samples is one unit of work (``evaluate_chunk``): a plain
function of plain data, so it runs in this process over all cores (numba threads) or on a Dask
worker, with the same result.

Per run, two findings and the metrics, exactly as ``report.run_case`` computes them for one
offline run:

- stable: the output stayed bounded (``bounded``): no divergence, no drift away;
- tracks: stable, and the steady-state error is at most a tolerance (``TOLERANCE`` rad by
  default). A law that never moves the load (friction above what the actuator can push) is
  stable and does not track;
- the tracking metrics of ``metrics.tracking_metrics`` and the high-frequency command RMS,
  when stable.
"""

from dataclasses import dataclass, fields
import math

import numpy as np

from . import closed_loop
from .closed_loop import LoopSetup
from .experiment import TICK, diverged, high_frequency_command_rms
from .laws import build_law
from .metrics import tracking_metrics
from .plant import PlantParameters
from .reference import Reference
from .simulation import Trace
from .validation import ConfigError

ALIASES = {"kj": "wire_stiffness", "dj": "wire_damping", "ka": "motor_damping", "kf": "force_constant",
           "friction": "coulomb_friction", "load_friction": "load_coulomb_friction",
           "motor_mass": "motor_mass", "load_mass": "load_mass", "backlash": "backlash"}
FIELDS = {field.name for field in fields(PlantParameters)}
METRICS = ("steady_state_error", "overshoot_percent", "settling_time", "rms_error", "hf_command_rms")
PERCENTILES = (5, 50, 95)   # the points of each metric's distribution in a summary
TOLERANCE = 0.05            # rad: "tracks" when the steady-state error is at most this (5 % of the 1 rad wave)
DRIFT_TAIL = 0.1            # fraction of a run, at its end, checked for a drift away (bounded)

# How each plant parameter is shown: words, symbol, display unit, display value per SI value.
DISPLAY = {"motor_mass": ("motor mass", "M", "kg", 1.0), "load_mass": ("load mass", "L", "kg", 1.0),
           "motor_damping": ("motor damping", "k_a", "N s/m", 1.0),
           "wire_stiffness": ("wire stiffness", "k_j", "N/m", 1.0),
           "wire_damping": ("wire damping", "d_j", "N s/m", 1.0),
           "force_constant": ("force constant", "k_f", "N per unit command", 1.0),
           "max_force": ("saturation force", "F_max", "N", 1.0),
           "coulomb_friction": ("motor Coulomb friction", "F_c", "N", 1.0),
           "load_coulomb_friction": ("load Coulomb friction", "F_cL", "N", 1.0),
           "backlash": ("backlash", "b", "mm", 1e3), "load_pulley_radius": ("load pulley radius", "r", "mm", 1e3)}


@dataclass(frozen=True)
class Variation:
    """One varied plant parameter: uniform on [low, high] (absolute, SI units)."""

    name: str       # PlantParameters field
    low: float
    high: float

    def label(self) -> str:
        """Axis label: 'wire stiffness k_j [N/m]'."""
        words, symbol, unit, _ = DISPLAY[self.name]
        return f"{words} {symbol} [{unit}]"

    @property
    def scale(self) -> float:
        """Display value per SI value (1e3 for a backlash shown in mm)."""
        return DISPLAY[self.name][3]

    def describe(self) -> str:
        """'wire stiffness k_j in [4226, 7849] N/m'."""
        words, symbol, unit, _ = DISPLAY[self.name]
        return f"{words} {symbol} in [{self.low * self.scale:.4g}, {self.high * self.scale:.4g}] {unit}"


def _bound(text: str, nominal: float, item: str) -> float:
    try:
        if text.endswith("%"):
            return nominal * (1.0 + float(text[:-1]) / 100.0)
        value = float(text)
    except ValueError:
        raise ConfigError(f"--vary: {item!r}: bounds must be numbers or percentages like -30% (got {text!r})") from None
    if not math.isfinite(value):
        raise ConfigError(f"--vary: {item!r}: bounds must be finite (got {text!r})")
    return value


def parse_variations(text: str, base: PlantParameters) -> list[Variation]:
    """'kj=-30%:+30%,friction=0:12' -> [Variation('wire_stiffness', 0.7 k_j, 1.3 k_j), ...]."""
    variations = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, equals, bounds = item.partition("=")
        low_text, colon, high_text = bounds.partition(":")
        if not (equals and colon and low_text and high_text):
            raise ConfigError(f"--vary: expected NAME=LOW:HIGH items separated by commas (got {item!r})")
        field = ALIASES.get(name.strip(), name.strip())
        if field not in FIELDS:
            known = sorted(set(ALIASES) | FIELDS)
            raise ConfigError(f"--vary: unknown plant parameter {name!r} (known: {', '.join(known)})")
        nominal = getattr(base, field)
        low, high = _bound(low_text.strip(), nominal, item), _bound(high_text.strip(), nominal, item)
        if low > high:
            raise ConfigError(f"--vary: {item!r}: low bound {low:g} is above high bound {high:g}")
        try:
            base.replace(**{field: low}), base.replace(**{field: high})
        except ConfigError as error:
            raise ConfigError(f"--vary: {item!r}: {error}") from None
        if any(v.name == field for v in variations):
            raise ConfigError(f"--vary: {name!r} is given twice")
        variations.append(Variation(field, low, high))
    if not variations:
        raise ConfigError("--vary: no parameter to vary")
    return variations


def draw_samples(variations: list[Variation], n: int, seed: int) -> np.ndarray:
    """(n, len(variations)) uniform samples within the bounds, reproducible from the seed."""
    if n < 1:
        raise ConfigError(f"--n: must be >= 1 (got {n})")
    rng = np.random.default_rng(seed)
    low = np.array([v.low for v in variations])
    high = np.array([v.high for v in variations])
    return low + (high - low) * rng.random((n, len(variations)))


def plants(base: PlantParameters, variations: list[Variation], samples: np.ndarray) -> list[dict]:
    """The plant of each sample as a PlantParameters dict (plain data, for any worker)."""
    nominal = {field.name: getattr(base, field.name) for field in fields(PlantParameters)}
    return [{**nominal, **{v.name: float(value) for v, value in zip(variations, row)}} for row in samples]


def bounded(trace: Trace) -> bool:
    """Stable: the output stays finite and within ``experiment.DIVERGED`` rad, and over the last
    tenth of the run within one width of the band that the reference and the start span (within
    [-1, 2] rad for the paper's 0 to 1 rad waves): a steady drift away, as with the loop open,
    is no more bounded than a growing oscillation. An output that never moves is bounded."""
    if diverged(trace):
        return False
    output, reference = trace.load_angle, trace.reference
    low, high = min(float(reference.min()), float(output[0])), max(float(reference.max()), float(output[0]))
    tail = output[len(output) - max(1, round(DRIFT_TAIL * len(output))):]
    return bool(np.all(tail >= low - (high - low)) and np.all(tail <= high + (high - low)))


def run_metrics(trace: Trace, reference: Reference, tolerance: float = TOLERANCE) -> dict:
    """The findings of one run: stable (``bounded``) and tracks (stable and a steady-state error of
    at most ``tolerance`` rad); when stable, the tracking metrics and the HF command RMS."""
    stable = bounded(trace)
    result = {"stable": stable, "tracks": False}
    if stable:
        result.update(tracking_metrics(trace.time, trace.reference, trace.load_angle, reference))
        result["hf_command_rms"] = high_frequency_command_rms(trace)
        result["tracks"] = result["steady_state_error"] is not None and result["steady_state_error"] <= tolerance
    return result


def evaluate_chunk(law_document: dict, reference: dict, duration: float, plant_dicts: list[dict],
                   tolerance: float = TOLERANCE) -> list[dict]:
    """Findings and metrics of one law on each plant of a chunk (a Dask task or a local step)."""
    law = build_law(law_document)
    shape = Reference(**reference)
    setup = LoopSetup.of(law, shape)
    ticks = round(duration / TICK)
    out, ok = closed_loop.run_many(setup, [PlantParameters(**d) for d in plant_dicts], ticks)
    time = np.arange(ticks) * (round(TICK * 1e9) * 1e-9)
    results = []
    for i, integrated in enumerate(ok):
        angle, target, command = out[i, :, 0], out[i, :, 1], out[i, :, 2]
        if not integrated:
            results.append({"stable": False, "tracks": False, "integration_failed": True})
            continue
        zeros = np.zeros(ticks)
        trace = Trace(time, zeros, angle, zeros, zeros, zeros, zeros, target, command)
        results.append(run_metrics(trace, shape, tolerance))
    return results


def defined_values(results: list[dict], metric: str) -> list[float]:
    """The metric over the stable runs where it is defined (the settling time: where every step settled)."""
    return [r[metric] for r in results if r["stable"] and r.get(metric) is not None]


def summarize(results: list[dict]) -> dict:
    """How many runs were stable and how many tracked; per metric, over the stable runs where it is
    defined (``defined_values``), their number n and the 5th, 50th and 95th percentiles (None if n = 0)."""
    summary = {"runs": len(results), "stable": sum(r["stable"] for r in results),
               "tracks": sum(r["tracks"] for r in results)}
    for metric in METRICS:
        values = defined_values(results, metric)
        points = np.percentile(values, PERCENTILES) if values else [None] * len(PERCENTILES)
        summary[metric] = {"n": len(values), **{f"p{p}": None if v is None else float(v)
                                                for p, v in zip(PERCENTILES, points)}}
    return summary
