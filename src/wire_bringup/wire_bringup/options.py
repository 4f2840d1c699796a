"""Options shared by wire-sim's commands, built on the one validation layer (wire_core.validation)
and the one output policy (wire_core.outputs): the same option checks its value the same way
in every command, and ``--overwrite`` is the one way to let a command replace a file."""

from pathlib import Path

from wire_core.outputs import OVERWRITE_FLAG, Outputs
from wire_core.validation import argument, duration


class InputPath(type(Path())):
    """The type of an option that names a file or folder the command reads: never one of its
    outputs (``outputs``)."""


def add_overwrite(parser) -> None:
    """``--overwrite``: replace files that exist (refused before any work without it)."""
    parser.add_argument(OVERWRITE_FLAG, action="store_true",
                        help="replace files that exist already (default: refuse them before any work)")


CLAIMS = []   # the commands' Outputs of this process: discard_claims() undoes what a failed one made


def outputs(args) -> Outputs:
    """The output policy of one command, with its ``--overwrite`` and its inputs (every option of
    type InputPath)."""
    values = [item for value in vars(args).values() for item in (value if isinstance(value, list) else [value])]
    files = Outputs(getattr(args, "overwrite", False), inputs=[value for value in values if isinstance(value, InputPath)])
    CLAIMS.append(files)
    return files


def discard_claims() -> None:
    """Remove the temporary files and the empty folders of claims not committed (wire-sim's main,
    however the command ended: a refusal after the claims, an error, a Ctrl-C)."""
    while CLAIMS:
        CLAIMS.pop().discard()


def add_duration(parser, default: float, what: str = "simulated seconds per run") -> None:
    """``--duration`` of an offline run: at least one 200 us tick, at most an hour."""
    parser.add_argument("--duration", type=argument(duration), default=default,
                        help=f"{what} (default {default:g})")
