"""The options of a run and the one ``--params-file`` the launcher writes for all its nodes.

The file holds the parameters every node shares (``/**``: the clock, the run config, sim time)
and the per-node ones: the recorder's bag, the supervisor's mode, the lockstep clock's duration,
the profile player's profile, and in realtime runs the SCHED_FIFO priorities.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ros_nodes import names
from ros_nodes.launcher.console_phase import ConsoleOptions
from sim_core.run.modes import ClockMode, RunMode

WAKE_INTERVALS_S = {names.RECORDER: 0.02, names.SUPERVISOR: 0.005}
"""``executor_wake_interval_s`` of the nodes off the control path (:mod:`ros_nodes.executor`):
the recorder (1000-deep histories, so 1 s of slack) and the supervisor (its watchdog timers run at
20 Hz and see the wake-up's messages first) handle their messages in batches instead of waking,
and preempting the loop's processes, once per message."""


CONTROL_PATH = (
    names.LOAD_SOURCE,
    names.MODEL,
    names.SETPOINT,
    names.PLATFORM,
    names.PROFILE_PLAYER,
)
"""Nodes whose every cycle is on the loop's critical path (realtime priority in realtime runs). The
platform, whose timer is the loop's clock (the hardware loop, as in ros2_control), runs
:data:`PLATFORM_RT_BOOST` above the others, so a busy stage never delays a tick."""
PLATFORM_RT_BOOST = 10
OBSERVER_RT_PRIORITY = 1
"""SCHED_FIFO priority of the recorder and the supervisor in realtime runs with real-time
scheduling: below the loop, above every normal process, so neither is starved by the loop."""


@dataclass
class RunOptions:
    mode: str = RunMode.FEEDBACK.value
    clock: str = ClockMode.REALTIME.value
    duration_s: float | None = None
    config: Path | None = None
    profile: Path | None = None
    out: Path | None = None
    domain_id: int | None = None
    graph_timeout_s: float = 60.0
    stop_timeout_s: float = 20.0
    node_death_fault_timeout_s: float = 4.0
    """After a node died, how long the supervisor may take to fault (heartbeat 3 s) before the
    launcher's own estop."""
    report: bool = True
    rt_priority: int = 50
    """SCHED_FIFO priority of the control-path nodes in realtime runs (0: normal scheduling); the
    recorder and the supervisor get :data:`OBSERVER_RT_PRIORITY`, below them."""
    extra_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per-node parameter overrides (node name -> {name: value}); ``"/**"`` for all."""
    transport: str = "confined"
    """``confined``: the launcher's Fast DDS profile (loopback, shared memory, ``interface``);
    ``rmw``: the rmw's own transports (reachable from the network; for comparisons only)."""
    peers: tuple[str, ...] = ()
    """Distributed run: the IPv4 addresses of the other hosts (``ROS_STATIC_PEERS``)."""
    interface: str | None = None
    """Distributed run: the network interface the peers are reached over."""
    remote_nodes: tuple[str, ...] = ()
    """Distributed run: required nodes started on the peers (the launcher waits for them)."""
    external_nodes: tuple[str, ...] = ()
    """Required nodes this machine runs outside the launcher (a real platform or balance
    driver, a node started by hand): not started, waited for in the graph (docs/drivers.md)."""
    namespace: str = ""
    """The rig's ROS namespace (``/rig_a``; "" the root): every node, topic and service under it,
    so two rigs share a domain without seeing each other (:func:`~ros_nodes.names.check_namespace`
    writes it)."""
    console: ConsoleOptions | None = None
    """Serve the operator console (:mod:`ros_nodes.launcher.console_phase`); with ``operator`` the
    operator arms and starts the run from the page."""


def run_params(options: RunOptions, bag: Path, duration_s: float) -> dict[str, Any]:
    """The ``--params-file`` content: common parameters plus per-node ones."""
    common: dict[str, Any] = {
        "clock_mode": options.clock,
        "config_file": str(options.config.resolve()) if options.config else "",
        "use_sim_time": options.clock == ClockMode.LOCKSTEP,
    }
    document: dict[str, Any] = {"/**": {"ros__parameters": common}}
    per_node: dict[str, dict[str, Any]] = {
        names.RECORDER: {
            "bag_path": str(bag.resolve()),
            "mode": options.mode,
            "executor_wake_interval_s": WAKE_INTERVALS_S[names.RECORDER],
        },
        names.SUPERVISOR: {  # in lockstep its per-tick verdict is on the loop's path
            "mode": options.mode,
            "executor_wake_interval_s": WAKE_INTERVALS_S[names.SUPERVISOR]
            if options.clock == "realtime"
            else 0.0,
        },
        names.LOCKSTEP: {"loop.duration_s": float(duration_s), "use_sim_time": False},
    }
    if options.profile is not None:
        per_node[names.PROFILE_PLAYER] = {"profile_file": str(options.profile.resolve())}
    if options.clock == ClockMode.REALTIME and options.rt_priority > 0:
        for node in CONTROL_PATH:
            boost = PLATFORM_RT_BOOST if node == names.PLATFORM else 0
            priority = min(options.rt_priority + boost, 99)
            per_node.setdefault(node, {})["realtime_priority"] = priority
        for node in (names.RECORDER, names.SUPERVISOR):
            per_node[node]["realtime_priority"] = min(OBSERVER_RT_PRIORITY, options.rt_priority)
    for node, values in options.extra_params.items():
        if node == "/**":
            common.update(values)
        else:
            per_node.setdefault(node, {}).update(values)
    for node, values in per_node.items():
        document[names.qualified(node, options.namespace)] = {"ros__parameters": values}
    return document
