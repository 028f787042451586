"""A private DDS domain per run, and a guard against strangers on the run's topics.

Why: every `foa` command used to join ROS_DOMAIN_ID (0 by default), so two runs on one machine
read each other's messages, and a simulated /usv/cmd_vel went wherever that domain reached.

`lease_domain` picks a domain id that no DDS participant on this host uses (Fast DDS binds UDP
port 7400 + 250 d + 10 + 2 p for participant p of domain d; a port we cannot bind means the
domain is taken) and holds an exclusive lock file for it while the run lives, so two `foa`
commands started at the same instant cannot pick the same one. `StrangerGuard` then checks the
publishers of every topic the run's nodes subscribe: each must belong to one of the run's own
nodes (by name) in the run's own DDS participants (by GUID prefix); anything else is a stranger.
"""

from __future__ import annotations

import errno
import fcntl
import os
import random
import socket
import tempfile
import time

DOMAIN_MAX = 232                    # the largest id whose Fast DDS ports fit in 16 bits
PROBED_PARTICIPANTS = 16            # participant indices probed per domain
LOCK_DIR = os.path.join(tempfile.gettempdir(), "foa-domains")
UNKNOWN_NAME = "_NODE_NAME_UNKNOWN_"     # rmw's node name of an endpoint not (yet) tied to a node
UNNAMED_GRACE_S = 3.0
DISCOVERY_SETTLE_S = 3.5                 # > the DDS participant announcement period (3 s): a stranger has announced itself


class IsolationError(RuntimeError):
    """The run cannot be isolated (no free domain, the chosen one is taken, a stranger)."""


def domain_in_use(domain_id: int) -> bool:
    """Whether a DDS participant on this host holds one of the domain's unicast discovery ports."""
    base = 7400 + 250 * int(domain_id)
    for participant in range(PROBED_PARTICIPANTS):
        for port in (base + 10 + 2 * participant, base + 11 + 2 * participant):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind(("127.0.0.1", port))
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    return True
                raise
            finally:
                sock.close()
    return False


class DomainLease:
    """A domain id held by this process (an flock on LOCK_DIR/<id>.lock) until release()."""

    def __init__(self, domain_id: int, fd: int | None):
        self.domain_id = domain_id
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _lock(domain_id: int) -> int | None:
    os.makedirs(LOCK_DIR, exist_ok=True)
    fd = os.open(os.path.join(LOCK_DIR, f"{domain_id}.lock"), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def check_domain_id(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= DOMAIN_MAX:
        raise IsolationError(f"--domain-id {value!r}: must be an integer in 0..{DOMAIN_MAX}")
    return value


def lease_domain(requested: int | None = None) -> DomainLease:
    """A private domain: `requested` if given (refused if another foa command holds it), else
    the first free one in a random order (ids 101..232 first: tests and users pick low ids)."""
    if requested is not None:
        requested = check_domain_id(requested)
        fd = _lock(requested)
        if fd is None:
            raise IsolationError(f"--domain-id {requested}: another foa command on this machine is using it")
        return DomainLease(requested, fd)
    high = list(range(101, DOMAIN_MAX + 1))
    low = list(range(1, 101))
    rng = random.Random(os.getpid() ^ time.monotonic_ns())
    rng.shuffle(high)
    rng.shuffle(low)
    for domain_id in high + low:
        fd = _lock(domain_id)
        if fd is None:
            continue
        if domain_in_use(domain_id):
            os.close(fd)
            continue
        return DomainLease(domain_id, fd)
    raise IsolationError(f"no free DDS domain id in 1..{DOMAIN_MAX} on this machine")


def _prefix(gid) -> bytes:
    """The DDS participant part (GUID prefix, 12 bytes) of an endpoint GID."""
    return bytes(gid)[:12]


class StrangerGuard:
    """Checks the publishers of the topics that `nodes` subscribe against the run's own nodes.

    own_names: every node name the run starts (in this process or as child processes).
    The guard's node publishes on a private topic once, to learn this process's participant;
    in-process runs (shared_participant=True) then accept publishers of that participant only.
    With child processes, each of the run's node names must map to one participant: a second
    participant using one of the names, or any other name, is a stranger.
    """

    def __init__(self, nodes, own_names, shared_participant: bool, extra_topics=(), domain_id=None):
        from std_msgs.msg import Empty

        self.domain_id = domain_id
        self._nodes = list(nodes)
        self._node = self._nodes[0]
        self.own_names = set(own_names)
        self._shared = shared_participant
        self._extra = list(extra_topics)
        self._marker = f"/_foa_guard_{os.getpid()}_{random.getrandbits(32):08x}"
        self._marker_pub = self._node.create_publisher(Empty, self._marker, 1)
        self._own_prefix = None
        self._prefix_of: dict = {}
        self._unnamed: dict = {}

    def watch(self, nodes) -> None:
        """Also check the topics that `nodes` subscribe."""
        self._nodes += [n for n in nodes if n not in self._nodes]

    def topics(self) -> list:
        names = set(self._extra)
        for node in self._nodes:
            for sub in node.subscriptions:
                names.add(sub.topic_name)
        return sorted(names)

    def _own(self):
        if self._own_prefix is None:
            for info in self._node.get_publishers_info_by_topic(self._marker):
                self._own_prefix = _prefix(info.endpoint_gid)
        return self._own_prefix

    def ready(self) -> bool:
        """Whether the guard knows this process's participant (its checks mean something)."""
        return self._own() is not None

    def preflight(self, executor, settle_s: float = DISCOVERY_SETTLE_S, timeout_s: float = 15.0) -> str:
        """Before the run's other nodes exist: spin for settle_s (what loopback discovery
        takes) and accept publishers of this process only. '' or what the stranger is."""
        start = time.monotonic()
        while True:
            executor.spin_once(timeout_sec=0.05)
            stranger = self.check(only_own_participant=True)
            elapsed = time.monotonic() - start
            pending = any(time.monotonic() - t < UNNAMED_GRACE_S for t in self._unnamed.values())
            if stranger or (self.ready() and elapsed >= settle_s and not pending):
                return stranger
            if elapsed > timeout_s:
                return ""

    def check(self, only_own_participant: bool = False) -> str:
        """'' if every publisher is the run's own, else what the stranger is."""
        own = self._own()
        if own is None:
            return ""          # the graph has not shown our own marker yet: check next time
        shared = self._shared or only_own_participant
        for topic in self.topics():
            for info in self._node.get_publishers_info_by_topic(topic):
                name = info.node_name if info.node_namespace in ("/", "") else \
                    f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                prefix = _prefix(info.endpoint_gid)
                who = f"node '{name}' (DDS participant {prefix.hex()})"
                if name.endswith(UNKNOWN_NAME) and prefix != own:
                    # Another process's endpoints are discovered before its node names: give
                    # the names time to arrive; a participant that never names itself is a stranger.
                    first = self._unnamed.setdefault(prefix, time.monotonic())
                    if time.monotonic() - first < UNNAMED_GRACE_S:
                        continue
                    who = f"a DDS participant ({prefix.hex()}) that names no ROS node"
                if name not in self.own_names:
                    return f"a stranger publishes on {topic}: {who} is not part of this run"
                if shared:
                    if prefix != own:
                        return f"a stranger publishes on {topic}: {who} uses this run's node name from another process"
                    continue
                known = self._prefix_of.setdefault(name, prefix)
                if known != prefix:
                    return (f"a stranger publishes on {topic}: two participants ({known.hex()}, {prefix.hex()}) "
                            f"run a node named '{name}'")
        return ""
