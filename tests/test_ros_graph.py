"""The real nodes as processes: names, topics, types, QoS as in msgs_py, services, descriptors."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from msgs_py import qos, topics
from ros_nodes import names
from tests.ros_harness import ALL_NODES, NodeSet, write_profile

pytestmark = pytest.mark.ros

PUBLISHERS = {
    topics.BALANCE_WRENCH: {names.LOAD_SOURCE},
    topics.MODEL_TARGET: {names.MODEL, names.PROFILE_PLAYER},
    topics.PLATFORM_SETPOINT: {names.SETPOINT},
    topics.PLATFORM_JOINT_STATES: {names.PLATFORM},
    topics.PLATFORM_MEASURED: {names.PLATFORM},
    topics.CLOCK_TOPIC: {names.LOCKSTEP},
    topics.SUPERVISOR_STATE: {names.SUPERVISOR},
    topics.SETPOINT_COMMAND: {names.SUPERVISOR},
}


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeSet]:
    work = tmp_path_factory.mktemp("ros_graph")
    profile = write_profile(work / "profile.csv")
    nodes = NodeSet(work)
    try:
        nodes.start(
            ALL_NODES,
            {
                "/**": {"clock_mode": "realtime"},
                names.RECORDER: {"bag_path": str(work / "bag")},
                names.PROFILE_PLAYER: {"profile_file": str(profile)},
            },
        )
        nodes.wait_for_nodes(ALL_NODES)
        yield nodes
    finally:
        nodes.close()


def _wait_topic(graph: NodeSet, topic: str, publishers: set[str]) -> list:
    node = graph.observer()
    found: list = []

    def ready() -> bool:
        found[:] = node.get_publishers_info_by_topic(topic)
        return publishers <= {info.node_name for info in found}

    graph.wait_for(ready, 30.0, f"publishers {publishers} of {topic}")
    return found


def test_node_names(graph: NodeSet) -> None:
    assert set(ALL_NODES) <= graph.node_names()


@pytest.mark.parametrize("topic", sorted(PUBLISHERS))
def test_topic_types_and_qos(graph: NodeSet, topic: str) -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    expected_type = topics.TOPICS[topic].type_name
    spec = qos.qos_for(topic, "realtime")  # the graph runs on the realtime clock
    infos = _wait_topic(graph, topic, PUBLISHERS[topic])
    for info in infos:
        if info.node_name not in PUBLISHERS[topic]:
            continue
        assert info.topic_type == expected_type, f"{topic} from {info.node_name}"
        reliability = {
            "reliable": ReliabilityPolicy.RELIABLE,
            "best_effort": ReliabilityPolicy.BEST_EFFORT,
        }[spec.reliability]
        durability = {
            "volatile": DurabilityPolicy.VOLATILE,
            "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
        }[spec.durability]
        assert info.qos_profile.reliability == reliability, f"{topic} from {info.node_name}"
        assert info.qos_profile.durability == durability, f"{topic} from {info.node_name}"


def test_diagnostics_from_every_node(graph: NodeSet) -> None:
    infos = _wait_topic(graph, topics.DIAGNOSTICS, set(ALL_NODES))
    assert {i.topic_type for i in infos} == {topics.DIAGNOSTIC_ARRAY}


def test_recorder_subscribes_every_topic(graph: NodeSet) -> None:
    node = graph.observer()
    wanted = set(topics.TOPICS)

    def ready() -> bool:
        return all(
            names.RECORDER in {i.node_name for i in node.get_subscriptions_info_by_topic(t)}
            for t in wanted
        )

    graph.wait_for(ready, 30.0, "the recorder's subscriptions")


def test_services(graph: NodeSet) -> None:
    node = graph.observer()
    wanted = set(topics.SERVICES)

    def ready() -> bool:
        services = dict(node.get_service_names_and_types())
        return all(services.get(s) == [topics.TRIGGER] for s in wanted)

    graph.wait_for(ready, 30.0, f"Trigger services {sorted(wanted)}")


@pytest.mark.parametrize("managed", names.LIFECYCLE_NODES)
def test_managed_nodes_come_up_inactive(graph: NodeSet, managed: str) -> None:
    from lifecycle_msgs.srv import GetState

    node = graph.observer()
    client = node.create_client(GetState, f"/{managed}/get_state")
    graph.wait_for(client.service_is_ready, 30.0, f"/{managed}/get_state")
    future = client.call_async(GetState.Request())
    graph.wait_for(future.done, 10.0, f"the state of {managed}")
    assert future.result().current_state.label == "inactive"


def test_parameters_have_descriptors_with_ranges(graph: NodeSet) -> None:
    from rcl_interfaces.srv import DescribeParameters

    node = graph.observer()
    client = node.create_client(DescribeParameters, f"/{names.SETPOINT}/describe_parameters")
    graph.wait_for(client.service_is_ready, 30.0, "describe_parameters")
    request = DescribeParameters.Request()
    request.names = ["platform.heave_limits.max_jerk", "setpoint.limit_margin", "clock_mode"]
    future = client.call_async(request)
    graph.wait_for(future.done, 10.0, "the descriptors")
    jerk, margin, clock = future.result().descriptors
    assert "jerk limit" in jerk.description and "per s^3" in jerk.description
    assert jerk.floating_point_range[0].from_value == 0.0
    assert margin.floating_point_range[0].to_value == pytest.approx(0.1)
    assert "realtime" in clock.additional_constraints


def test_bag_dir_created(graph: NodeSet) -> None:
    bag = Path(graph.work_dir) / "bag"
    graph.wait_for((bag / "metadata.yaml").is_file, 10.0, "the bag metadata.yaml")
