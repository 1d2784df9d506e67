"""Node processes: the command line, a start in its own session, a bounded stop.

A node runs as ``python -m ros_nodes.<module> --ros-args ...`` in its own session (a Ctrl-C in the
terminal reaches only the launcher, which then stops the nodes in order), stdout and stderr to
its log file. The stop is SIGINT, a bounded wait, then SIGKILL after the node wrote its threads'
stacks to its log.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ros_nodes import names

STACK_DUMP_WAIT_S = 0.5
"""How long a node that did not exit in time gets to write its stacks before SIGKILL."""


@dataclass
class NodeProcess:
    """One node's process and its log file."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    stop_signal_sent: float | None = None

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def send(self, sig: int) -> None:
        if self.popen.poll() is None:
            try:
                self.popen.send_signal(sig)
            except ProcessLookupError:
                pass


def node_command(name: str, params_file: Path, namespace: str = "") -> list[str]:
    """The command line of node ``name``; under ``namespace`` (``/rig_a``, "" for the root) all
    its topics, services and lifecycle clients move there (:func:`msgs_py.topics.relative`)."""
    ros_args = ["-r", f"__node:={name}"]
    if namespace:
        ros_args += ["-r", f"__ns:={namespace}"]
    return [
        sys.executable,
        "-m",
        names.MODULES[name],
        "--ros-args",
        *ros_args,
        "--params-file",
        str(params_file),
    ]


def start_node(
    name: str,
    params_file: Path,
    env: dict[str, str],
    log_dir: Path,
    *,
    namespace: str = "",
    keep_fds: Sequence[int] = (),
) -> NodeProcess:
    """Start node ``name`` (under ``namespace``) in its own session, stdout and stderr to
    ``log_dir/<name>.log``; ``keep_fds`` stay open in it (the domain lease's locks:
    :attr:`ros_nodes.launcher.domains.DomainLease.fds`)."""
    log_path = log_dir / f"{name}.log"
    with log_path.open("wb") as log:
        popen = subprocess.Popen(
            node_command(name, params_file, namespace),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
            pass_fds=tuple(keep_fds),
        )
    return NodeProcess(name, popen, log_path)


def stop_nodes(processes: list[NodeProcess], timeout_s: float = 10.0) -> dict[str, int]:
    """SIGINT to each, wait (bounded), SIGKILL what is left; returns name -> exit code.

    A node still running at the deadline is first asked for its threads' stacks
    (:data:`ros_nodes.names.STACK_DUMP_SIGNAL`, written to its log), then killed: it reports
    ``-9``.
    """
    for process in processes:
        process.send(signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    codes: dict[str, int] = {}
    for process in processes:
        remaining = max(deadline - time.monotonic(), 0.0)
        try:
            codes[process.name] = process.popen.wait(timeout=remaining)
        except subprocess.TimeoutExpired:
            codes[process.name] = kill_with_stack_dump(process.popen)
    return codes


def kill_with_stack_dump(popen: subprocess.Popen[Any]) -> int:
    """Ask a hung node for its stacks (into its log), then SIGKILL it; returns its exit code."""
    with contextlib.suppress(ProcessLookupError):
        popen.send_signal(names.STACK_DUMP_SIGNAL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        return popen.wait(timeout=STACK_DUMP_WAIT_S)
    popen.kill()
    return popen.wait()


def tail(path: Path, n_lines: int = 8) -> str:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join("    " + line for line in lines[-n_lines:])
