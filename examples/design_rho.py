"""The section-4 H-infinity design with another rho (eq. 20), run on the nonlinear plant next to
the shipped design (rho = 1500).

    python examples/design_rho.py [--rho 800] [--out design_rho.png]
"""

import argparse

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

import wire_sim as ws

def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rho", type=float, default=800.0)
    parser.add_argument("--out", default="design_rho.png")
    args = parser.parse_args()

    figure, axis = plt.subplots(figsize=(8, 4))
    for rho in (1500.0, args.rho):
        design = ws.design_hinf(rho=rho)
        run = ws.simulate(design.law(), ws.reference("square"), duration=4.0)
        loop = ws.linear_loop(design.law())
        print(f"rho {rho:g}: gamma {design.gamma:.3f}, phase margin {loop.phase_margin_deg:.1f} deg, "
              f"steady-state error {1e3 * run.metrics['steady_state_error']:.2f} mrad")
        axis.plot(run.time, run.output, label=f"rho = {rho:g} (gamma {design.gamma:.2f})")
    axis.plot(run.time, run.trace.reference, "k--", linewidth=0.8, label="reference")
    axis.set(xlabel="time (s)", ylabel="output angle y (rad)", title="H-infinity designs, square wave")
    axis.legend()
    figure.tight_layout()
    ws.save_figure(figure, args.out, overwrite=True)   # a rerun replaces it
    print(f"wrote {args.out}")


if __name__ == "__main__":
    ws.run_script(main)
