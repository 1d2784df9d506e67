"""A bag writer in its own process, killed with SIGKILL once enough messages are durable.

Shared by the bag tests (the reader recovers every durable message) and the repair tests (a
killed bag is what they repair). The writer writes balance wrenches (``force.x`` is the step) and,
with ``with_clock``, a ``/clock`` message after each, stamped ``1 s + step ms`` (the wrenches
published :data:`PUBLISH_DELAY_NS` later), and prints its durable message count whenever it
changes.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
WAIT_S = 60.0

PUBLISH_DELAY_NS = 250_000
"""The wrenches' publish time after their stamp (so a reader that returned the log time as the
publish time would be seen)."""

_WRITER = r"""
import sys
from msgs_py import convert, topics
from msgs_py.bag.writer import BagWriter
path, config_text, with_clock = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
writer = BagWriter(path, config_text=config_text, chunk_size_bytes=4096,
                   flush_interval_ns=None)
durable, step = -1, 0
while True:
    stamp = 1_000_000_000 + step * 1_000_000
    writer.write_message(topics.BALANCE_WRENCH, stamp,
                         convert.wrench_to_msg([step, 1, 2, 3, 4, 5], stamp),
                         publish_time_ns=stamp + PUBLISH_DELAY_NS)
    if with_clock:
        writer.write_message(topics.CLOCK_TOPIC, stamp, convert.clock_to_msg(stamp))
    step += 1
    if writer.durable_message_count != durable:
        durable = writer.durable_message_count
        print(durable, flush=True)
"""
_SCRIPT = f"PUBLISH_DELAY_NS = {PUBLISH_DELAY_NS}\n{_WRITER}"


def killed_bag(path: Path, n_durable: int, *, config_text: str, with_clock: bool = False) -> int:
    """Write the bag ``path`` in a child process and SIGKILL it once at least ``n_durable``
    messages are durable (waiting at most :data:`WAIT_S`); the durable count it last printed."""
    process = subprocess.Popen(
        [sys.executable, "-c", _SCRIPT, str(path), config_text, "1" if with_clock else "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    durable = 0
    try:
        assert process.stdout is not None
        selector = selectors.DefaultSelector()
        selector.register(process.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + WAIT_S
        while durable < n_durable:
            remaining = deadline - time.monotonic()
            assert remaining > 0, f"writer did not make {n_durable} messages durable in {WAIT_S} s"
            if not selector.select(timeout=remaining):
                continue
            line = process.stdout.readline()
            assert line, f"writer exited early: {process.stderr.read() if process.stderr else ''}"
            durable = int(line)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        for pipe in (process.stdout, process.stderr):
            if pipe is not None:
                pipe.close()
    assert process.returncode == -signal.SIGKILL
    return durable
