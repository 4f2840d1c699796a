"""DDS domains of this machine's runs and tests: each claims a free one, so none hears another.

A claim is an exclusive ``flock`` on ``$WIRE_SIM_DOMAIN_LOCKS/<id>.lock`` (default
``<tmp>/wire-testbed-domains``), held by the claiming process and released by the kernel when it
exits, even if it is killed. Domain 0, the ROS default, is left to other software. The lock
file says who holds it: ``run`` for a ``wire-sim run`` (which ``wire-sim switch`` and ``param``
look for), ``replay`` or ``test``.
"""

import fcntl
import os
from pathlib import Path
import tempfile

from wire_core.validation import ConfigError

DOMAINS = range(1, 102)   # 1..101: ROS_DOMAIN_IDs whose DDS ports stay below Linux's ephemeral ones
VALID = range(0, 233)     # what ROS 2 accepts at all
_HELD = []                # claims kept for the rest of this process (own_domain_id)


def lock_dir() -> Path:
    return Path(os.environ.get("WIRE_SIM_DOMAIN_LOCKS") or Path(tempfile.gettempdir()) / "wire-testbed-domains")


class NoFreeDomain(RuntimeError):
    """Every domain of DOMAINS is claimed."""


class DomainClaim:
    """An exclusive claim of one domain, held until ``release`` (or the process's end)."""

    def __init__(self, domain_id: int, handle):
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()     # closing the file drops the lock
            self._handle = None

    def __enter__(self) -> "DomainClaim":
        return self

    def __exit__(self, *_exc) -> None:
        self.release()


def _lock_file(domain_id: int) -> Path:
    return lock_dir() / f"{domain_id}.lock"


def _try_lock(domain_id: int):
    """An open handle holding domain_id's lock, or None if another process holds it."""
    lock_dir().mkdir(parents=True, exist_ok=True)
    handle = open(_lock_file(domain_id), "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def claim(purpose: str, first: int | None = None) -> DomainClaim:
    """The first free domain from ``first`` (default: one derived from the process id), wrapping
    around DOMAINS; its lock file records ``purpose`` and the process id."""
    start = DOMAINS.index(first) if first in DOMAINS else os.getpid() % len(DOMAINS)
    for offset in range(len(DOMAINS)):
        domain_id = DOMAINS[(start + offset) % len(DOMAINS)]
        handle = _try_lock(domain_id)
        if handle is not None:
            handle.truncate(0)
            handle.write(f"{purpose} {os.getpid()}\n")
            handle.flush()
            return DomainClaim(domain_id, handle)
    raise NoFreeDomain(f"no free DDS domain in {DOMAINS.start}..{DOMAINS.stop - 1}: every one is claimed "
                       f"(lock files in {lock_dir()})")


def claimed(purpose: str) -> list[int]:
    """The domains other processes hold for ``purpose`` now."""
    found = []
    for domain_id in DOMAINS:
        path = _lock_file(domain_id)
        if not path.exists():
            continue
        handle = _try_lock(domain_id)
        if handle is not None:          # nobody holds it
            handle.close()
            continue
        holder = path.read_text().split()
        if holder and holder[0] == purpose:
            found.append(domain_id)
    return found


def own_domain_id(explicit: int | None = None, purpose: str = "run") -> int:
    """The domain a run publishes on: ``explicit`` (--domain-id), else $ROS_DOMAIN_ID, else a free
    one, claimed for the rest of this process."""
    if explicit is None and os.environ.get("ROS_DOMAIN_ID"):
        explicit = int(os.environ["ROS_DOMAIN_ID"])
    if explicit is not None:
        if explicit not in VALID:
            raise ConfigError(f"--domain-id: must be in {VALID.start}..{VALID.stop - 1} (got {explicit})")
        return explicit
    try:
        _HELD.append(claim(purpose))
    except NoFreeDomain as error:
        raise ConfigError(str(error)) from None
    return _HELD[-1].domain_id


def running_graph_domain(explicit: int | None = None) -> int:
    """The domain of the graph to talk to: ``explicit``, else $ROS_DOMAIN_ID, else that of the one
    ``wire-sim run`` going on this machine."""
    if explicit is not None or os.environ.get("ROS_DOMAIN_ID"):
        return own_domain_id(explicit)
    runs = claimed("run")
    if len(runs) != 1:
        found = f"{len(runs)} are" if runs else "none is"
        raise ConfigError(f"--domain-id: needed, as {found} going on this machine"
                          + (f" (domains {', '.join(map(str, runs))})" if runs else ""))
    return runs[0]
