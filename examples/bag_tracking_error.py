"""A recorded run (wire-sim run --bag BAG) read into numpy arrays, and its tracking error.

    python examples/bag_tracking_error.py BAG [--out bag_tracking_error.png]
"""

import argparse

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import wire_sim as ws

def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag")
    parser.add_argument("--out", default="bag_tracking_error.png")
    args = parser.parse_args()

    run = ws.read_bag(args.bag)
    frame = run.dataframe()              # or run.arrays(): {column: numpy array}
    print(f"{args.bag}: law {run.law}, {len(frame)} ticks, RMS error {np.sqrt(np.mean(run.error ** 2)):.4f} rad")
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(frame.index, frame["reference"], "k--", linewidth=0.8, label="reference")
    top.plot(frame.index, frame["load_angle"], label="output y")
    top.set(ylabel="angle (rad)", title=f"{args.bag} ({run.law})")
    top.legend()
    bottom.plot(run.time, 1e3 * run.error)
    bottom.set(xlabel="time (s)", ylabel="r - y (mrad)")
    figure.tight_layout()
    ws.save_figure(figure, args.out, overwrite=True)   # a rerun replaces it
    print(f"wrote {args.out}")


if __name__ == "__main__":
    ws.run_script(main)
