"""Offline work on a local process pool, one process per core, that a Ctrl-C stops cleanly.

The workers are started (``spawn``, not fork: a forked child of a process that runs DDS threads
can hang) with SIGINT ignored, so that a Ctrl-C, which the terminal sends to the whole process
group, reaches only the caller: it raises KeyboardInterrupt there, and the workers are ended
(SIGTERM) without a traceback each. ``workers=1`` runs everything in the calling process.
"""

from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
import os
import signal


def as_finished(function, cases: dict, workers: int | None = None, initializer=None):
    """Yield (key, function(*arguments)) for cases {key: arguments} as they finish."""
    if workers == 1:
        for key, arguments in cases.items():
            yield key, function(*arguments)
        return
    pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=get_context("spawn"),
                               initializer=initializer)
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)   # inherited by the workers started now
        try:
            futures = {pool.submit(function, *arguments): key for key, arguments in cases.items()}
        finally:
            signal.signal(signal.SIGINT, previous)
        for future in as_completed(futures):
            yield futures[future], future.result()
    except BaseException:
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
