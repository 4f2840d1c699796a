"""Monte Carlo sweeps of plant parameters on the compiled loop, on a process pool or Dask."""

from dataclasses import dataclass
import socket
from urllib.parse import urlsplit

import numpy as np

from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import SHAPES
from wire_core.validation import ConfigError, duration as checked_duration, finite, instance, seed as checked_seed
from wire_core.validation import one_of, whole_number

from .models import coefficient_file

DEFAULT_VARY = "kj=-30%:+30%,friction=0:12,backlash=0:0.001"
SWEEP_CHUNK = 20            # runs per task of a sweep
CHUNK_BYTES = 256 * 2**20   # bytes of traces a task may hold
MAX_RUNS = 1_000_000        # plants per law
MAX_WORKERS = 1024


@dataclass
class Sweep:
    """A Monte Carlo sweep's data.

    Attributes
    ----------
    variations : list of wire_core.sweep.Variation
        The varied parameters, uniform on [low, high] (SI).
    samples : numpy.ndarray
        (n, len(variations)): the plants' varied values, the same for every law.
    tolerance : float
        The steady-state error (rad) up to which a stable run tracks.
    runs : dict
        {law: [findings and metrics of each plant]} (``Run.metrics``'s keys).
    summary : dict
        {law: {"runs", "stable", "tracks", metric: {"n", "p5", "p50", "p95"}}}.
    """

    variations: list
    samples: np.ndarray
    tolerance: float
    runs: dict
    summary: dict


def sweep(laws, vary=DEFAULT_VARY, n: int = 100, seed: int = 0, duration: float = 4.0, shape: str = "square",
          tolerance: float | None = None, workers: int | None = None, dask: str | None = None,
          progress=None, controllers_dir=None) -> Sweep:
    """Robustness of laws over random plants (``wire_core.sweep``), in chunks on a process pool.

    Parameters
    ----------
    laws : list of str, or str
        Law names (or "pd,hinf"): coefficient files ``NAME.yaml`` of ``controllers_dir`` (default
        the project's ``config/controllers``); each must run compiled (a LawForm).
    vary : str or dict
        ``"kj=-30%:+30%,friction=0:12"`` (relative or absolute SI bounds) or
        ``{"wire_stiffness": (4000.0, 8000.0)}``.
    n, seed : int
        Plants per law and the seed they are drawn with.
    duration : float
        Simulated seconds per run.
    shape : str
        Reference shape of the paper's 0.5 Hz, 1 rad wave.
    tolerance : float, optional
        A stable run *tracks* when its steady-state error is at most this (rad; default 0.05).
    workers : int, optional
        Local processes (default one per core); 1 runs the chunks in this process. A script
        that uses more needs its work under ``if __name__ == "__main__":`` (the pool spawns).
    dask : str, optional
        Address of a Dask scheduler to run the chunks on instead.
    progress : callable, optional
        ``progress(runs_done, runs_in_all)``: once when every input is checked, then after each
        chunk of runs.

    Returns
    -------
    Sweep

    Raises
    ------
    ConfigError
        Before any run, one line naming the argument as the ``wire-sim sweep`` option of the
        same name (``--vary: ...``, ``--laws: ...``).
    """
    from wire_core.sweep import TOLERANCE, draw_samples, parse_variations, plants, summarize
    from wire_core.validation import positive, read_yaml
    one_of("--reference", shape, SHAPES)   # a bad shape is refused in one line before any work
    duration = checked_duration("--duration", duration)
    n, seed = whole_number("--n", n, 1, MAX_RUNS), checked_seed("--seed", seed)
    if workers is not None:
        whole_number("--workers", workers, 1, MAX_WORKERS)
    if dask is not None:
        instance("--dask", dask, str, "a scheduler's address")
    base = PlantParameters.identified()
    if progress is not None and not callable(progress):
        raise ConfigError(f"progress: must be a callable progress(runs_done, runs_in_all) or None "
                          f"(got {type(progress).__name__} {progress!r:.60})")
    instance("--laws", laws, (str, list, tuple), "law names: a list, or one comma-separated string")
    laws = [name for name in laws.split(",") if name] if isinstance(laws, str) else list(laws)
    if not laws:
        raise ConfigError("--laws: name at least one law")
    instance("--vary", vary, (str, dict), "a string NAME=LOW:HIGH,... or a mapping {name: (low, high)}")
    variations = parse_variations(vary_text(vary), base)
    tolerance = TOLERANCE if tolerance is None else positive("--tolerance", tolerance)
    documents = {}
    for name in laws:
        path = coefficient_file(name, controllers_dir, "--laws")
        if not load_law_file(path).loop_compiled:    # refuse a bad file or law before any work starts
            raise ConfigError(f"--laws: law {name!r} has a Python update: a sweep runs compiled laws only "
                              "(docs/plugins.md)")
        documents[name] = read_yaml(path)
    samples = draw_samples(variations, n, seed)
    plant_dicts = plants(base, variations, samples)
    chunk = chunk_size(duration)
    tasks = {(name, start): (documents[name], {"shape": shape}, duration, plant_dicts[start:start + chunk], tolerance)
             for name in laws for start in range(0, len(plant_dicts), chunk)}
    per_task, done = {}, 0
    if progress:
        progress(0, len(laws) * len(plant_dicts))
    for key, results in _run_chunks(tasks, workers, dask):
        per_task[key] = results
        done += len(results)
        if progress:
            progress(done, len(laws) * len(plant_dicts))
    runs = {name: [] for name in laws}
    for key in tasks:
        runs[key[0]].extend(per_task[key])
    return Sweep(variations, samples, tolerance, runs, {name: summarize(runs[name]) for name in laws})


def vary_text(vary) -> str:
    """--vary's text of a mapping {name: (low, high)} (a string is that text already)."""
    if isinstance(vary, str):
        return vary
    items = []
    for name, bounds in vary.items():
        if not isinstance(name, str) or not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
            raise ConfigError(f"--vary: {name!r}: must be a (low, high) pair (got {bounds!r:.60})")
        low, high = (finite(f"--vary: {name}", bound) for bound in bounds)
        items.append(f"{name}={low!r}:{high!r}")
    return ",".join(items)


def chunk_size(duration: float) -> int:
    """Runs per task: SWEEP_CHUNK, fewer for long runs, so that a task's traces stay within
    CHUNK_BYTES (the compiled loop keeps angle, reference and command per tick and run)."""
    from wire_core.experiment import TICK
    per_run = 3 * 8 * max(1, round(duration / TICK))
    return max(1, min(SWEEP_CHUNK, CHUNK_BYTES // per_run))


def _init_worker():
    from wire_core.jit import numba   # numba loaded as the kernels load it
    numba.set_num_threads(1)   # one process per core already


def _refused(address: str) -> str | None:
    """Why a tcp:// scheduler address (or a bare host:port) cannot answer, when that is known at
    once: nothing listens at its port, or no such host. None otherwise: Client then tries for its
    timeout (a host that is slow to answer)."""
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:   # not a port: Client says why
        return None
    if parts.scheme != "tcp" or not host or port is None:
        return None
    try:
        socket.create_connection((host, port), timeout=2.0).close()
    except (ConnectionRefusedError, socket.gaierror) as error:
        return error.strerror or str(error)
    except OSError:   # a timeout, an unreachable network: Client tries for its own time
        pass
    return None


def _run_chunks(tasks: dict, workers, address):
    """Evaluate tasks {key: arguments} with ``wire_core.sweep.evaluate_chunk`` on a local process
    pool (``wire_core.parallel``) or a Dask scheduler; yields (key, results) as they finish."""
    from wire_core.parallel import as_finished
    from wire_core.sweep import evaluate_chunk
    if address:
        refused = _refused(address)
        if refused:
            raise ConfigError(f"--dask: cannot reach the scheduler at {address} ({refused})")
        from distributed import Client, as_completed as dask_completed
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as error:
            raise ConfigError(f"--dask: cannot reach the scheduler at {address} ({error})") from None
        with client:
            futures = {client.submit(evaluate_chunk, *arguments, pure=False): key for key, arguments in tasks.items()}
            by_key = {future.key: key for future, key in futures.items()}
            for future in dask_completed(list(futures)):
                yield by_key[future.key], future.result()
        return
    yield from as_finished(evaluate_chunk, tasks, workers, _init_worker)


