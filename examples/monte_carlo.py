"""A Monte Carlo robustness sweep: wire stiffness +-30 %, friction 0 to 12 N, and the
steady-state error of each law over the plants.

    python examples/monte_carlo.py [--laws observer,hinf] [--n 40] [--out monte_carlo.png]

The sweep's process pool spawns its workers, which import this file again: the work goes under
``if __name__ == "__main__":``, as for any script using multiprocessing.
"""

import argparse

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import wire_sim as ws


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laws", default="observer,hinf")
    parser.add_argument("--n", type=int, default=40)
    parser.add_argument("--out", default="monte_carlo.png")
    args = parser.parse_args()

    laws = args.laws.split(",")
    result = ws.sweep(laws, vary="kj=-30%:+30%,friction=0:12", n=args.n, seed=1, duration=2.0)
    figure, axis = plt.subplots(figsize=(8, 4))
    friction = result.samples[:, 1]
    for name in laws:
        summary = result.summary[name]
        print(f"{name:8s} stable {summary['stable']}/{summary['runs']}, tracks {summary['tracks']}/{summary['runs']}")
        error = np.array([run.get("steady_state_error") or np.nan for run in result.runs[name]])
        axis.semilogy(friction, 1e3 * error, "o", label=name)
    axis.set(xlabel="Coulomb friction F_c (N)", ylabel="steady-state error (mrad)",
             title=f"{args.n} plants per law (wire stiffness +-30 %)")
    axis.legend()
    figure.tight_layout()
    ws.save_figure(figure, args.out, overwrite=True)   # a rerun replaces it
    print(f"wrote {args.out}")


if __name__ == "__main__":
    ws.run_script(main)
