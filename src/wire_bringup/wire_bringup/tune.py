"""wire-sim tune: the observer law's gain search and the sliding-mode law's LQG design.

    wire-sim tune observer [--out config/controllers/observer.yaml]
    wire-sim tune smc [--out config/controllers/smc.yaml]

Runs wire_core.tuning and writes the law's coefficient file (with its provenance): by default
the project's, config_dir()/controllers/LAW.yaml; a relative --out is relative to the working
directory, as for every wire-sim command.
"""

from pathlib import Path
import sys
import time

from .options import add_overwrite, outputs

LAWS = ("observer", "smc")


def add_parser(commands) -> None:
    """Add ``tune`` to wire-sim's subcommands (the argparse subparsers object)."""
    tune = commands.add_parser("tune", help="tune the observer law or design the sliding-mode law, "
                                            "and write its coefficient file")
    tune.add_argument("law", choices=LAWS, help="observer: gain search; smc: LQG hyperplane and Kalman design")
    tune.add_argument("--out", type=Path, default=None,
                      help="coefficient file to write (default: the project's config/controllers/LAW.yaml)")
    add_overwrite(tune)
    tune.set_defaults(func=run)


class Progress:
    """One progress line on stderr: rewritten in place on a terminal, one line per stage otherwise."""

    def __init__(self, law: str, stream=None):
        self.law, self.stream = law, stream or sys.stderr
        self.live = self.stream.isatty()
        self.stage, self.started = None, time.monotonic()

    def __call__(self, stage: str, done: int, total: int) -> None:
        elapsed = time.monotonic() - self.started
        text = f"wire-sim tune {self.law}: {stage} {done}/{total} ({elapsed:.0f} s)"
        if self.live:
            end = "\n" if done == total else ""
            print(f"\r{text}\033[K", end=end, file=self.stream, flush=True)
        elif stage != self.stage or done == total:
            print(text, file=self.stream, flush=True)
        self.stage = stage


def _g(value, digits=4) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def describe(document: dict) -> list[str]:
    """What the tuning chose, for the terminal."""
    coefficients, provenance = document["coefficients"], document.get("provenance", {})
    if document["law"] == "observer":
        chosen = provenance["chosen"]
        confirmation = provenance["confirmations"][-1]
        return [
            f"  chosen: filter order {coefficients['filter_order']:g}, cutoff {coefficients['filter_cutoff']:g} rad/s, "
            f"kp {coefficients['kp']:g} 1/rad, kd {coefficients['kd']:g} s/rad, "
            f"derivative time constant {coefficients['derivative_time_constant']:g} s",
            f"  search: {provenance['candidates']} candidates, {provenance['stable']} stable, "
            f"{provenance['feasible']} within the limits; rank {chosen['rank']} confirmed",
            f"  linear: |L| at 0.5 Hz {_g(chosen['gain_at_fundamental_db'])} dB, GM +{_g(chosen['gain_margin_up_db'])}"
            f"/-{_g(chosen['gain_margin_down_db'])} dB, PM {_g(chosen['phase_margin_deg'])} deg at "
            f"{_g(chosen['crossover_rad_s'])} rad/s, pole radius {_g(chosen['pole_radius'], 6)}, "
            f"step overshoot {_g(chosen['step_overshoot_percent'])} %",
            f"  nonlinear (2 s square wave): steady-state error {_g(confirmation['friction_only_steady_state_error'])} rad "
            f"without backlash, {_g(confirmation.get('full_plant_steady_state_error'))} rad on the full plant",
        ]
    check, confirmation = provenance["linear_check"], provenance["confirmation"]
    poles = ", ".join(f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}" for re, im in provenance["sliding_poles_rad_s"])
    return [
        f"  hyperplane S = [{', '.join(f'{value:.5g}' for value in coefficients['hyperplane'])}] "
        f"(s in rad), boundary layer {coefficients['boundary_layer']:.4g} rad, eta {coefficients['switching_gain']:g}",
        f"  sliding poles {poles} rad/s; sample period {document['sample_period']:g} s",
        f"  linear: GM +{_g(check['gain_margin_up_db'])} dB, PM {_g(check['phase_margin_deg'])} deg, "
        f"pole radius {_g(check['pole_radius'], 6)}, command noise {_g(check['command_noise_rms'])} RMS",
        f"  nonlinear (2 s square wave): steady-state error {_g(confirmation['steady_state_error'])} rad, "
        f"overshoot {_g(confirmation['overshoot_percent'])} %",
    ]


def run(args) -> int:
    from wire_graph.parameters import config_dir

    files = outputs(args)
    out = files.file("--out", args.out or config_dir() / "controllers" / f"{args.law}.yaml")
    from wire_core import tuning   # the target is claimed first: a refusal does not wait for the import
    progress = Progress(args.law)
    try:
        document = tuning.tune(args.law, progress=progress)
    except RuntimeError as error:
        print(f"wire-sim tune: {error}", file=sys.stderr)
        return 2
    with files:
        files.write(out, tuning.render(document))
    print(f"wire-sim tune {args.law}: wrote {out}")
    print("\n".join(describe(document)))
    return 0
