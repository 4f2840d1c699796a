"""Figures of an H-infinity design like the paper's Figures 8 and 9 (matplotlib, Agg backend;
imported only when asked for)."""


import numpy as np

from .hinf import DesignResult
from .margins import frequency_function


def design_curves(result: DesignResult, w=None) -> dict:
    """Frequency responses of the design, {name: (w rad/s, complex values)}: S, T, 1/W_S, 1/W_T
    (the paper's Figure 8) and the full-order and reduced controllers (Figure 9)."""
    w = np.logspace(-3, 5, 2000) if w is None else w
    s = 1j * w
    parts = result.parts
    K = frequency_function(result.full)(s)
    S = 1.0 / (1.0 + K * frequency_function(parts.P)(s))
    return {"1/W_S": (w, 1.0 / frequency_function(parts.Ws)(s)),
            "1/W_T": (w, 1.0 / frequency_function(parts.WT)(s)),
            "S": (w, S), "T": (w, 1.0 - S),
            f"controller {result.full.nstates} states": (w, K),
            f"controller {result.reduced.nstates} states": (w, frequency_function(result.reduced)(s))}


def plot_design(result: DesignResult, stem: str = "hinf") -> dict:
    """Two figures like the paper's Figures 8 and 9, {"STEM-sensitivity.png": |S|, |T| against
    1/|W_S|, 1/|W_T|; "STEM-controller.png": Bode diagram of the full-order and the reduced
    controller}, for the caller to write (wire_core.outputs)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = design_curves(result)
    db = lambda x: 20.0 * np.log10(np.abs(x))
    figure, axis = plt.subplots(figsize=(7.5, 4.8))
    for name, style, text in (("1/W_S", "C0--", "1/|W_S|"), ("1/W_T", "C1--", "1/|W_T| (proper)"),
                              ("S", "C0", "|S|"), ("T", "C1", "|T|")):
        w, values = curves[name]
        axis.semilogx(w, db(values), style, label=text)
    axis.set(xlabel="frequency (rad/s)", ylabel="gain (dB)", ylim=(-200, 120),
             title=f"Mixed sensitivity, full-order controller (γ = {result.gamma:.3f})")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(loc="lower left", fontsize=8)
    figure.tight_layout()
    figures = {f"{stem}-sensitivity.png": figure}

    figure, (gain, phase) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.0))
    for order, style, kind in ((result.full.nstates, "C1--", "hinfsyn"), (result.reduced.nstates, "C0", "reduced")):
        w, values = curves[f"controller {order} states"]
        gain.semilogx(w, db(values), style, label=f"{order} states ({kind})")
        phase.semilogx(w, np.degrees(np.unwrap(np.angle(values))), style, label=f"{order} states ({kind})")
    wc = result.analysis["full_order_continuous"]["crossover_rad_s"]
    for axis in (gain, phase):
        axis.axvline(wc, color="grey", lw=0.8, ls=":")
        axis.grid(True, which="both", alpha=0.3)
    gain.set(ylabel="gain (dB, u per m)", title="H∞ controller, e_m (m) -> u")
    phase.set(xlabel="frequency (rad/s)", ylabel="phase (deg)")
    gain.legend(fontsize=8)
    figure.tight_layout()
    figures[f"{stem}-controller.png"] = figure
    return figures
