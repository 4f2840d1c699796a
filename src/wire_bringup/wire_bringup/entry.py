"""The ``wire-sim`` executable. Its modules take about 0.4 s to load; a Ctrl-C (or SIGTERM) in
that time ends it at once with one line and status 130, as one later does (nothing runs yet)."""

import os
import signal


def interrupted_while_loading(_signum, _frame):
    os.write(2, b"wire-sim: interrupted\n")
    os._exit(130)


def main():
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, interrupted_while_loading)
    from .cli import main as run   # cli.main installs the handlers of a run
    return run()
