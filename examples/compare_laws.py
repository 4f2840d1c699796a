"""Two laws on the paper's square wave (0.5 Hz, 0 to 1 rad), offline, and a plot of both.

    python examples/compare_laws.py [--laws pd,hinf] [--out compare_laws.png]
"""

import argparse

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

import wire_sim as ws


def shown(value, scale: float, unit: str, digits: int) -> str:
    """A metric for the table: n/a where it has none (a run that never settles, a law that does not track)."""
    return "n/a" if value is None else f"{scale * value:.{digits}f} {unit}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laws", default="pd,hinf")
    parser.add_argument("--out", default="compare_laws.png")
    args = parser.parse_args()
    figure, axis = plt.subplots(figsize=(8, 4))
    for name in args.laws.split(","):
        run = ws.simulate(ws.law(name), ws.reference("square"), duration=4.0)
        metrics = run.metrics
        print(f"{name:8s} steady-state error {shown(metrics['steady_state_error'], 1e3, 'mrad', 2)}, "
              f"overshoot {shown(metrics['overshoot_percent'], 1, '%', 1)}, "
              f"settling {shown(metrics['settling_time'], 1, 's', 3)}")
        axis.plot(run.time, run.output, label=name)
    axis.plot(run.time, run.trace.reference, "k--", linewidth=0.8, label="reference")
    axis.set(xlabel="time (s)", ylabel="output angle y (rad)", title="Square wave, nonlinear plant, DSP in the loop")
    axis.legend()
    figure.tight_layout()
    ws.save_figure(figure, args.out, overwrite=True)   # a rerun replaces it
    print(f"wrote {args.out}")


if __name__ == "__main__":
    ws.run_script(main)
