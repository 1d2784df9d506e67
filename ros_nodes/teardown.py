"""One DDS participant of a ROS domain torn down at a time on this machine (a lock file).

Why: rmw_fastrtps destroys a process's Fast DDS participant in ``rcl_node_fini`` of its last
node, and the first thing it does is ``DomainParticipant::set_listener(nullptr)``. In Fast DDS
2.14 (the PyPI ROS wheels) that call waits for a discovery callback in flight with a busy loop
that keeps re-taking the mutex the callback needs to finish, with no timeout; the callback then
never finishes, and the process spins in ``destroy_node`` until it is killed (Fast-DDS#6513 for
the busy loop). A discovery callback is in flight whenever another participant of the domain adds
or removes an endpoint at that moment: exactly what the other nodes of a run do when they are all
stopped together. Captured with gdb on a hung setpoint publisher (2 of 4 loops of the ROS tests):
the main thread in ``set_listener`` under ``rmw_destroy_node``, a receive thread in
``onReaderDiscovery`` (a reader of another node removed) waiting for that mutex.

So a node destroys its endpoints and its participant only while holding an exclusive ``flock``
on a file per domain: the other nodes of the run wait (their endpoints unchanged, so no discovery
callback reaches the one tearing down) and go next. The wait is bounded
(:data:`TEARDOWN_LOCK_WAIT_S`: a peer stuck for another reason delays the others, never hangs
them), and the lock goes with the process however it ends.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

LOCK_DIR = Path(tempfile.gettempdir()) / "hybrid_tunnel_domains"
"""Lock files of the ROS domains in use here (the launcher's leases, these teardown locks)."""
TEARDOWN_LOCK_WAIT_S = 5.0
"""How long a node waits for the domain's teardown lock before tearing down anyway."""
_POLL_S = 0.005


def teardown_lock_path(domain_id: str | None = None) -> Path:
    """The teardown lock file of ``domain_id`` (default: this process's ``ROS_DOMAIN_ID``)."""
    domain = (domain_id if domain_id is not None else os.environ.get("ROS_DOMAIN_ID", "")) or "0"
    return LOCK_DIR / f"{domain.strip()}.teardown.lock"


@contextlib.contextmanager
def participant_teardown(
    domain_id: str | None = None, wait_s: float = TEARDOWN_LOCK_WAIT_S
) -> Iterator[bool]:
    """Hold the domain's teardown lock for the block (yields whether it was had in ``wait_s``)."""
    path = teardown_lock_path(domain_id)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = path.open("a")
    except OSError:
        yield False  # no lock directory (read-only tmp): tear down unserialised
        return
    with handle:
        held = False
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held = True
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    break
                time.sleep(_POLL_S)
        try:
            yield held
        finally:
            if held:
                fcntl.flock(handle, fcntl.LOCK_UN)
