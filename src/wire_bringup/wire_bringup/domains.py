"""DDS domains of this machine's runs and tests: each claims a free one, so none hears another.

A claim is an exclusive ``flock`` on ``$WIRE_SIM_DOMAIN_LOCKS/<id>.lock`` (default
``/tmp/wire-testbed-domains``, shared by every user: the folder is sticky and world-writable),
held by the claiming process and by the node processes it starts (they inherit the locked
file), and released by the kernel when the last of them exits, even if it is killed. Domain 0,
the ROS default, is left to other software. The lock file says who holds it: ``run`` for a
``wire-sim run`` (which ``wire-sim switch`` and ``param`` look for), ``replay``, ``bench`` or
``test``, and the process id.

A run's DDS participants announce themselves every 0.2 s (``DISCOVERY_PROFILE``, Fast DDS's
default is 3 s). Fast DDS 2.14 sends a new participant's first announcement before it listens
(``RTPSParticipantImpl::enable``), so the immediate answer of a participant already there is lost
about every other time on this machine, and the newcomer (``wire-sim switch``, a node started
later) hears of it only at its next periodic announcement: 0-3 s by default, 0-0.2 s here.
"""

import fcntl
import os
from pathlib import Path

from wire_core.validation import ConfigError

DOMAINS = range(1, 102)   # 1..101: ROS_DOMAIN_IDs whose DDS ports stay below Linux's ephemeral ones
VALID = range(0, 233)     # what ROS 2 accepts at all
_HELD = []                # claims kept for the rest of this process (own_domain_id)
DISCOVERY_PROFILE = Path(__file__).with_name("fastdds_discovery.xml")   # announcements every 0.2 s
PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"   # Fast DDS 2.x reads its default profile from it


def lock_dir() -> Path:
    return Path(os.environ.get("WIRE_SIM_DOMAIN_LOCKS") or "/tmp/wire-testbed-domains")


class NoFreeDomain(RuntimeError):
    """Every domain of DOMAINS is claimed."""


class DomainClaim:
    """An exclusive claim of one domain, held until ``release`` (or the process's end)."""

    def __init__(self, domain_id: int, handle):
        self.domain_id = domain_id
        self._handle = handle

    def fileno(self) -> int:
        """The locked file's descriptor: pass it to a child process and the lock lives on in it."""
        return self._handle.fileno()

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
    """An open handle holding domain_id's lock, or None if another process holds it (or owns a
    lock file this user cannot open)."""
    return _lock(_lock_file(domain_id))


def _lock(path: Path):
    """An open handle holding the exclusive lock of ``path``, or None if another process holds it
    (or owns a lock file this user cannot open)."""
    folder = lock_dir()
    if not folder.is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        try:
            folder.chmod(0o1777)
        except PermissionError:
            pass
    try:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:
        return None
    handle = os.fdopen(descriptor, "r+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    try:
        os.fchmod(descriptor, 0o666)    # so that another user can claim it once it is free
    except PermissionError:
        pass
    return handle


def _held(path: Path) -> bool:
    """Whether another process holds the lock file ``path``: it exists and cannot be locked here."""
    if not path.exists():
        return False
    handle = _lock(path)
    if handle is None:
        return True
    handle.close()
    return False


def _hold(domain_id: int, purpose: str) -> DomainClaim | None:
    handle = _try_lock(domain_id)
    if handle is None:
        return None
    handle.truncate(0)
    handle.write(f"{purpose} {os.getpid()}\n")
    handle.flush()
    return DomainClaim(domain_id, handle)


def claim(purpose: str, first: int | None = None) -> DomainClaim:
    """The first free domain from ``first`` (default: one derived from the process id), wrapping
    around DOMAINS; its lock file records ``purpose`` and the process id."""
    start = DOMAINS.index(first) if first in DOMAINS else os.getpid() % len(DOMAINS)
    for offset in range(len(DOMAINS)):
        held = _hold(DOMAINS[(start + offset) % len(DOMAINS)], purpose)
        if held is not None:
            return held
    raise NoFreeDomain(f"no free DDS domain in {DOMAINS.start}..{DOMAINS.stop - 1}: every one is claimed "
                       f"(lock files in {lock_dir()})")


def holder(domain_id: int) -> list[str] | None:
    """What the lock file of a held domain says (``[purpose, pid]``, ``[]`` if it cannot be read),
    None if nobody holds domain_id (domains outside DOMAINS are never claimed)."""
    if domain_id not in DOMAINS or not _held(_lock_file(domain_id)):
        return None
    try:
        return _lock_file(domain_id).read_text().split()
    except OSError:
        return []


def claimed(purpose: str) -> list[int]:
    """The domains other processes hold for ``purpose`` now."""
    found = []
    for domain_id in DOMAINS:
        words = holder(domain_id)
        if words is not None and words[:1] == [purpose] and words[1:2] != [str(os.getpid())]:
            found.append(domain_id)
    return found


def held_descriptors(domain_id: int) -> tuple:
    """The locked file of domain_id if this process claimed it (own_domain_id), for the node
    processes it starts on that domain."""
    return tuple(held.fileno() for held in _HELD if held.domain_id == domain_id)


def _explicit(explicit: int | None) -> int | None:
    """--domain-id, else $ROS_DOMAIN_ID, checked; None if neither is given."""
    if explicit is None and os.environ.get("ROS_DOMAIN_ID"):
        text = os.environ["ROS_DOMAIN_ID"]
        if not (text.strip().isascii() and text.strip().isdigit()):
            raise ConfigError(f"ROS_DOMAIN_ID: must be a whole number (got {text!r})")
        explicit = int(text)
    if explicit is not None and explicit not in VALID:
        raise ConfigError(f"--domain-id: must be in {VALID.start}..{VALID.stop - 1} (got {explicit})")
    return explicit


def announce_often() -> None:
    """The DDS participants this process and its children create from now on announce themselves
    every 0.2 s (DISCOVERY_PROFILE), unless the user chose a Fast DDS profile of their own."""
    if DISCOVERY_PROFILE.is_file():
        os.environ.setdefault(PROFILE_VARIABLE, str(DISCOVERY_PROFILE))


def _publisher_lock(domain_id: int) -> Path:
    return lock_dir() / f"{domain_id}.graph.lock"


def graph_held(domain_id: int) -> bool:
    """Whether a process of this machine holds domain_id's graph lock: a run or a replay is going
    on it (or starting)."""
    return domain_id in DOMAINS and _held(_publisher_lock(domain_id))


def hold_publisher(domain_id: int, purpose: str, option: str) -> None:
    """Take the domain's graph lock for the rest of this process: one graph (a run, a replay)
    publishes the lockstep topics on a domain of this machine at a time, whoever reserved the
    domain. Another holder is refused in one line naming it."""
    held = _lock(_publisher_lock(domain_id))
    if held is None:
        try:
            words = _publisher_lock(domain_id).read_text().split()
        except OSError:
            words = []
        who = f"wire-sim {words[0]} (pid {words[1]})" if len(words) >= 2 else "another wire-sim"
        raise ConfigError(f"{option}: ROS_DOMAIN_ID {domain_id} is taken: {who} publishes the graph's topics on it "
                          "on this machine; choose another, or leave the domain out for a free one")
    held.truncate(0)
    held.write(f"{purpose} {os.getpid()}\n")
    held.flush()
    _HELD.append(DomainClaim(domain_id, held))


def own_domain_id(explicit: int | None = None, purpose: str = "run") -> int:
    """The domain a run publishes on: ``explicit`` (--domain-id), else $ROS_DOMAIN_ID, else a free
    one. Either is claimed for the rest of this process if nobody holds it (a test session that
    chose the domain holds it already), and the run's participants will announce themselves
    often there (announce_often), so that a ``wire-sim switch`` finds them at once. A run and a
    replay also take the domain's graph lock (hold_publisher): a second graph on a domain of this
    machine is refused before it starts."""
    announce_often()
    domain_id = _explicit(explicit)
    option = "--domain-id" if explicit is not None else "ROS_DOMAIN_ID"
    if domain_id is not None:
        held = _hold(domain_id, purpose) if domain_id in DOMAINS else None
        if held is not None:
            _HELD.append(held)
    else:
        try:
            _HELD.append(claim(purpose))
        except NoFreeDomain as error:
            raise ConfigError(str(error)) from None
        domain_id = _HELD[-1].domain_id
    hold_publisher(domain_id, purpose, option)
    return domain_id


def running_graph_domain(explicit: int | None = None) -> int:
    """The domain of the graph to talk to: ``explicit``, else $ROS_DOMAIN_ID, else that of the one
    ``wire-sim run`` going on this machine."""
    domain_id = _explicit(explicit)
    if domain_id is not None:
        return domain_id
    runs = claimed("run")
    if len(runs) != 1:
        found = f"{len(runs)} are" if runs else "none is"
        raise ConfigError(f"--domain-id: needed, as {found} going on this machine"
                          + (f" (domains {', '.join(map(str, runs))})" if runs else ""))
    return runs[0]
