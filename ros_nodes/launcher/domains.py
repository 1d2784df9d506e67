"""ROS domain ids leased with lock files, and the environment of a node process.

Concurrent launchers and tests on one machine each hold their own ``ROS_DOMAIN_ID`` (or, two rigs
in one domain, their own namespace in it): an exclusive ``flock`` on a file per id, taken by the
launcher and inherited by every node it starts (:attr:`DomainLease.fds`), so the id stays taken
until the last process of the run has ended, a node the launcher could not stop included. A
namespaced run in a given domain (``--domain-id N --namespace /rig_a``) shares the domain's lock
and holds its namespace's exclusively: rigs under different namespaces share a domain, two runs in
one namespace (or one at the root and one under a namespace) do not.
"""

from __future__ import annotations

import fcntl
import os
import random
import time
from dataclasses import dataclass, field
from typing import IO

from ros_nodes import names
from ros_nodes.launcher.errors import RunError
from ros_nodes.teardown import LOCK_DIR
from sim_core.errors import ConfigError

DOMAIN_RANGE = (100, 169)
"""Domain ids the launcher picks from (tests use their own range; 0..232 are valid)."""


@dataclass
class DomainLease:
    """A ROS domain id (and the run's namespace in it) held with lock files for as long as the
    lease is open in this process or in a child that inherited :attr:`fds`."""

    domain_id: int
    namespace: str = ""
    _handles: list[IO[str]] = field(default_factory=list)

    @property
    def fds(self) -> tuple[int, ...]:
        """The lock files' descriptors, for a child process to inherit (``pass_fds``)."""
        return tuple(handle.fileno() for handle in self._handles)

    def release(self) -> None:
        """Close this process's hold; a child that inherited :attr:`fds` keeps the lock until it
        ends (closing, not unlocking: an unlock would drop the children's hold too)."""
        for handle in self._handles:
            handle.close()
        self._handles = []


def _lock(name: str, mode: int) -> IO[str] | None:
    handle = (LOCK_DIR / name).open("a")
    try:
        fcntl.flock(handle, mode | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def reserve_domain_id(
    domain_id: int | None = None,
    low: int = DOMAIN_RANGE[0],
    high: int = DOMAIN_RANGE[1],
    namespace: str = "",
) -> DomainLease:
    """Lock ``domain_id`` (shared with other namespaces when ``namespace`` is given), or a free
    id in ``[low, high]`` tried in a pid-seeded random order (exclusively).

    ``RunError`` when the id, or the namespace in it, is taken here.
    """
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    if domain_id is not None:
        if not 0 <= domain_id <= 232:
            raise ConfigError(f"--domain-id = {domain_id}: expected 0 to 232")
        if namespace:
            shared = _lock(f"{domain_id}.lock", fcntl.LOCK_SH)
            own = _lock(f"{domain_id}{namespace.replace('/', '.')}.lock", fcntl.LOCK_EX)
            if shared is not None and own is not None:
                return DomainLease(domain_id, namespace, [shared, own])
            for handle in (shared, own):
                if handle is not None:
                    handle.close()
            raise RunError(
                f"ROS domain {domain_id} namespace {namespace} is taken here: a run in it (or at "
                "its root), or a node process of an earlier one, still holds it"
            )
        candidates = [domain_id]
    else:
        candidates = list(range(low, high + 1))
        random.Random(os.getpid() ^ time.monotonic_ns()).shuffle(candidates)
    for candidate in candidates:
        handle = _lock(f"{candidate}.lock", fcntl.LOCK_EX)
        if handle is not None:
            return DomainLease(candidate, namespace, [handle])
    if domain_id is not None:
        raise RunError(
            f"ROS domain {domain_id} is taken here: a run in it, or a node process of an earlier "
            "one, still holds it (--namespace shares a domain between rigs)"
        )
    raise RunError(f"no free ROS domain id in {low}..{high} (all in use here)")


def node_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of a node process: local discovery only, its domain, single-threaded BLAS."""
    env = dict(os.environ if base is None else base)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env[names.LAUNCHER_PID_ENV] = str(os.getpid())  # the nodes end with this process
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(name, "1")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return env
