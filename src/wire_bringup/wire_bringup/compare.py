"""wire-sim compare: every law on the paper's references, offline; writes docs/results.md and a plot.
wire-sim faults: every law under each injected fault, offline; writes docs/faults.md and a plot."""

from pathlib import Path
import sys


DEFAULT_LAWS = "pd,observer,smc,hinf,hinf_paper"


def add_parser(commands, config_dir) -> None:
    parser = commands.add_parser("compare", help="compare the laws offline (docs/results.md + PNG grid)")
    parser.add_argument("--laws", default=DEFAULT_LAWS, help=f"comma-separated (default {DEFAULT_LAWS})")
    parser.add_argument("--reference", default="square,sine", help="comma-separated shapes (default square,sine)")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run (default 4)")
    parser.add_argument("--out", type=Path, default=None, help="markdown file (default docs/results.md)")
    parser.set_defaults(func=lambda args: run(args, config_dir()))
    faults = commands.add_parser("faults", help="every law under each injected fault offline (docs/faults.md + PNG)")
    faults.add_argument("--laws", default="pd,observer,smc,hinf", help="comma-separated (default pd,observer,smc,hinf)")
    faults.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run (default 3)")
    faults.add_argument("--out", type=Path, default=None, help="markdown file (default docs/faults.md)")
    faults.set_defaults(func=lambda args: run_faults(args, config_dir()))


def law_files(text: str, config: Path) -> dict:
    """{law: its coefficient file} of a comma-separated --laws."""
    from wire_sim import coefficient_file
    return {name: coefficient_file(name, config / "controllers", "--laws") for name in text.split(",") if name}


def run_faults(args, config: Path) -> int:
    from wire_core import fault_study
    files = law_files(args.laws, config)
    out = args.out or config.parent / "docs" / "faults.md"

    def progress(done, total, result):
        state = "" if result.metrics["stable"] else "  (unstable)"
        print(f"faults: [{done}/{total}] {result.law} with {result.scenario}{state}", file=sys.stderr, flush=True)

    results = fault_study.study(files, args.duration, progress=progress)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(fault_study.markdown(results, args.duration))
    fault_study.figure(results).savefig(out.with_suffix(".png"), dpi=85)
    print(f"wrote {out} and {out.with_suffix('.png')}")
    return 0


def run(args, config: Path) -> int:
    from wire_core.report import compare, figure, markdown
    files = law_files(args.laws, config)
    out = args.out or config.parent / "docs" / "results.md"
    shapes = [shape for shape in args.reference.split(",") if shape]

    def progress(done, total, result):
        state = "" if result.stable else "  (unstable on the plant)"
        print(f"compare: [{done}/{total}] {result.law} on {result.reference}{state}", file=sys.stderr, flush=True)

    results = compare(files, shapes, args.duration, progress=progress)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(markdown(results, args.duration))
    figure(results).savefig(out.with_suffix(".png"), dpi=90)
    print(f"wrote {out} and {out.with_suffix('.png')}")
    return 0
