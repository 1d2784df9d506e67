"""Node options: the ROS parameters that say which run a node process takes part in.

They are not part of a run config file (they name the file, the clock, the bag of one run), but
are typed, bounded and documented like it (``docs/run_config.md``, section "Node parameters"),
declared through the same schema-to-parameter path, and set with ``-p NAME:=VALUE`` or a
``--params-file``. Parameter names are the field names, without a section prefix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from sim_core.config.schema import Validated, param
from sim_core.run.modes import ClockMode, RunMode


@dataclass(frozen=True)
class NodeOptions(Validated):
    """Every node of a run."""

    clock_mode: ClockMode = param(
        ClockMode.REALTIME,
        description="realtime: platform on a wall timer; lockstep: data-driven on /clock",
    )
    config_file: str = param(
        "", description="run config YAML (docs/run_config.md); empty: the shipped default run"
    )
    realtime_priority: int = param(
        0,
        description="SCHED_FIFO priority of every thread of the node's process (executor and DDS "
        "threads); 0: normal (SCHED_OTHER) scheduling. Needs CAP_SYS_NICE or an rtprio limit "
        "(/etc/security/limits.conf); without it the node warns and runs normally",
        ge=0,
        le=99,
    )
    executor_wake_interval_s: float = param(
        0.0,
        description="shortest wall time between two wake-ups of the node's executor; 0: wake "
        "on every event. A node off the control path (recorder, supervisor) batches its "
        "messages this way instead of waking once per message",
        unit="s",
        ge=0,
        le=0.1,
    )


@dataclass(frozen=True)
class SupervisorOptions(Validated):
    """The supervisor."""

    mode: RunMode = param(RunMode.FEEDBACK, description="run mode")
    required_nodes: tuple[str, ...] = param(
        (),
        description="nodes that must be up and configured to start, and stay up; empty: the "
        "nodes a run of this mode and clock needs",
    )


@dataclass(frozen=True)
class RecorderOptions(Validated):
    """The recorder."""

    bag_path: str = param("", description="bag directory to create (must not exist); required")
    mode: RunMode = param(RunMode.FEEDBACK, description="run mode, stored in the bag")


@dataclass(frozen=True)
class LoadSourceOptions(Validated):
    """The simulated tunnel and balance."""

    wind_off: bool = param(
        False,
        description="the tunnel's fan off: the specimen in still air, only its inertia and "
        "apparent mass on the balance (a wind-off record: specimen identify, a tare)",
    )


@dataclass(frozen=True)
class ModelNodeOptions(Validated):
    """The aeroelastic model."""

    model_artifact: str = param(
        "", description="saved numerical-substructure model artifact; empty: build from config"
    )


@dataclass(frozen=True)
class ProfilePlayerOptions(Validated):
    """The profile player (feedforward)."""

    profile_file: str = param(
        "", description="motion profile CSV (docs/motion_profile.md); required"
    )
    autostart: bool = param(True, description="play from the first measured state")
    loop: bool = param(False, description="start over at the end of the profile")


@dataclass(frozen=True)
class BagPlayerOptions(Validated):
    """The bag player (replay of a recorded run's model inputs)."""

    bag_path: str = param("", description="bag directory to play; required")
    pace: Literal["lockstep", "rate"] = param(
        "lockstep",
        description="lockstep: next step after the target; rate: wall timer at the period",
    )
    step_timeout_s: float = param(
        5.0, description="wall time to wait for the target of a step (lockstep)", unit="s", gt=0
    )
    start_timeout_s: float = param(
        30.0, description="wall time to wait for the model's topics to be matched", unit="s", gt=0
    )
    wait_for_model: bool = param(True, description="start when the model's topics are matched")


@dataclass(frozen=True)
class ConsoleOptions(Validated):
    """The operator console (docs/console.md)."""

    mode: RunMode = param(RunMode.FEEDBACK, description="run mode")
    host: str = param("127.0.0.1", description="address the page binds")
    port: int = param(8080, description="TCP port of the page (0: any free port)", ge=0)
    allow_remote: bool = param(False, description="allow a bind beyond loopback (with token)")
    runs_dir: str = param("runs", description="directory of earlier runs listed by the page")
    update_rate_hz: float = param(
        20.0,
        description="rate of the page's updates (the data are decimated to it)",
        unit="Hz",
        gt=0.0,
        le=100.0,
    )
    foxglove_port: int = param(
        -1,
        description="port of a Foxglove WebSocket server with the same channels (-1: none, "
        "0: any free port)",
        ge=-1,
    )
