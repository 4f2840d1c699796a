"""wire-sim export: a law's C99 library for a DSP or a microcontroller (docs/codegen.md).
wire-sim dsp: the laws in the DSP's 32-bit float against double, and their cost per sample on the
TMS320C30: the tables of docs/codegen.md and docs/codegen.png.

    wire-sim export LAW --out DIR [--precision float|double] [--realization designed|schur|delta]
                        [--target PART]
    wire-sim dsp [--laws pd,...] [--duration 4] [--out docs/codegen.md] [--overwrite]
"""

from pathlib import Path
import sys

from wire_core.codegen.target import PARTS
from wire_core.validation import PRECISIONS, REALIZATIONS, ConfigError, argument, one_of

from .options import add_duration, add_overwrite, outputs

DSP_LAWS = "pd,observer,smc,hinf,hinf_paper,identify,identify_triangle"


def add_parser(commands, config_dir) -> None:
    """Add ``export`` and ``dsp`` to wire-sim's subcommands."""
    export = commands.add_parser("export", help="write a law's C99 code (one .h, one .c) for a DSP or a microcontroller")
    export.add_argument("law", help="a law's name (its coefficient file in --controllers-dir) or a coefficient file")
    export.add_argument("--out", type=Path, required=True, help="the folder of LAW.h and LAW.c (made if missing)")
    export.add_argument("--precision", default=None, type=argument(one_of, parse=str, choices=PRECISIONS),
                        help="double (default) or float (the TMS320C30's 32 bits; with --target, the only one)")
    export.add_argument("--realization", default="designed", type=argument(one_of, parse=str, choices=REALIZATIONS),
                        help="the state basis: designed (the law's, default), schur, or delta (the Schur basis in "
                             "delta-operator form: for float, docs/codegen.md)")
    export.add_argument("--target", type=argument(one_of, parse=str, choices=tuple(PARTS)),
                        help=f"also build the float C for a Cortex-M4F part ({', '.join(PARTS)}): the firmware project, "
                             "its ELF and map, the sizes and one step's profile on the emulated core (docs/codegen.md)")
    export.add_argument("--controllers-dir", type=Path, default=None,
                        help="the folder of the coefficient files (default config/controllers)")
    add_overwrite(export)
    export.set_defaults(func=lambda args: run_export(args, config_dir()))
    dsp = commands.add_parser("dsp", help="the laws in 32-bit float against double and their cost on the TMS320C30 "
                                          "(the tables of docs/codegen.md + PNG)")
    dsp.add_argument("--laws", default=DSP_LAWS, help=f"comma-separated (default {DSP_LAWS})")
    add_duration(dsp, 4.0)
    dsp.add_argument("--out", type=Path, default=None,
                     help="markdown file whose generated tables are replaced (default docs/codegen.md); the PNG next to it")
    add_overwrite(dsp)
    dsp.set_defaults(func=lambda args: run_dsp(args, config_dir()))


def law_source(text: str, controllers_dir: Path):
    """The coefficient file a LAW argument names: a .yaml path, else NAME.yaml in the folder."""
    from wire_sim import coefficient_file
    path = Path(text)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ConfigError(f"law: no coefficient file {path}")
        return path
    return coefficient_file(text, controllers_dir, "law")


def run_export(args, config: Path) -> int:
    import wire_sim
    from wire_sim.codegen import code_of, write_code
    from wire_core.codegen import cost
    from wire_core.codegen.dsp_target import CYCLE, cycles
    source = law_source(args.law, args.controllers_dir or config / "controllers")
    if args.target and args.precision == "double":
        raise ConfigError("--precision: the Cortex-M4F of --target has a single-precision FPU: its C is float "
                          "(got double)")
    precision = args.precision or ("float" if args.target else "double")
    files = outputs(args)
    files.read(source)
    files.folder("--out", args.out)   # refused before any work
    law = wire_sim.law(source)
    code = code_of(law, precision, args.realization)
    if args.target:
        return export_target(code, law, args, files)
    written = write_code(code, args.out, files, "--out")
    count = cost(*law.realized(args.realization).generated_parts())
    paired, unpaired = cycles(count)
    print(f"wrote {written[0]} and {written[1]}: law {written[0].stem} ({law.name}), {precision}, "
          f"{args.realization}; per sample "
          f"{count.multiplies} multiplies, {count.adds} adds, {count.compares} compares"
          + (f", {count.divides} division" if count.divides else "")
          + f": {paired * CYCLE * 1e6:.3g}-{unpaired * CYCLE * 1e6:.3g} us on the TMS320C30-33 "
          f"(of {law.sample_period * 1e6:g} us)")
    return 0


def export_target(code, law, args, files) -> int:
    """The law's float C, its firmware project and their build for the part of --target into --out;
    the sizes, and the step's profile in the firmware's interrupt over a 1 s run on the square wave."""
    import tempfile
    from wire_core.codegen import firmware, target
    from wire_core.codegen.emulator import Core
    from wire_core.experiment import offline_run
    from wire_core.reference import Reference
    chip = target.part(args.target)
    project = {**code.files(), **firmware.project_files(code, chip)}
    with tempfile.TemporaryDirectory(prefix="wire-target-") as scratch:
        folder = Path(scratch)
        for name, text in project.items():
            (folder / name).write_text(text, encoding="utf-8")
        build = target.build(code, chip, folder, sources=tuple(folder / name for name in firmware.SOURCES))
        made = {name: (folder / name).read_bytes() for name in (f"{code.name}.elf", f"{code.name}.map")}
    run = offline_run(law, Reference(), 1.0)
    every = _ticks(law)
    samples = zip(run.reference[::every], run.motor_position[::every], run.load_angle[::every])
    core = Core(build)
    steps = firmware.interrupt_steps(core, samples)
    with files:
        folder = files.folder("--out", args.out)
        targets = {name: files.file("--out", Path(folder) / name) for name in [*project, *made]}
        for name, content in {**project, **made}.items():
            files.write(targets[name], content)
    counts = sorted(cycles for _, _, cycles in steps)
    instructions = sorted(count for _, count, _ in steps)
    worst = counts[-1] / chip.clock
    sizes = ", ".join(f"{kind} {build.sizes[kind]}" for kind in target.SECTIONS)
    print(f"wrote {args.out}/: {', '.join(project)}, {code.name}.elf, {code.name}.map: law {code.name} ({law.name}) "
          f"for the {chip.name}, float, {args.realization}")
    print(f"  sizes (bytes): {sizes}; flash {build.flash_used} of {chip.flash}, RAM {build.ram_used} of {chip.ram} "
          f"(a {target.STACK}-byte stack)")
    print(f"  one sample (SysTick interrupt, {len(steps)} of a 1 s run): instructions {instructions[0]}/"
          f"{instructions[len(instructions) // 2]}/{instructions[-1]}, cycles {counts[0]}/{counts[len(counts) // 2]}/"
          f"{counts[-1]} (min/median/max); worst {worst * 1e6:.2f} us at {chip.clock / 1e6:g} MHz, "
          f"{100 * worst / law.sample_period:.2f} % of {law.sample_period * 1e6:g} us; stack {core.stack_depth()} bytes")
    return 0


def _ticks(law) -> int:
    """Plant ticks per sample of the law."""
    from wire_core.experiment import TICK
    return max(1, round(law.sample_period / TICK))


def run_dsp(args, config: Path) -> int:
    from wire_core.codegen import dsp_target
    from wire_core.validation import read_text
    from .compare import law_files
    laws = law_files(args.laws, config)
    files = outputs(args)
    out = files.file("--out", args.out or config.parent / "docs" / "codegen.md")
    png = files.file("--out", out.with_suffix(".png"))
    document = read_text(out) if out.exists() else None
    if document is not None and not dsp_target.has_tables(document):
        raise ConfigError(f"--out: {out} holds no generated tables ({dsp_target.BEGIN} ... {dsp_target.END}): "
                          "its text would be lost; name a new file or one that wire-sim dsp wrote")

    def progress(done, total, case):
        print(f"dsp: [{done}/{total}] {case.law} on {case.reference}", file=sys.stderr, flush=True)

    cases = dsp_target.study(laws, ["square", "sine"], args.duration, progress=progress)
    print("dsp: the laws on the emulated Cortex-M4F", file=sys.stderr, flush=True)
    profiles = dsp_target.target_profiles(cases, laws)
    with files:
        files.write(out, dsp_target.with_tables(document, dsp_target.markdown(cases, laws, args.duration, profiles)))
        files.write(png, dsp_target.figure(cases), dpi=80)
    print(f"wrote {out} and {png}")
    return 0
