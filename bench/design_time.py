"""Time of the H-infinity design pipeline, measured in one run: synthesis, reduction, discretization.

    python bench/design_time.py [--weights config/design/hinf.yaml] [--json]

Synthesis is control.hinfsyn (SLICOT SB10AD with its gamma iteration) on the 9-state modified
generalized plant; reduction is residualization + balanced truncation to 4 states;
discretization is the bilinear transform at 200 us. The analysis (margins, norms) is timed
separately. The first SLICOT call of a process includes library warm-up; it is the one measured.
"""

import argparse
import json
from pathlib import Path
import sys
import time

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

try:
    from wire_core import hinf
except ImportError:  # run from a checkout without the workspace sourced
    sys.path.insert(0, str(REPO / "src" / "wire_core"))
    from wire_core import hinf


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, default=REPO / "config" / "design" / "hinf.yaml")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    inputs = hinf.load_design(args.weights)
    started = time.perf_counter()
    result = hinf.design(inputs)
    total = time.perf_counter() - started
    timings = dict(result.timings)
    results = {"design_synthesis_s": timings["synthesis_s"], "design_reduction_s": timings["reduction_s"],
               "design_discretization_s": timings["discretization_s"],
               "design_total_with_analysis_s": total, "design_gamma": result.gamma,
               "design_orders": [int(result.full.nstates), int(result.reduced.nstates)]}
    if args.json:
        print(json.dumps(results))
    else:
        rows = [(f"synthesis (control.hinfsyn, {result.full.nstates} states)", timings["synthesis_s"]),
                (f"reduction (to {result.reduced.nstates} states)", timings["reduction_s"]),
                (f"discretization ({inputs.discretization_method})", timings["discretization_s"]),
                ("whole design incl. analysis", total)]
        for name, seconds in rows:
            print(f"{name:<40} {seconds:.4f} s")
        print(f"gamma {result.gamma:.4g}")
    return results


if __name__ == "__main__":
    main()
