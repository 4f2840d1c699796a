"""Robustness sweep: a Monte Carlo over plant parameters for each law, on the compiled loop.

A variation is ``name=low:high``: absolute bounds in SI units (``friction=0:12``, N) or bounds
relative to the nominal value (``kj=-30%:+30%``). Samples are drawn uniformly with a seed; every
law sees the same plants. A chunk of samples is one unit of work (``evaluate_chunk``): a plain
function of plain data, so it runs in this process over all cores (numba threads) or on a Dask
worker, with the same result.

Per run: stable (the output stayed finite and within ``experiment.DIVERGED`` rad), the tracking
metrics of ``metrics.tracking_metrics`` and the high-frequency command RMS, exactly as
``report.run_case`` computes them for one offline run.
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


@dataclass(frozen=True)
class Variation:
    """One varied plant parameter: uniform on [low, high] (absolute, SI units)."""

    name: str       # PlantParameters field
    low: float
    high: float

    def label(self) -> str:
        alias = next((short for short, full in ALIASES.items() if full == self.name and short != full), None)
        return f"{alias or self.name} [{self.low:.4g}, {self.high:.4g}]"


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


def run_metrics(trace: Trace, reference: Reference) -> dict:
    """stable, and when stable the tracking metrics and HF command RMS of one run."""
    stable = not diverged(trace)
    result = {"stable": stable}
    if stable:
        result.update(tracking_metrics(trace.time, trace.reference, trace.load_angle, reference))
        result["hf_command_rms"] = high_frequency_command_rms(trace)
    return result


def evaluate_chunk(law_document: dict, reference: dict, duration: float, plant_dicts: list[dict]) -> list[dict]:
    """Metrics of one law on each plant of a chunk (a Dask task or a local step)."""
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
            results.append({"stable": False, "integration_failed": True})
            continue
        zeros = np.zeros(ticks)
        trace = Trace(time, zeros, angle, zeros, zeros, zeros, zeros, target, command)
        results.append(run_metrics(trace, shape))
    return results


def summarize(results: list[dict]) -> dict:
    """Stability rate and, over the stable runs, the 5/50/95 % points of each metric."""
    stable = [r for r in results if r["stable"]]
    summary = {"runs": len(results), "stable_rate": len(stable) / len(results) if results else 0.0}
    for metric in METRICS:
        values = np.array([r[metric] for r in stable if r.get(metric) is not None], dtype=float)
        summary[metric] = ({"p5": float(np.percentile(values, 5)), "p50": float(np.percentile(values, 50)),
                            "p95": float(np.percentile(values, 95))} if len(values) else None)
    return summary
