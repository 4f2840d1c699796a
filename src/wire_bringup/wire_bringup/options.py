"""Options shared by wire-sim's commands, built on the one validation layer (wire_core.validation)
and the one output policy (wire_core.outputs): the same option checks its value the same way
in every command, and ``--overwrite`` is the one way to let a command replace a file."""

from wire_core.outputs import OVERWRITE_FLAG, Outputs
from wire_core.validation import argument, duration


def add_overwrite(parser) -> None:
    """``--overwrite``: replace files that exist (refused before any work without it)."""
    parser.add_argument(OVERWRITE_FLAG, action="store_true",
                        help="replace files that exist already (default: refuse them before any work)")


def outputs(args) -> Outputs:
    """The output policy of one command, with its ``--overwrite``."""
    return Outputs(getattr(args, "overwrite", False))


def add_duration(parser, default: float, what: str = "simulated seconds per run") -> None:
    """``--duration`` of an offline run: at least one 200 us tick, at most an hour."""
    parser.add_argument("--duration", type=argument(duration), default=default,
                        help=f"{what} (default {default:g})")
