"""A user's script run the way wire-sim runs a command (examples/)."""

from pathlib import Path
import sys

from wire_core.outputs import FIGURE_SUFFIXES, Outputs
from wire_core.validation import ConfigError


def save_figure(figure, path, overwrite: bool = False, dpi: int = 100) -> Path:
    """A matplotlib figure written by the output policy: in a format matplotlib writes (its
    suffix), refused if it exists unless ``overwrite``, never inside a bag; atomic."""
    with Outputs(overwrite, "overwrite=True") as outputs:
        outputs.write(outputs.file("path", path, FIGURE_SUFFIXES), figure, dpi=dpi)
    return Path(path)


def run_script(main) -> None:
    """Call ``main()``: a ConfigError (bad input: an unknown law, a value out of its range, a file
    that is no bag) ends the script with one line on stderr, ``SCRIPT: REASON``, and status 2, as
    wire-sim's commands end; anything else is the script's own failure and stays a traceback."""
    try:
        main()
    except ConfigError as error:
        print(f"{Path(sys.argv[0]).name}: {error}", file=sys.stderr)
        sys.exit(2)
