"""What the benchmarks share: the least wall time of repeated calls."""

import time


def best_of(repeats, function):
    """Least wall time (s) of ``repeats`` calls (the machine is shared: the least is the cleanest)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
