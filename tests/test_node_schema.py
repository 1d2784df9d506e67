"""Every parameter a node declares is a field of the typed schema (the run config's sections or
the node options), documented in docs/run_config.md: no tunable outside it.

The nodes are built in-process on an observer's context (no spinning needed to declare).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sim_core.config import node_options
from sim_core.loop.setpoints import SetpointConfig
from sim_core.run_config import RunConfig, load_run_config
from tests.ros_harness import NodeSet, write_profile

pytestmark = pytest.mark.ros

RCLPY_OWN = {"use_sim_time", "start_type_description_service"}
"""Parameters rclpy declares on every node itself."""
REPO = Path(__file__).resolve().parent.parent


def _dotted(instance: Any, prefix: str) -> Iterator[str]:
    for field in dataclasses.fields(instance):
        value = getattr(instance, field.name)
        name = f"{prefix}.{field.name}" if prefix else field.name
        if dataclasses.is_dataclass(value):
            yield from _dotted(value, name)
        else:
            yield name


def _schema_names() -> set[str]:
    config = load_run_config()
    found: set[str] = set()
    for field in dataclasses.fields(RunConfig):
        if field.name not in ("wing", "aircraft"):
            found |= set(_dotted(getattr(config, field.name), field.name))
    for cls in (
        node_options.NodeOptions,
        node_options.SupervisorOptions,
        node_options.RecorderOptions,
        node_options.LoadSourceOptions,
        node_options.ModelNodeOptions,
        node_options.ProfilePlayerOptions,
        node_options.BagPlayerOptions,
        node_options.ConsoleOptions,
    ):
        found |= {field.name for field in dataclasses.fields(cls)}
    # the setpoint publisher's generator section
    found |= set(_dotted(SetpointConfig(), "setpoint"))
    return found


def _built_nodes(tmp_path: Path, context: Any) -> Iterator[Any]:
    from rclpy.parameter import Parameter

    from ros_nodes.nodes.aeroelastic_model import AeroelasticModel
    from ros_nodes.nodes.bag_player import BagPlayer
    from ros_nodes.nodes.console import Console
    from ros_nodes.nodes.load_source import LoadSource
    from ros_nodes.nodes.lockstep_clock import LockstepClock
    from ros_nodes.nodes.motion_platform import MotionPlatform
    from ros_nodes.nodes.profile_player import ProfilePlayer
    from ros_nodes.nodes.recorder import Recorder
    from ros_nodes.nodes.setpoint_publisher import SetpointPublisher
    from ros_nodes.nodes.supervisor import Supervisor

    profile = write_profile(tmp_path / "profile.csv")
    overrides = {
        Recorder: [Parameter("bag_path", value=str(tmp_path / "bag"))],
        ProfilePlayer: [Parameter("profile_file", value=str(profile))],
        BagPlayer: [Parameter("bag_path", value=str(REPO / "bags" / "feedback"))],
        Console: [Parameter("port", value=0)],
    }
    for cls in (
        Supervisor,
        SetpointPublisher,
        LockstepClock,
        AeroelasticModel,
        MotionPlatform,
        LoadSource,
        Recorder,
        ProfilePlayer,
        BagPlayer,
        Console,
    ):
        node = cls(context=context, parameter_overrides=overrides.get(cls, []))
        if hasattr(node, "trigger_configure"):
            node.trigger_configure()
        try:
            yield node
        finally:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()


def test_every_declared_parameter_is_in_the_typed_schema(tmp_path: Path) -> None:
    schema = _schema_names()
    docs = (REPO / "docs" / "run_config.md").read_text(encoding="utf-8")
    nodes = NodeSet(tmp_path)
    outside: dict[str, list[str]] = {}
    try:
        for node in _built_nodes(tmp_path, nodes.observer().context):
            declared = set(node._parameters) - RCLPY_OWN
            stray = sorted(declared - schema)
            if stray:
                outside[node.get_name()] = stray
            for name in declared:  # documented under its section's table or the node options
                assert f"`{name.split('.')[-1]}`" in docs, f"{node.get_name()}: {name} undocumented"
    finally:
        nodes.close()
    assert not outside, f"parameters outside the typed schema: {outside}"
