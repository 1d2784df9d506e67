"""Bags: written by msgs_py.bag.writer, read back by rosbags and mcap's reader; SIGKILL survival."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from rcl_interfaces.msg import Log
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String

from msgs_py import convert, qos, schemas, topics
from msgs_py.bag.layout import CONFIG_ATTACHMENT, METADATA_FILE, RUN_METADATA_NAME
from msgs_py.bag.reader import (
    control_payloads,
    is_finished,
    mcap_file,
    read_bag,
    read_metadata,
    read_run_info,
)
from msgs_py.bag.writer import BagStreamWriter, BagWriter
from sim_core.errors import DataError
from tests.killed_writer import PUBLISH_DELAY_NS, killed_bag

REPO = Path(__file__).resolve().parents[1]
N_STEPS = 400
CONFIG_TEXT = "run:\n  mode: feedback\n  loop_rate_hz: 1000\n"
T0_NS = 1_700_000_000_000_000_000


def _wrench(step: int) -> np.ndarray:
    return np.array([0.1, -0.2, 30.0, 4.5, -0.75, 0.01]) * (1 + step) + step * 1e-3


def _motion(step: int) -> np.ndarray:
    return np.array([[0.01, 0.02], [0.3, -0.4], [5.0, -6.0]]) * np.sin(0.01 * step + 0.1)


def _stamp(step: int) -> int:
    return T0_NS + step * 1_000_000


def _write_run(path: Path) -> dict[str, int]:
    """A bag with every recorded type, through both write paths; returns the per-topic counts."""
    wrench_encoder = serialize_dynamic(
        topics.WRENCH_STAMPED, schemas.schema_text(topics.WRENCH_STAMPED)
    )[topics.WRENCH_STAMPED]
    with BagWriter(path, config_text=CONFIG_TEXT, software_version="9.9.9") as writer:
        assert (path / METADATA_FILE).is_file(), "metadata.yaml must exist from the start"
        for step in range(N_STEPS):
            stamp = _stamp(step)
            wrench_msg = convert.wrench_to_msg(_wrench(step), stamp)
            # the recorder path: CDR bytes as received
            writer.write_serialized(topics.BALANCE_WRENCH, stamp, wrench_encoder(wrench_msg))
            writer.write_message(
                topics.MODEL_TARGET, stamp, convert.joint_trajectory_to_msg(*_motion(step), stamp)
            )
            writer.write_message(
                topics.PLATFORM_SETPOINT,
                stamp,
                convert.joint_trajectory_to_msg(*(_motion(step) * 0.5), stamp),
            )
            motion = _motion(step) * 0.25
            writer.write_message(
                topics.PLATFORM_JOINT_STATES,
                stamp,
                convert.joint_state_to_msg(motion[0], motion[1], stamp),
            )
            writer.write_message(
                topics.PLATFORM_MEASURED, stamp, convert.joint_trajectory_to_msg(*motion, stamp)
            )
            writer.write_message(topics.CLOCK_TOPIC, stamp, convert.clock_to_msg(stamp))
            if step % 100 == 0:
                status = convert.diagnostic_status(
                    convert.DiagnosticLevel.WARN if step else convert.DiagnosticLevel.OK,
                    "platform",
                    f"step {step}",
                    {"step": step},
                )
                writer.write_message(
                    topics.DIAGNOSTICS, stamp, convert.diagnostic_array([status], stamp)
                )
                log = Log(level=20, name="supervisor", msg=f"step {step}", line=step)
                log.stamp = convert.stamp_ns_to_time(stamp)
                writer.write_message(topics.ROSOUT, stamp, log)
        writer.write_message(topics.SUPERVISOR_STATE, _stamp(N_STEPS), String(data="DONE"))
        writer.write_message(
            topics.SUPERVISOR_STATE, _stamp(N_STEPS), {"data": "IDLE"}, publish_time_ns=_stamp(0)
        )
    per_hundred = N_STEPS // 100
    return {
        topics.BALANCE_WRENCH: N_STEPS,
        topics.MODEL_TARGET: N_STEPS,
        topics.PLATFORM_SETPOINT: N_STEPS,
        topics.PLATFORM_JOINT_STATES: N_STEPS,
        topics.PLATFORM_MEASURED: N_STEPS,
        topics.CLOCK_TOPIC: N_STEPS,
        topics.DIAGNOSTICS: per_hundred,
        topics.ROSOUT: per_hundred,
        topics.SUPERVISOR_STATE: 2,
    }


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    path = tmp_path_factory.mktemp("bags") / "run"
    return path, _write_run(path)


def _check_values(topic: str, stamp_ns: int, message: Any, steps: dict[str, int]) -> None:
    """Check a decoded message (mcap_ros2 or rosbags object) against what was written."""
    if topic in (topics.DIAGNOSTICS, topics.ROSOUT, topics.SUPERVISOR_STATE):
        return
    step = steps[topic]
    steps[topic] += 1
    assert stamp_ns == _stamp(step), topic
    if topic == topics.BALANCE_WRENCH:
        np.testing.assert_array_equal(convert.wrench_from_msg(message), _wrench(step))
        assert convert.header_stamp_ns(message) == _stamp(step)
    elif topic == topics.MODEL_TARGET:
        np.testing.assert_array_equal(convert.joint_trajectory_from_msg(message), _motion(step))
    elif topic == topics.PLATFORM_SETPOINT:
        np.testing.assert_array_equal(
            convert.joint_trajectory_from_msg(message), _motion(step) * 0.5
        )
    elif topic == topics.PLATFORM_JOINT_STATES:
        expected = (_motion(step) * 0.25)[:2]
        np.testing.assert_array_equal(convert.joint_state_from_msg(message), expected)
    elif topic == topics.PLATFORM_MEASURED:
        np.testing.assert_array_equal(
            convert.joint_trajectory_from_msg(message), _motion(step) * 0.25
        )
    elif topic == topics.CLOCK_TOPIC:
        assert convert.clock_from_msg(message) == _stamp(step)


def test_mcap_reader_round_trip(run_bag: tuple[Path, dict[str, int]]) -> None:
    path, counts = run_bag
    assert is_finished(path)
    steps = dict.fromkeys(counts, 0)
    read_counts = dict.fromkeys(counts, 0)
    other: dict[str, list[Any]] = {topics.DIAGNOSTICS: [], topics.ROSOUT: [], "state": []}
    publish: dict[str, int] = {}
    for topic, stamp_ns, message, publish_ns in read_bag(path):
        read_counts[topic] += 1
        _check_values(topic, stamp_ns, message, steps)
        if topic == topics.SUPERVISOR_STATE:
            publish[message.data] = publish_ns
        else:
            assert publish_ns == stamp_ns, f"{topic}: no publish time given, so the log time"
        if topic == topics.DIAGNOSTICS:
            other[topic].append(convert.diagnostic_from_msg(message.status[0]))
        elif topic == topics.ROSOUT:
            other[topic].append((message.level, message.name, message.msg, message.line))
        elif topic == topics.SUPERVISOR_STATE:
            other["state"].append(message.data)
    assert read_counts == counts
    assert publish == {"DONE": _stamp(N_STEPS), "IDLE": _stamp(0)}, "the publish times as written"
    assert [r.message for r in other[topics.DIAGNOSTICS]] == ["step 0", "step 100", "step 200",
                                                            "step 300"]  # fmt: skip
    assert other[topics.DIAGNOSTICS][1].level == convert.DiagnosticLevel.WARN
    assert other[topics.DIAGNOSTICS][1].values == {"step": "100"}
    assert other[topics.ROSOUT][3] == (20, "supervisor", "step 300", 300)
    assert other["state"] == ["DONE", "IDLE"]


def test_mcap_file_follows_the_ros2_profile(run_bag: tuple[Path, dict[str, int]]) -> None:
    path, counts = run_bag
    with mcap_file(path).open("rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(counts.values())
        assert len(summary.chunk_indexes) > 1, "small chunks expected"
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert {s.name for s in summary.schemas.values()} == set(topics.RECORDED_TYPES)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        for schema in summary.schemas.values():
            assert schema.data.decode() == schemas.schema_text(schema.name)
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(counts)
        for topic, channel in channels.items():
            assert channel.message_encoding == "cdr"
            assert summary.schemas[channel.schema_id].name == topics.TOPICS[topic].type_name
            offered = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert offered == [qos.to_rosbag2_dict(qos.qos_for(topic))]
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata[RUN_METADATA_NAME]["software_version"] == "9.9.9"
        assert yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])["message_count"] == sum(
            counts.values()
        )
        attachments = {a.name: a for a in reader.iter_attachments()}
        assert attachments[CONFIG_ATTACHMENT].data.decode() == CONFIG_TEXT
        assert attachments[CONFIG_ATTACHMENT].media_type == "application/yaml"
    info, config = read_run_info(path)
    assert config == CONFIG_TEXT and info["software_version"] == "9.9.9"


def test_metadata_yaml_matches_contents(run_bag: tuple[Path, dict[str, int]]) -> None:
    path, counts = run_bag
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert (path / "run_0.mcap").is_file()
    assert info["message_count"] == sum(counts.values())
    assert info["starting_time"]["nanoseconds_since_epoch"] == _stamp(0)
    assert info["duration"]["nanoseconds"] == _stamp(N_STEPS) - _stamp(0)
    assert info["files"][0]["message_count"] == sum(counts.values())
    assert info["ros_distro"] == "jazzy"
    assert info["custom_data"]["software_version"] == "9.9.9"
    listed = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {name: t["message_count"] for name, t in listed.items()} == counts
    for name, entry in listed.items():
        metadata = entry["topic_metadata"]
        assert metadata["type"] == topics.TOPICS[name].type_name
        assert metadata["serialization_format"] == "cdr"
        assert metadata["type_description_hash"] == schemas.type_hash(metadata["type"])
        assert metadata["offered_qos_profiles"] == [qos.to_rosbag2_dict(qos.qos_for(name))]


def test_rosbags_reads_the_bag(run_bag: tuple[Path, dict[str, int]]) -> None:
    path, counts = run_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        assert reader.message_count == sum(counts.values())
        assert reader.ros_distro == "jazzy"
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        for connection in reader.connections:
            assert connection.msgtype == topics.TOPICS[connection.topic].type_name
            assert connection.digest == schemas.type_hash(connection.msgtype)
            (profile,) = connection.ext.offered_qos_profiles
            spec = qos.qos_for(connection.topic)
            assert profile.depth == spec.depth
            assert profile.reliability.name.lower() == spec.reliability
            assert profile.durability.name.lower() == spec.durability
        steps = dict.fromkeys(counts, 0)
        seen = 0
        for connection, stamp_ns, raw in reader.messages():
            message = store.deserialize_cdr(raw, connection.msgtype)
            _check_values(connection.topic, stamp_ns, message, steps)
            seen += 1
        assert seen == sum(counts.values())
        assert steps[topics.BALANCE_WRENCH] == N_STEPS


def test_control_payloads_are_the_control_topics_with_a_resend_once(tmp_path: Path) -> None:
    path = tmp_path / "resent"
    wrench = [b"\x00\x01\x00\x00" + bytes([k]) * 8 for k in range(3)]
    with BagWriter(path) as writer:
        # a lockstep re-send (same bytes again), then the same bytes after another sample
        for data in (wrench[0], wrench[0], wrench[1], wrench[0], wrench[2], wrench[2]):
            writer.write_serialized(topics.BALANCE_WRENCH, _stamp(0), data)
        writer.write_serialized(topics.CLOCK_TOPIC, _stamp(0), b"\x00\x01\x00\x00" + bytes(8))
    found = control_payloads(path)
    assert set(found) == set(qos.CONTROL_TOPICS)
    assert found[topics.BALANCE_WRENCH] == [wrench[0], wrench[1], wrench[0], wrench[2]]
    assert found[topics.PLATFORM_SETPOINT] == []


def test_writer_rejects_misuse(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "a") as writer:
        with pytest.raises(DataError, match="add_topic"):
            writer.write_serialized("/not/ours", 0, b"")
        with pytest.raises(DataError, match="cannot encode"):
            writer.write_message(topics.BALANCE_WRENCH, 0, {"wrench": {"force": {"x": "?"}}})
        writer.add_topic("/extra/wrench", topics.WRENCH_STAMPED, qos.CONTROL)
        with pytest.raises(DataError, match="already"):
            writer.add_topic("/extra/wrench")
        metadata = read_metadata(tmp_path / "a")
        assert [t["topic_metadata"]["name"] for t in metadata["topics_with_message_count"]] == [
            topics.BALANCE_WRENCH,
            "/extra/wrench",
        ], "metadata.yaml lists topics as they are added"
    with pytest.raises(DataError, match="exists already"):
        BagWriter(tmp_path / "a")
    with pytest.raises(DataError, match="closed"):
        writer.write_serialized(topics.BALANCE_WRENCH, 0, b"")


def test_writer_adopts_an_empty_directory_and_refuses_one_with_anything_in_it(
    tmp_path: Path,
) -> None:
    """A run's directory is made empty (atomically) by its launcher; the recorder's bag goes in
    it. Anything already there is never overwritten."""
    (tmp_path / "run").mkdir()
    with BagWriter(tmp_path / "run") as writer:
        writer.write_serialized(topics.BALANCE_WRENCH, 0, b"\x00\x01\x00\x00" + bytes(8))
    assert is_finished(tmp_path / "run")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(DataError, match="exists already and is not empty"):
        BagWriter(tmp_path / "other")
    assert [p.name for p in (tmp_path / "other").iterdir()] == ["notes.txt"]


def test_time_based_flush_makes_every_message_durable(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b", flush_interval_ns=0) as writer:
        for step in range(5):
            writer.write_message(topics.CLOCK_TOPIC, _stamp(step), convert.clock_to_msg(step))
            assert writer.durable_message_count == step + 1


def test_bag_survives_sigkill(tmp_path: Path) -> None:
    path = tmp_path / "killed"
    durable = killed_bag(path, 2000, config_text="killed: true\n")
    assert not is_finished(path), "a killed writer cannot have written the footer"
    records = list(read_bag(path))
    assert len(records) >= durable, f"read {len(records)} messages, {durable} were durable"
    for index, (topic, stamp_ns, message, publish_ns) in enumerate(records):
        assert topic == topics.BALANCE_WRENCH
        assert stamp_ns == 1_000_000_000 + index * 1_000_000
        assert publish_ns == stamp_ns + PUBLISH_DELAY_NS, "a killed bag's publish times are read"
        assert message.wrench.force.x == index
    metadata = read_metadata(path)
    assert metadata["topics_with_message_count"][0]["topic_metadata"]["name"] == (
        topics.BALANCE_WRENCH
    )
    info, config = read_run_info(path)
    assert config == "killed: true\n" and "software_version" in info


def test_truncated_file_yields_a_prefix_of_the_messages(
    run_bag: tuple[Path, dict[str, int]], tmp_path: Path
) -> None:
    """A file cut at any byte (a kill in the middle of a write) reads as a prefix, no error."""
    source = mcap_file(run_bag[0]).read_bytes()
    full = [(topic, stamp) for topic, stamp, *_ in read_bag(run_bag[0])]
    rng = np.random.default_rng(7)
    cuts = sorted({*rng.integers(8, len(source), size=25).tolist(), 8, 9, len(source) - 1})
    previous = 0
    for cut in cuts:
        target = tmp_path / f"cut_{cut}.mcap"
        target.write_bytes(source[:cut])
        assert not is_finished(target)
        got = [(topic, stamp) for topic, stamp, *_ in read_bag(target)]
        assert got == full[: len(got)], f"cut at byte {cut}: not a prefix"
        assert len(got) >= previous, f"cut at byte {cut}: fewer messages than a shorter cut"
        previous = len(got)
    assert previous == len(full), "cutting only the final magic byte must lose no message"


@pytest.mark.parametrize(("ours", "theirs"), [("zstd", "ZSTD"), ("lz4", "LZ4"), ("", "NONE")])
def test_stream_writer_writes_what_the_plain_mcap_writer_writes(
    tmp_path: Path, ours: str, theirs: str
) -> None:
    """``msgs_py.bag.mcap_writer.McapStreamWriter`` (chunk indexes spilled to a file) must leave the
    stream byte-for-byte as mcap's own writer makes it, every chunk indexed."""
    import io

    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from msgs_py.bag.mcap_writer import McapStreamWriter

    def write(writer: Any) -> None:
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("s", "ros2msg", b"a schema")
        channels = [writer.register_channel(t, "cdr", schema, {"k": t}) for t in ("/a", "/b")]
        writer.add_metadata("run", {"x": "1"})
        writer.add_attachment(1, 2, "config.yaml", "application/yaml", b"a: 1\n")
        for i in range(3000):
            writer.add_message(channels[i % 3 == 0], log_time=i, publish_time=i, data=bytes(40))
            if i == 1500:
                writer.flush()
        writer.add_metadata("rosbag2", {"y": "2"})
        writer.finish()

    plain, spilled = io.BytesIO(), io.BytesIO()
    write(Writer(plain, chunk_size=200, compression=getattr(CompressionType, theirs)))
    write(McapStreamWriter(spilled, chunk_size=200, compression=ours, spill_dir=tmp_path))  # type: ignore[arg-type]
    assert spilled.getvalue() == plain.getvalue()
    reader = make_reader(io.BytesIO(spilled.getvalue()))
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count > 100
    assert sum(1 for _ in reader.iter_messages()) == 3000
    assert list(tmp_path.iterdir()) == [], "the spill file is anonymous"


def test_bag_stream_writer_round_trips_through_bytesio() -> None:
    """The bag's MCAP file written to memory reads back with its messages and provenance."""
    import io

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    stream = io.BytesIO()
    writer = BagStreamWriter(stream, config_text=CONFIG_TEXT, software_version="9.9.9")
    for k in range(5):
        writer.write_message(topics.CLOCK_TOPIC, _stamp(k), {"clock": {"sec": k, "nanosec": 7}})
    writer.close()
    reader = make_reader(io.BytesIO(stream.getvalue()), decoder_factories=[DecoderFactory()])
    clocks = [(m.log_time, d.clock.sec) for _, _, m, d in reader.iter_decoded_messages()]
    assert clocks == [(_stamp(k), k) for k in range(5)]
    metadata = {r.name: r.metadata for r in reader.iter_metadata()}
    assert metadata[RUN_METADATA_NAME]["software_version"] == "9.9.9"
    assert [a.name for a in reader.iter_attachments()] == [CONFIG_ATTACHMENT]
    assert writer.bag_info()["message_count"] == 5


def test_recorder_memory_does_not_grow_with_the_number_of_chunks(tmp_path: Path) -> None:
    """A long recording must not accumulate per-chunk state in memory (issue #5's soak goal).

    mcap's own writer keeps ~1.3 KiB of index objects per chunk; the bound here is 16 bytes per
    chunk, counted by tracemalloc (Python allocations only, so not subject to RSS noise).
    """
    import tracemalloc

    writer = BagWriter(tmp_path / "long", chunk_size_bytes=256, flush_interval_ns=None)
    payload = bytes(120)

    def write(count: int) -> None:
        for i in range(count):
            writer.write_serialized(topics.PLATFORM_JOINT_STATES, 1_000_000 * i + 1, payload)

    write(2_000)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        write(8_000)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    grown = sum(stat.size_diff for stat in after.compare_to(before, "filename"))
    writer.close()
    with open(writer.mcap_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    chunks = summary.statistics.chunk_count * 8 // 10  # those written while traced
    assert chunks > 2_000
    assert grown < 16 * chunks, f"{grown} B grown over {chunks} chunks"
    assert sum(1 for _ in read_bag(tmp_path / "long")) == 10_000
