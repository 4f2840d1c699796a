"""wire-sim design: run the H-infinity design pipeline and write the lti coefficient file.

    wire-sim design hinf [--weights config/design/hinf.yaml] [--out config/controllers/hinf.yaml]
    wire-sim design hinf --plant PLANT.yaml [--out PLANT-hinf.yaml]
    wire-sim design hinf_paper [--out config/controllers/hinf_paper.yaml]

``hinf`` runs wire_core.hinf.design on the design inputs; with ``--plant`` the plant is eq. (1) of
a plant parameter file (``wire-sim identify`` writes one) instead of the design file's transfer
function, the file and its figures go next to the plant file, and the provenance names it.
``hinf_paper`` writes the paper's own controller, eq. (21), bilinear-discretized, with the finding
of where it is stable. The defaults are the project's files (in config_dir() and its parent, the
repository root); a relative path given on the command line is relative to the working
directory, as for every wire-sim command.
"""

from pathlib import Path

from wire_graph.parameters import config_dir

from wire_core.outputs import YAML_SUFFIXES

from .options import InputPath, add_overwrite, outputs

DEFAULT_OUT = {"hinf": "config/controllers/hinf.yaml", "hinf_paper": "config/controllers/hinf_paper.yaml"}


def repo_root() -> Path:
    """The folder holding the project's config/ (config_dir(): $WIRE_SIM_CONFIG, else ./config)."""
    return config_dir().parent


def add_parser(commands) -> None:
    """Add ``design`` to wire-sim's subcommands (argparse subparsers object)."""
    design = commands.add_parser("design", help="run a controller design and write its coefficient file")
    design.add_argument("target", choices=sorted(DEFAULT_OUT),
                        help="hinf: the H-infinity pipeline; hinf_paper: the paper's eq. (21)")
    design.add_argument("--weights", type=InputPath, default=None,
                        help="design inputs (default: the project's config/design/hinf.yaml)")
    design.add_argument("--plant", type=InputPath, default=None,
                        help="hinf on the plant of this parameter file (wire_plant: ros__parameters:, as "
                             "wire-sim identify writes) instead of the design file's eq. (2)")
    design.add_argument("--out", type=Path, default=None,
                        help="coefficient file to write (default: the project's config/controllers/TARGET.yaml; "
                             "with --plant, PLANT-hinf.yaml next to it)")
    design.add_argument("--figures", type=Path, default=None,
                        help="folder for the Figure 8/9-like PNGs (default: the project's docs; with --plant or "
                             "--out, the coefficient file's folder, named after it)")
    design.add_argument("--rrd", type=Path, default=None, help="also save the Bode plots as a Rerun recording")
    add_overwrite(design)
    design.set_defaults(func=run)


def _number(value, unit="", digits=4) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}{(' ' + unit) if unit else ''}"


def _margin_line(m: dict) -> str:
    gm = (f"GM {_number(m['gain_margin_db'], 'dB')} at {_number(m['gain_margin_frequency_rad_s'], 'rad/s')}"
          if m["gain_margin_db"] is not None else "GM n/a")
    return f"{gm}, PM {_number(m['phase_margin_deg'], 'deg')} at crossover {_number(m['crossover_rad_s'], 'rad/s')}"


def run(args) -> int:
    import wire_sim
    from wire_core import hinf_figures, hinf_files
    from wire_core.validation import ConfigError

    if args.plant is not None and args.target != "hinf":
        raise ConfigError(f"--plant: only for hinf ({args.target} is the paper's fixed controller)")
    files = outputs(args)
    out = files.file("--out", args.out or (args.plant.with_name(args.plant.stem + "-hinf.yaml") if args.plant
                                           else repo_root() / DEFAULT_OUT[args.target]), YAML_SUFFIXES)
    if args.target == "hinf_paper":
        document = hinf_files.paper_document()
        with files:
            files.write(out, hinf_files.dump_yaml(document, hinf_files.PAPER_HEADER))
        finding = document["provenance"]["finding"]
        print("wire-sim design hinf_paper: the paper's eq. (21), bilinear at 200 us")
        for key, name in (("eq2", "eq. (2) plant, 5608 s + 7852444"), ("eq17", "eq. (17) plant, 5608 s + 785244")):
            data = finding[key]
            state = "stable" if data["closed_loop_stable"] else "UNSTABLE"
            print(f"  on the {name}: closed loop {state} "
                  f"(max Re = {data['closed_loop_max_real_part']:.4g} 1/s); {_margin_line(data['continuous'])}")
        print(f"  written               {out}")
        return 0
    beside = args.plant is not None or args.out is not None   # a design of one's own: its figures next to it
    folder = args.figures or (out.parent if beside else repo_root() / "docs")
    stem = out.stem if beside else "hinf"
    figure_files = [files.file("--figures", folder / f"{stem}{suffix}") for suffix in ("-sensitivity.png",
                                                                                   "-controller.png")]
    if args.rrd:
        files.file("--rrd", args.rrd)
    designed = wire_sim.design_hinf(args.plant, args.weights)   # ConfigError: "<file>: <key>: <reason>"
    result = designed.result
    with files:
        files.write(out, hinf_files.dump_yaml(designed.document, designed.header))
        for path, figure in zip(figure_files, hinf_figures.plot_design(result, stem).values()):
            files.write(path, figure, dpi=100)
        if args.rrd:
            from .dashboard import log_design, open_stream
            stream, _ = open_stream(save=files.temporary(args.rrd))
            log_design(stream, hinf_figures.design_curves(result))
            stream.flush()
    inputs, analysis, reduction = result.inputs, result.analysis, result.reduction
    error = analysis["gain_error"]
    print(f"wire-sim design hinf: {designed.source}")
    print(f"  gamma                 {result.gamma:.4g} (control.hinfsyn; control weight {inputs.control_weight:g})")
    print(f"  orders                {result.full.nstates} (hinfsyn) -> {reduction.intermediate_order} "
          f"(residualized |p| > {inputs.fast_mode_limit:g} rad/s) -> {result.reduced.nstates} (balanced truncation)")
    print(f"  reduction gain error  {error['at_crossover_db']:+.3g} dB at crossover "
          f"{analysis['full_order_continuous']['crossover_rad_s']:.4g} rad/s "
          f"(worst {error['worst_in_band_db']:+.3g} dB within ±half a decade)")
    print(f"  margins, continuous   {_margin_line(analysis['continuous'])}")
    print(f"  margins, sampled      {_margin_line(analysis['discrete'])} (ZOH plant, {inputs.sample_period:g} s)")
    print(f"  closed loop, sampled  max |z| = {analysis['closed_loop_discrete_max_modulus']:.6f}")
    print(f"  written               {out}")
    if result.gamma >= 1.0:
        print(f"  WARNING               gamma {result.gamma:.4g} >= 1: the specification (4), "
              "||W_S S; W_T T||_inf < 1, is not met on this plant")
    if analysis["closed_loop_discrete_max_modulus"] >= 1.0:
        print("  WARNING               the sampled closed loop on the linear plant is unstable (max |z| >= 1)")
    for figure in figure_files:
        print(f"  figure                {figure}")
    if args.rrd:
        print(f"  recording             {args.rrd}")
    return 0
