"""ROS domain ids leased with a lock file, and the environment of a node process.

Concurrent launchers and tests on one machine each hold their own ``ROS_DOMAIN_ID``: an
exclusive ``flock`` on a file per id, released when the lease is closed or the process ends.
"""

from __future__ import annotations

import fcntl
import os
import random
import time
from dataclasses import dataclass
from typing import IO

from ros_nodes.launcher.errors import RunError
from ros_nodes.teardown import LOCK_DIR
from sim_core.errors import ConfigError

DOMAIN_RANGE = (100, 169)
"""Domain ids the launcher picks from (tests use their own range; 0..232 are valid)."""


@dataclass
class DomainLease:
    """A ROS domain id held with an exclusive lock file for as long as the lease is open."""

    domain_id: int
    _handle: IO[str] | None = None

    def release(self) -> None:
        if self._handle is not None:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None


def reserve_domain_id(
    domain_id: int | None = None, low: int = DOMAIN_RANGE[0], high: int = DOMAIN_RANGE[1]
) -> DomainLease:
    """Lock ``domain_id``, or a free id in ``[low, high]`` tried in a pid-seeded random order.

    The lock (``flock`` on a file per id) keeps concurrent launchers and tests on this machine
    apart; it is released when the process ends, however it ends.
    """
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    if domain_id is not None:
        if not 0 <= domain_id <= 232:
            raise ConfigError(f"--domain-id = {domain_id}: expected 0 to 232")
        candidates = [domain_id]
    else:
        candidates = list(range(low, high + 1))
        random.Random(os.getpid() ^ time.monotonic_ns()).shuffle(candidates)
    for candidate in candidates:
        handle = (LOCK_DIR / f"{candidate}.lock").open("w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return DomainLease(candidate, handle)
    raise RunError(f"no free ROS domain id in {candidates[0]}..{candidates[-1]} (all in use here)")


def node_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of a node process: local discovery only, its domain, single-threaded BLAS."""
    env = dict(os.environ if base is None else base)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(name, "1")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return env
