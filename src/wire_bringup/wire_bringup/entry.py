"""The ``wire-sim`` executable. Its modules take about 0.4 s to load; a Ctrl-C (or SIGTERM) in
that time ends it at once with one line and status 130, as one later does (nothing runs yet).
Once the command is over, the two signals are ignored: CPython's exit puts its default back for
a signal with a Python handler, and a Ctrl-C there would end the process by the signal after the
command's own last line (a refusal's status 2 lost)."""

import os
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def interrupted_while_loading(_signum, _frame):
    os.write(2, b"wire-sim: interrupted\n")
    os._exit(130)


def main():
    for signum in STOP_SIGNALS:
        signal.signal(signum, interrupted_while_loading)
    from .cli import main as run   # cli.main installs the handlers of a run
    try:
        return run()
    finally:
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)
