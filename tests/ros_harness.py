"""Helpers of the ROS integration tests: node processes in a private domain, bounded graph waits.

Every test gets its own ``ROS_DOMAIN_ID`` from :data:`TEST_DOMAINS` (locked with
:func:`ros_nodes.launcher.reserve_domain_id`, so parallel pytest workers and launchers never
share one), LOCALHOST discovery, and processes that are always killed at teardown. Waits poll the
rclpy graph API (or a future) with a deadline: no sleeps.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ros_nodes import launcher, names

TEST_DOMAINS = (170, 229)
"""Domain ids of the tests (the launcher picks from 100..169 by default)."""

REPO = Path(__file__).resolve().parent.parent


IDEAL_SERVO: dict[str, Any] = {
    "model": "ideal",
    "delay_s": 0.0,
    "position_noise_std": 0.0,
    "velocity_noise_std": 0.0,
    "acceleration_noise_std": 0.0,
    "position_quantum": 0.0,
}
"""A servo axis config of a perfect, noise-free platform axis (realtime plumbing runs)."""


def quiet_config_data() -> dict[str, Any]:
    """The embedded default run config without the gust, on an ideal noise-free platform (a
    mapping to write as YAML): a realtime run of it checks the plumbing and timing."""
    from sim_core.run_config import DEFAULT_RUN_CONFIG

    data: dict[str, Any] = yaml.safe_load(DEFAULT_RUN_CONFIG.read_text(encoding="utf-8"))
    data["gust"]["amplitude_m_s"] = 0.0
    data["platform"] = {"heave_servo": dict(IDEAL_SERVO), "pitch_servo": dict(IDEAL_SERVO)}
    return data


def latest_run(out: Path) -> Path:
    """The run directory ``hybrid-tunnel run --out OUT`` wrote last (``OUT/latest``)."""
    link = out / "latest"
    assert link.is_symlink(), f"{link}: expected a link to the last run; {out} holds " + str(
        sorted(p.name for p in out.iterdir()) if out.is_dir() else "nothing"
    )
    return link.resolve()


def write_profile(path: Path, duration_s: float = 1.0, amplitude_m: float = 0.005) -> Path:
    """A smooth heave/pitch profile (one sine period, inside the default envelope)."""
    from sim_core.studies.profile import write_profile as write

    t = np.linspace(0.0, duration_s, int(duration_s * 200) + 1)
    w = 2 * np.pi / duration_s
    heave = amplitude_m * np.sin(w * t) ** 2
    pitch = 0.2 * amplitude_m * np.sin(w * t) ** 2
    dheave = amplitude_m * w * np.sin(2 * w * t)
    ddheave = 2 * amplitude_m * w * w * np.cos(2 * w * t)
    positions = np.column_stack([heave, pitch])
    velocities = np.column_stack([dheave, 0.2 * dheave])
    accelerations = np.column_stack([ddheave, 0.2 * ddheave])
    return write(path, t, positions, velocities, accelerations, metadata={"source": "test"})


class NodeSet:
    """Node processes of one test, in one private domain, with an in-process graph observer."""

    def __init__(self, work_dir: Path) -> None:
        self.work_dir = work_dir
        self.lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
        self.domain_id = self.lease.domain_id
        self.env = launcher.node_environment(self.domain_id)
        self.processes: dict[str, launcher.NodeProcess] = {}
        self._context: Any = None
        self.node: Any = None

    # --- processes -------------------------------------------------------------------------

    def start(self, nodes: Iterable[str], parameters: dict[str, Any]) -> None:
        """Start ``nodes`` with one params file (``{"/**": {...}, node: {...}}`` plain values)."""
        document = {key: {"ros__parameters": values} for key, values in parameters.items()}
        params_file = self.work_dir / f"params_{len(self.processes)}.yaml"
        params_file.write_text(yaml.safe_dump(document))
        for name in nodes:
            self.processes[name] = launcher.start_node(
                name, params_file, self.env, self.work_dir, keep_fds=self.lease.fds
            )

    def log(self, name: str) -> str:
        return self.processes[name].log_path.read_text(errors="replace")

    def signal(self, name: str, sig: int) -> None:
        self.processes[name].send(sig)

    def wait_exit(self, name: str, timeout_s: float = 15.0) -> int:
        return self.processes[name].popen.wait(timeout=timeout_s)

    def close(self) -> None:
        """Always-kill teardown: SIGINT, a bounded wait, then SIGKILL."""
        launcher.stop_nodes(list(self.processes.values()), timeout_s=10.0)
        if self.node is not None:
            self.node.destroy_node()
            self._context.try_shutdown()
            self.node = None
        self.lease.release()

    # --- graph observer --------------------------------------------------------------------

    def observer(self) -> Any:
        """An rclpy node in the test's domain (own context, no signal handlers)."""
        if self.node is None:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
            import rclpy
            from rclpy.context import Context
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.signals import SignalHandlerOptions

            self._context = Context()
            rclpy.init(
                context=self._context,
                domain_id=self.domain_id,
                signal_handler_options=SignalHandlerOptions.NO,
            )
            self.node = rclpy.create_node("test_observer", context=self._context)
            self.executor = SingleThreadedExecutor(context=self._context)
            self.executor.add_node(self.node)
        return self.node

    def wait_for(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Spin the observer until ``done()``; fail naming ``what`` and dead nodes on timeout."""
        self.observer()
        deadline = time.monotonic() + timeout_s
        while not done():
            dead = {n: p.returncode for n, p in self.processes.items() if p.returncode is not None}
            if time.monotonic() > deadline or dead:
                logs = "\n".join(f"--- {n}\n{self.log(n)[-1500:]}" for n in self.processes)
                raise AssertionError(
                    f"timed out after {timeout_s} s waiting for {what}; exited: {dead}\n{logs}"
                )
            self.executor.spin_once(timeout_sec=0.05)

    def node_names(self) -> set[str]:
        return {name for name, _ in self.observer().get_node_names_and_namespaces()}

    def wait_for_nodes(self, nodes: Iterable[str], timeout_s: float = 60.0) -> None:
        wanted = set(nodes)
        self.wait_for(lambda: wanted <= self.node_names(), timeout_s, f"nodes {sorted(wanted)}")

    def call_trigger(self, service: str, timeout_s: float = 10.0) -> tuple[bool, str]:
        from std_srvs.srv import Trigger

        client = self.observer().create_client(Trigger, service)
        self.wait_for(client.service_is_ready, timeout_s, f"service {service}")
        future = client.call_async(Trigger.Request())
        self.wait_for(future.done, timeout_s, f"the answer of {service}")
        self.node.destroy_client(client)
        result = future.result()
        return bool(result.success), str(result.message)

    def subscribe_latest(self, msg_type: Any, topic: str, qos_profile: Any) -> dict[str, Any]:
        """Keep the latest message of ``topic`` in the returned dict under ``"msg"``."""
        box: dict[str, Any] = {}
        self.observer().create_subscription(
            msg_type, topic, lambda msg: box.__setitem__("msg", msg), qos_profile
        )
        return box


def run_cli(
    args: list[str], timeout_s: float = 180.0, **kwargs: Any
) -> subprocess.CompletedProcess[str]:
    """Run ``hybrid-tunnel ARGS`` as a process (bounded)."""
    return subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env=_cli_env(),
        cwd=REPO,
        check=False,
        **kwargs,
    )


def start_cli(args: list[str], *, sigint_ignored: bool = False) -> subprocess.Popen[str]:
    """Start ``hybrid-tunnel ARGS`` as a process, stdout piped line-buffered; with
    ``sigint_ignored`` born with SIGINT ignored, as a shell starts a command in the background
    (``cmd &``): what the launcher must handle itself."""
    env = _cli_env()
    command = [sys.executable, "-m", "ros_nodes.cli.main", *args]
    if sigint_ignored:  # the disposition survives exec: the shell's `trap '' INT`
        command = ["sh", "-c", 'trap "" INT; exec "$@"', "sh", *command]
    return subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        env=env,
        cwd=REPO,
    )


def wait_line(process: subprocess.Popen[str], needle: str, timeout_s: float) -> list[str]:
    """Read the process output until a line containing ``needle`` (bounded); the lines read."""
    import selectors

    lines: list[str] = []
    selector = selectors.DefaultSelector()
    assert process.stdout is not None
    selector.register(process.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not selector.select(timeout=0.2):
            if process.poll() is not None:
                break
            continue
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if needle in line:
            return lines
    process.kill()
    raise AssertionError(f"no line with {needle!r} within {timeout_s} s; output:\n{''.join(lines)}")


def _cli_env() -> dict[str, str]:
    env = launcher.node_environment(0)
    env.pop("ROS_DOMAIN_ID")  # the launcher picks a free domain itself
    return env


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def kill_tree(process: subprocess.Popen[str]) -> None:
    """SIGKILL a launcher and its node processes (which live in their own sessions)."""
    if process.poll() is None:
        for child in _children(process.pid):
            try:
                os.kill(child, signal.SIGKILL)
            except ProcessLookupError:
                pass
        process.kill()
    process.wait(timeout=10)


ALL_NODES = tuple(names.MODULES)
