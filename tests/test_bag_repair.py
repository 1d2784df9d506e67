"""`hybrid-tunnel bag check|recover`: damaged bags are reported and their readable part recovered.

Each damaged bag is a copy of a bag written by BagWriter (small chunks), truncated, with bytes
flipped inside a chunk, with a chunk's framing broken, or written by a process killed with
SIGKILL. Which messages each chunk held is worked out with the mcap library's own chunk reader
(``mcap.stream_reader.breakup_chunk``), independently of the module under test, and every recovered
bag is read back with both the mcap reader and rosbags.
"""

from __future__ import annotations

import io
import json
import shutil
import struct
import zlib
from pathlib import Path

import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, Message
from mcap.stream_reader import breakup_chunk
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from msgs_py import convert, topics
from msgs_py.bag import repair
from msgs_py.bag.layout import METADATA_FILE
from msgs_py.bag.reader import mcap_file, read_metadata, read_run_info
from msgs_py.bag.scan import MAGIC
from msgs_py.bag.writer import BagWriter
from ros_nodes.cli.main import main
from sim_core.errors import DataError
from tests.killed_writer import killed_bag

REPO = Path(__file__).resolve().parents[1]
N_STEPS = 1500
T0_NS = 1_000_000_000
CONFIG_TEXT = "run:\n  mode: feedback\n"
RawMessage = tuple[str, int, int, int, bytes]  # topic, log time, publish time, sequence, CDR


def _stamp(step: int) -> int:
    return T0_NS + step * 1_000_000


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("repair") / "run"
    with BagWriter(path, config_text=CONFIG_TEXT, chunk_size_bytes=4096) as writer:
        for step in range(N_STEPS):
            stamp = _stamp(step)
            writer.write_message(
                topics.BALANCE_WRENCH, stamp, convert.wrench_to_msg([step, 1, 2, 3, 4, 5], stamp)
            )
            writer.write_message(topics.CLOCK_TOPIC, stamp, convert.clock_to_msg(stamp))
            if step % 50 == 0:
                status = convert.diagnostic_status(
                    convert.DiagnosticLevel.OK, "platform", f"step {step}", {"step": step}
                )
                writer.write_message(
                    topics.DIAGNOSTICS, stamp, convert.diagnostic_array([status], stamp)
                )
    return path


def _raw(path: Path) -> list[RawMessage]:
    """Every message of a finished bag through the mcap reader's index, in file order."""
    with mcap_file(path).open("rb") as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None, f"{path}: no summary"
        return [
            (channel.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for _, channel, m in reader.iter_messages(log_time_order=False)
        ]


def _rosbags(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message through rosbags, each decoded once to prove the CDR is sound."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out = []
    with Reader(path) as reader:
        for connection, stamp_ns, data in reader.messages():
            store.deserialize_cdr(data, connection.msgtype)
            out.append((connection.topic, stamp_ns, bytes(data)))
        assert reader.message_count == len(out)
    return out


def _chunks(path: Path) -> list[ChunkIndex]:
    with mcap_file(path).open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


def _chunk_messages(path: Path, index: ChunkIndex) -> list[Message]:
    """The messages inside one chunk, by the mcap library's own chunk reader."""
    data = mcap_file(path).read_bytes()
    body = data[index.chunk_start_offset + 9 : index.chunk_start_offset + index.chunk_length]
    chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
    return [r for r in breakup_chunk(chunk) if isinstance(r, Message)]


def _keys(path: Path, indexes: list[ChunkIndex]) -> set[tuple[str, int, int]]:
    """(topic, log time, sequence) of every message in the given chunks of a finished bag."""
    with mcap_file(path).open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    topic_of = {c.id: c.topic for c in summary.channels.values()}
    return {
        (topic_of[m.channel_id], m.log_time, m.sequence)
        for index in indexes
        for m in _chunk_messages(path, index)
    }


def _without(messages: list[RawMessage], keys: set[tuple[str, int, int]]) -> list[RawMessage]:
    return [m for m in messages if (m[0], m[1], m[3]) not in keys]


def _damaged_copy(source: Path, tmp_path: Path, name: str) -> tuple[Path, Path]:
    target = tmp_path / name
    shutil.copytree(source, target)
    return target, target / "run_0.mcap"


def _assert_recovered(
    damaged: Path, tmp_path: Path, expected: list[RawMessage]
) -> repair.BagReport:
    out = tmp_path / "fixed"
    report, copy = repair.recover_bag(damaged, out)
    assert copy.status == repair.INTACT, copy.format()
    assert _raw(out) == expected, "the copy holds exactly the readable messages, in order"
    assert _rosbags(out) == [(t, stamp, data) for t, stamp, _, _, data in expected]
    info = read_metadata(out)
    assert info["message_count"] == len(expected)
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    for topic in {m[0] for m in expected}:
        assert counts[topic] == sum(1 for m in expected if m[0] == topic), topic
    if expected:
        first, last = min(m[1] for m in expected), max(m[1] for m in expected)
        assert info["starting_time"]["nanoseconds_since_epoch"] == first
        assert info["duration"]["nanoseconds"] == last - first
    assert info["relative_file_paths"] == ["fixed_0.mcap"]
    run_info, config = read_run_info(out)
    assert config == CONFIG_TEXT and "software_version" in run_info
    return report


# --- intact -------------------------------------------------------------------------------------


def test_intact_bag(source: Path, tmp_path: Path) -> None:
    report = repair.check_bag(source)
    assert report.status == repair.INTACT and report.exit_code == 0, report.format()
    assert report.finished and report.summary_ok
    assert report.n_chunks == report.n_chunks_intact == len(_chunks(source)) > 10
    assert report.first_corrupt_offset is None and report.truncated_at is None
    assert {name: t.readable for name, t in report.topics.items()} == {
        topics.BALANCE_WRENCH: N_STEPS,
        topics.CLOCK_TOPIC: N_STEPS,
        topics.DIAGNOSTICS: N_STEPS // 50,
    }
    _assert_recovered(source, tmp_path, _raw(source))
    assert read_metadata(tmp_path / "fixed")["custom_data"]["recovered_from"] == str(source)


def test_bare_mcap_file_is_checked_without_metadata(source: Path) -> None:
    report = repair.check_bag(mcap_file(source))
    assert report.status == repair.INTACT and not report.metadata_problems


# --- damaged ------------------------------------------------------------------------------------


def test_truncated_bag(source: Path, tmp_path: Path) -> None:
    chunks = _chunks(source)
    damaged, file = _damaged_copy(source, tmp_path, "cut")
    cut_chunk = chunks[5]
    data = file.read_bytes()
    file.write_bytes(data[: cut_chunk.chunk_start_offset + cut_chunk.chunk_length // 2])
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED and report.exit_code == 1
    assert not report.finished
    assert report.truncated_at == report.first_corrupt_offset == cut_chunk.chunk_start_offset
    assert report.n_chunks_intact == 5
    expected = _without(_raw(source), _keys(source, chunks[5:]))
    assert report.messages_readable == len(expected)
    assert any("says" in text for text in report.metadata_problems), "metadata.yaml mismatch"
    text = report.format()
    assert "truncated" in text and "no footer" in text
    _assert_recovered(damaged, tmp_path, expected)


def test_corrupt_chunk_is_skipped_and_reported(source: Path, tmp_path: Path) -> None:
    chunks = _chunks(source)
    target = chunks[3]
    lost = _chunk_messages(source, target)
    damaged, file = _damaged_copy(source, tmp_path, "flip")
    data = bytearray(file.read_bytes())
    middle = target.chunk_start_offset + target.chunk_length // 2
    data[middle : middle + 4] = bytes(b ^ 0xFF for b in data[middle : middle + 4])
    file.write_bytes(data)
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED, report.format()
    assert report.finished and report.summary_ok
    assert report.n_chunks == len(chunks) and report.n_chunks_intact == len(chunks) - 1
    assert report.first_corrupt_offset == target.chunk_start_offset
    (problem,) = report.corrupt
    assert "CRC mismatch" in problem.reason or "decompress" in problem.reason
    lost_by_topic: dict[str, int] = {}
    channels = {c.id: c.topic for c in report.channels_by_id.values()}
    for message in lost:
        topic = channels[message.channel_id]
        lost_by_topic[topic] = lost_by_topic.get(topic, 0) + 1
    assert {t: r.lost for t, r in report.topics.items() if r.lost} == lost_by_topic
    expected = _without(_raw(source), _keys(source, [target]))
    assert report.messages_readable == len(expected) == N_STEPS * 2 + N_STEPS // 50 - len(lost)
    _assert_recovered(damaged, tmp_path, expected)


def test_corrupt_first_chunk_takes_channels_from_the_summary(source: Path, tmp_path: Path) -> None:
    """The first chunk holds the schema and channel records: the summary repeats them."""
    first = _chunks(source)[0]
    damaged, file = _damaged_copy(source, tmp_path, "first")
    data = bytearray(file.read_bytes())
    data[first.chunk_start_offset + first.chunk_length - 10] ^= 0x5A
    file.write_bytes(data)
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED
    assert any("from the summary" in text for text in report.reconstructed_channels)
    original = _raw(source)
    expected = _without(original, _keys(source, [first]))
    assert len(expected) == len(original) - len(_chunk_messages(source, first))
    _assert_recovered(damaged, tmp_path, expected)


def test_broken_framing_resynchronises_on_the_next_chunk(source: Path, tmp_path: Path) -> None:
    chunks = _chunks(source)
    target = chunks[4]
    damaged, file = _damaged_copy(source, tmp_path, "frame")
    data = bytearray(file.read_bytes())
    data[target.chunk_start_offset] = 0x00  # the chunk's opcode: the record framing is lost
    file.write_bytes(data)
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED
    (problem,) = report.corrupt
    assert problem.offset == target.chunk_start_offset and "framing" in problem.reason
    expected = _without(_raw(source), _keys(source, [target]))
    assert report.n_chunks_intact == len(chunks) - 1
    _assert_recovered(damaged, tmp_path, expected)


def test_missing_metadata_yaml_is_regenerated(source: Path, tmp_path: Path) -> None:
    damaged, _ = _damaged_copy(source, tmp_path, "nometa")
    (damaged / METADATA_FILE).unlink()
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED and report.metadata_problems == ["missing"]
    _assert_recovered(damaged, tmp_path, _raw(source))


# --- unreadable ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"", "is an empty file"),
        (b"time_s,heave_m\n0,0\n", r"not an MCAP file \(bad magic\)"),
        (b"\x89MCAP0\r\n\x05" + b"\x00" * 30, "header record is missing or broken"),
    ],
)
def test_unreadable_files(tmp_path: Path, content: bytes, expected: str) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(DataError, match=expected):
        repair.check_bag(path)
    with pytest.raises(DataError, match=expected):
        repair.recover_bag(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_missing_bag(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no bag at"):
        repair.check_bag(tmp_path / "nothing")


# --- a writer killed with SIGKILL ---------------------------------------------------------------


def _killed_bag(path: Path, n_durable: int) -> int:
    return killed_bag(path, n_durable, config_text=CONFIG_TEXT, with_clock=True)


def _first_chunk_offset(data: bytes) -> int:
    """Offset of the first chunk record (MCAP framing: magic, then opcode u8, length u64, body)."""
    position = 8
    while data[position] != 0x06:
        (length,) = struct.unpack_from("<Q", data, position + 1)
        position += 9 + length
    return position


def test_bag_of_a_killed_writer(tmp_path: Path) -> None:
    path = tmp_path / "killed"
    durable = _killed_bag(path, 1500)
    report = repair.check_bag(path)
    assert report.status == repair.DAMAGED and not report.finished
    assert report.messages_readable >= durable
    assert any(
        f"messages, {report.messages_readable} are readable" in text
        for text in report.metadata_problems
    ), report.metadata_problems
    out = tmp_path / "fixed"
    repair.recover_bag(path, out)
    recovered = _rosbags(out)
    assert len(recovered) == report.messages_readable
    store = get_typestore(Stores.ROS2_JAZZY)
    wrenches = [
        store.deserialize_cdr(data, "geometry_msgs/msg/WrenchStamped")
        for topic, _, data in recovered
        if topic == topics.BALANCE_WRENCH
    ]
    assert [w.wrench.force.x for w in wrenches] == list(range(len(wrenches)))
    assert len(_raw(out)) == len(recovered)

    # the same killed bag with its first chunk (schema and channel records) destroyed: there is no
    # summary, so the channels come from metadata.yaml, in the order BagWriter registered them
    data = bytearray(mcap_file(path).read_bytes())
    first_offset = _first_chunk_offset(bytes(data))
    data[first_offset + 60] ^= 0xFF
    broken = tmp_path / "broken"
    shutil.copytree(path, broken)
    mcap_file(broken).write_bytes(data)
    report = repair.check_bag(broken)
    assert report.status == repair.DAMAGED
    assert report.first_corrupt_offset == first_offset
    assert any("from metadata.yaml" in text for text in report.reconstructed_channels)
    out2 = tmp_path / "fixed2"
    repair.recover_bag(broken, out2)
    again = _rosbags(out2)
    assert 0 < len(again) < len(recovered)
    assert again == recovered[len(recovered) - len(again) :], "all but the first chunk"


# --- command line -------------------------------------------------------------------------------


def test_command_line(source: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bag", "check", str(source)]) == 0
    assert "INTACT" in capsys.readouterr().out
    damaged, file = _damaged_copy(source, tmp_path, "cli")
    file.write_bytes(file.read_bytes()[:-1000])
    assert main(["bag", "check", "--json", str(damaged)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["status"] == "damaged" and report["exit_code"] == 1 and not report["finished"]
    assert main(["bag", "check", str(damaged)]) == 1
    assert f"repair: hybrid-tunnel bag recover {damaged}" in capsys.readouterr().out
    assert main(["bag", "recover", str(damaged)]) == 1
    printed = capsys.readouterr().out
    # issue 20: recover reprinted the check, ending in the advice to run recover on the same bag
    assert "recovered" in printed and "repair: hybrid-tunnel bag recover" not in printed, printed
    out = tmp_path / "cli_recovered"
    assert yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert main(["bag", "check", str(out)]) == 0
    capsys.readouterr()
    assert main(["bag", "recover", str(damaged)]) == 3, "the target exists"
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "exists already" in error
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello\n")
    assert main(["bag", "check", str(not_mcap)]) == 3
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "not an MCAP file" in error


# --- corruptions only a CRC detects -------------------------------------------------------------


@pytest.fixture(scope="module")
def uncompressed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bag whose chunks are stored uncompressed: a changed byte decompresses as well as ever."""
    path = tmp_path_factory.mktemp("crc") / "run"
    with BagWriter(
        path, config_text=CONFIG_TEXT, chunk_size_bytes=4096, compression="none"
    ) as writer:
        for step in range(300):
            stamp = _stamp(step)
            writer.write_message(
                topics.BALANCE_WRENCH, stamp, convert.wrench_to_msg([step, 1, 2, 3, 4, 5], stamp)
            )
    return path


def _message_data_offsets(data: bytes, index: ChunkIndex) -> list[int]:
    """File offsets of the last CDR byte of each message inside an uncompressed chunk, found by
    walking the MCAP chunk layout (spec: start, end, size u64; crc u32; compression string;
    records length u64; records ``opcode u8, length u64, body``)."""
    position = index.chunk_start_offset + 9 + 8 + 8 + 8 + 4
    (compression_length,) = struct.unpack_from("<I", data, position)
    assert compression_length == 0, "the chunk is compressed"
    position += 4 + 8
    end = index.chunk_start_offset + index.chunk_length
    offsets = []
    while position < end:
        opcode, length = struct.unpack_from("<BQ", data, position)
        if opcode == 0x05:  # Message: channel u16, sequence u32, log, publish u64, then data
            offsets.append(position + 9 + length - 1)
        position += 9 + length
    return offsets


def test_a_changed_byte_in_an_uncompressed_chunk_is_caught_by_its_crc(
    uncompressed: Path, tmp_path: Path
) -> None:
    # The chunk decompresses (it is stored as it is) and its records are well framed: only the
    # CRC of the uncompressed data tells that a payload byte changed.
    chunks = _chunks(uncompressed)
    damaged, _ = _damaged_copy(uncompressed, tmp_path, "payload")
    file = damaged / "run_0.mcap"
    data = bytearray(file.read_bytes())
    target = chunks[2]
    offset = _message_data_offsets(bytes(data), target)[5]
    data[offset] ^= 0x01
    file.write_bytes(data)
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED, report.format()
    (problem,) = report.corrupt
    assert problem.offset == target.chunk_start_offset and "CRC mismatch" in problem.reason


def test_a_changed_byte_in_the_summary_is_caught_by_the_summary_crc(
    uncompressed: Path, tmp_path: Path
) -> None:
    # One letter of a schema's definition text inside the summary section: every record still
    # parses; only the footer's summary CRC tells.
    damaged, _ = _damaged_copy(uncompressed, tmp_path, "summary")
    file = damaged / "run_0.mcap"
    data = bytearray(file.read_bytes())
    footer_body = len(data) - len(MAGIC) - 20
    summary_start, _, _ = struct.unpack_from("<QQI", data, footer_body)
    where = data.index(b"float64", summary_start)
    data[where] = ord("g")
    file.write_bytes(data)
    report = repair.check_bag(damaged)
    assert report.finished and not report.summary_ok, report.format()
    assert report.status == repair.DAMAGED and not report.corrupt, report.format()


def test_a_footer_whose_summary_start_is_not_the_summary_is_caught(
    uncompressed: Path, tmp_path: Path
) -> None:
    # The MCAP spec: the footer's summary_start is the offset of the summary section's first
    # record, the one right after DataEnd, and the summary CRC covers from there through the
    # footer's summary_offset_start field. A footer that points one record later, with its CRC
    # recomputed over that shorter range, is self-consistent but hides the first summary record
    # from an indexed reader: the summary is reported damaged, not intact.
    damaged, _ = _damaged_copy(uncompressed, tmp_path, "summary-start")
    file = damaged / "run_0.mcap"
    data = bytearray(file.read_bytes())
    footer = len(data) - len(MAGIC) - 29  # opcode, length, three fields
    assert data[footer] == 0x02  # the Footer opcode
    (summary_start,) = struct.unpack_from("<Q", data, footer + 9)
    assert data[summary_start - 13] == 0x0F  # DataEnd (length 4) just before the summary
    (first_length,) = struct.unpack_from("<Q", data, summary_start + 1)
    moved = summary_start + 9 + first_length  # the second summary record
    struct.pack_into("<Q", data, footer + 9, moved)
    crc = zlib.crc32(bytes(data[moved : footer + 9 + 16]))
    struct.pack_into("<I", data, footer + 9 + 16, crc)
    file.write_bytes(data)
    report = repair.check_bag(damaged)
    assert report.finished and not report.summary_ok, report.format()
    assert report.status == repair.DAMAGED, report.format()
    assert "summary is damaged" in report.format(), report.format()


def test_an_unknown_record_with_nothing_after_it_is_reported_where_it_is(
    source: Path, tmp_path: Path
) -> None:
    # The file cut after five chunks and an unknown record (opcode 0xee, well framed) written
    # there: nothing readable follows it, and the report says so at its offset.
    chunks = _chunks(source)
    damaged, file = _damaged_copy(source, tmp_path, "unknown")
    at = chunks[5].chunk_start_offset
    data = file.read_bytes()[:at]
    file.write_bytes(data + bytes([0xEE]) + struct.pack("<Q", 16) + bytes(16))
    report = repair.check_bag(damaged)
    assert report.status == repair.DAMAGED and not report.finished, report.format()
    (problem,) = report.corrupt
    assert problem.offset == at == report.first_corrupt_offset, report.format()
    assert problem.reason == "unknown record opcode 0xee; nothing readable after it"
    assert report.n_chunks_intact == 5
    assert f"first corrupt offset: {at}" in report.format()
