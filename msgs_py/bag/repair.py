"""Check a bag's MCAP file record by record, and recover what is readable into a repaired copy.

:func:`check_bag` walks the file's records (MCAP: magic, then ``opcode u8, length u64, body``
records) without trusting the summary, and reports: whether it is MCAP at all, whether it is
finished (footer and closing magic; summary CRC valid and consistent), how many chunks there are
and how many are intact (decompressible, the stored CRC of the uncompressed data matches, the
records inside well formed), the first corrupt offset, the readable messages per topic, the
messages known lost (from the message index records after a corrupt chunk), where a truncated file
stops, and whether ``metadata.yaml`` matches the contents. A chunk that fails is skipped and the
walk continues after it; when a record's framing itself is broken (an unknown opcode, or a length
running past the end of a file that goes on), the walk resynchronises on the next intact chunk.

:func:`recover_bag` streams the readable schemas, channels, messages, attachments and metadata
into a new rosbag2 bag directory (``<name>/<name>_0.mcap`` and ``metadata.yaml``), with a new
summary, chunk and message indexes and statistics, a regenerated ``rosbag2`` metadata record and
``metadata.yaml`` (counts, start, duration). Channel or schema definitions that were in a lost
chunk are taken from the file's summary if it is intact, else, for a bag written by
:class:`msgs_py.bag.writer.BagWriter` (channel ids in ``metadata.yaml`` topic order), from
``metadata.yaml`` and :mod:`msgs_py.schemas`. Messages keep their channel, log and publish times,
sequence numbers and CDR bytes.

Status and exit codes (``hybrid-tunnel bag check|recover``): :data:`INTACT` 0, :data:`DAMAGED` 1
(damaged, the readable part can be recovered; or it was recovered), :data:`UNREADABLE` 3 (no bag,
not MCAP, a broken header, or damaged with no readable message), raised as
:class:`~sim_core.errors.DataError`.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import yaml
from mcap.exceptions import EndOfFile
from mcap.records import (
    Attachment,
    Channel,
    ChunkIndex,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from msgs_py import schemas
from msgs_py.bag import layout, reader
from msgs_py.bag.scan import MAGIC, Item, walk
from sim_core.errors import DataError

INTACT: Final = "intact"
DAMAGED: Final = "damaged"
UNREADABLE: Final = "unreadable"
EXIT_CODES: Final = {INTACT: 0, DAMAGED: 1, UNREADABLE: 3}


@dataclass
class ChunkProblem:
    """A chunk (or a stretch of bytes) that could not be read, and what it held."""

    offset: int
    reason: str
    lost_by_channel: dict[int, int] = field(default_factory=dict)
    """Messages lost per channel id, from the message index records after the chunk."""


@dataclass
class TopicReport:
    topic: str
    type_name: str
    readable: int = 0
    lost: int = 0
    expected: int | None = None
    """Count in metadata.yaml, if it lists the topic."""


@dataclass
class BagReport:
    """What :func:`check_bag` found; :attr:`status` is INTACT, DAMAGED or UNREADABLE."""

    path: Path
    mcap_path: Path
    size_bytes: int
    profile: str = ""
    library: str = ""
    finished: bool = False
    summary_ok: bool = False
    n_chunks: int = 0
    n_chunks_intact: int = 0
    corrupt: list[ChunkProblem] = field(default_factory=list)
    truncated_at: int | None = None
    """Offset of the incomplete record at the end of the file, if any."""
    topics: dict[str, TopicReport] = field(default_factory=dict)
    messages_readable: int = 0
    messages_undefined: int = 0
    """Messages read on channels with no definition anywhere (cannot be recovered)."""
    start_ns: int | None = None
    end_ns: int | None = None
    problems: list[str] = field(default_factory=list)
    metadata_problems: list[str] = field(default_factory=list)
    reconstructed_channels: list[str] = field(default_factory=list)
    schemas_by_id: dict[int, Schema] = field(default_factory=dict, repr=False)
    channels_by_id: dict[int, Channel] = field(default_factory=dict, repr=False)
    run_metadata: dict[str, str] = field(default_factory=dict)

    @property
    def first_corrupt_offset(self) -> int | None:
        offsets = [problem.offset for problem in self.corrupt]
        if self.truncated_at is not None:
            offsets.append(self.truncated_at)
        return min(offsets) if offsets else None

    @property
    def status(self) -> str:
        damaged = bool(self.problems or self.metadata_problems or self.corrupt)
        damaged = damaged or self.truncated_at is not None or not self.finished
        if not damaged:
            return INTACT
        return DAMAGED if self.messages_readable > self.messages_undefined else UNREADABLE

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]

    def as_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "mcap": str(self.mcap_path),
            "size_bytes": self.size_bytes,
            "status": self.status,
            "exit_code": self.exit_code,
            "profile": self.profile,
            "library": self.library,
            "finished": self.finished,
            "summary_ok": self.summary_ok,
            "chunks": self.n_chunks,
            "chunks_intact": self.n_chunks_intact,
            "first_corrupt_offset": self.first_corrupt_offset,
            "truncated_at": self.truncated_at,
            "corrupt": [
                {"offset": p.offset, "reason": p.reason, "lost": self._lost_by_topic(p)}
                for p in self.corrupt
            ],
            "messages_readable": self.messages_readable,
            "topics": {
                name: {
                    "type": t.type_name,
                    "readable": t.readable,
                    "lost": t.lost,
                    "metadata_yaml": t.expected,
                }
                for name, t in self.topics.items()
            },
            "problems": self.problems,
            "metadata_yaml_problems": self.metadata_problems,
            "reconstructed_channels": self.reconstructed_channels,
        }

    def _lost_by_topic(self, problem: ChunkProblem) -> dict[str, int]:
        return {self._topic_name(cid): n for cid, n in problem.lost_by_channel.items()}

    def _topic_name(self, channel_id: int) -> str:
        channel = self.channels_by_id.get(channel_id)
        return channel.topic if channel is not None else f"<channel {channel_id}>"

    def damage(self) -> str:
        """What is damaged, on one line ("" for an intact bag)."""
        if self.status == INTACT:
            return ""
        parts = []
        if self.corrupt:
            parts.append(
                f"{len(self.corrupt)} of {self.n_chunks} chunks corrupt "
                f"(first at byte {self.corrupt[0].offset})"
            )
        if self.truncated_at is not None:
            parts.append(f"truncated at byte {self.truncated_at} of {self.size_bytes}")
        elif not self.finished:
            parts.append("not finished (no footer)")
        parts.extend(self.problems[:1])
        parts.extend(f"metadata.yaml: {text}" for text in self.metadata_problems[:1])
        lost = sum(topic.lost for topic in self.topics.values())
        expected = sum(t.expected for t in self.topics.values() if t.expected is not None)
        lost = max(lost, expected - self.messages_readable)
        known = f", at least {lost} lost" if lost > 0 else ""
        return f"{'; '.join(parts)}; {self.messages_readable} messages readable{known}"

    def format(self, *, repair_hint: bool = True) -> str:
        """A readable multi-line report; ``repair_hint``: end a damaged bag's report with the
        command that repairs it (not when that command is what printed it)."""
        verdict = {
            INTACT: "INTACT",
            DAMAGED: "DAMAGED, the readable part can be recovered",
            UNREADABLE: "UNREADABLE",
        }[self.status]
        lines = [
            f"bag {self.path} ({self.mcap_path.name}, {self.size_bytes} bytes): {verdict}",
            f"  MCAP: profile {self.profile!r}, library {self.library!r}",
            "  finished: "
            + (
                "yes, summary intact"
                if self.finished and self.summary_ok
                else "yes, but the summary is damaged"
                if self.finished
                else "no (no footer: the writer did not close the file)"
            ),
            f"  chunks: {self.n_chunks_intact} intact of {self.n_chunks}",
        ]
        if self.first_corrupt_offset is not None:
            lines.append(f"  first corrupt offset: {self.first_corrupt_offset}")
        for problem in self.corrupt:
            lost = self._lost_by_topic(problem)
            lost_text = ", ".join(f"{t} {n}" for t, n in lost.items()) or "unknown"
            lines.append(f"    at {problem.offset}: {problem.reason}; messages lost: {lost_text}")
        if self.truncated_at is not None:
            lines.append(
                f"  truncated: the last {self.size_bytes - self.truncated_at} bytes (from offset "
                f"{self.truncated_at}) are an incomplete record"
            )
        lines.append(f"  messages readable: {self.messages_readable}")
        for name, topic in self.topics.items():
            extra = f", {topic.lost} lost" if topic.lost else ""
            if topic.expected is not None and topic.expected != topic.readable:
                extra += f", metadata.yaml says {topic.expected}"
            lines.append(f"    {name:<28} {topic.type_name:<40} {topic.readable}{extra}")
        lines.extend(f"  problem: {text}" for text in self.problems)
        lines.extend(f"  metadata.yaml: {text}" for text in self.metadata_problems)
        lines.extend(f"  reconstructed: {text}" for text in self.reconstructed_channels)
        if self.status == DAMAGED and repair_hint:
            lines.append(f"  repair: hybrid-tunnel bag recover {self.path}")
        return "\n".join(lines)


# --- check ----------------------------------------------------------------------------------------


def _mcap_of(path: Path) -> Path:
    """The bag's MCAP file: per metadata.yaml, or, where that is unreadable (it is reported as a
    metadata problem), the directory's only ``*.mcap``."""
    try:
        return reader.mcap_file(path)
    except DataError as error:
        found = sorted(path.glob("*.mcap")) if path.is_dir() else []
        if (path / layout.METADATA_FILE).is_file() and len(found) == 1:
            return found[0]
        raise DataError(f"bag {path}: {error}") from None


def _open(path: Path) -> tuple[Path, bytes]:
    file = _mcap_of(path)
    try:
        with file.open("rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            head = stream.read(len(MAGIC))
            if len(head) < len(MAGIC) or head != MAGIC:
                what = "an empty file" if size == 0 else "not an MCAP file (bad magic)"
                raise DataError(f"bag {path}: {file} is {what}; nothing can be recovered")
            stream.seek(0)
            return file, stream.read()
    except OSError as error:
        raise DataError(f"bag {path}: cannot read {file}: {error}") from error


def check_bag(path: str | os.PathLike[str]) -> BagReport:
    """Walk a bag (directory or ``.mcap``) and report what is intact; see the module docstring.

    Raises
    ------
    DataError
        if there is no bag, the file is not MCAP or its header record is broken (UNREADABLE).
    """
    path = Path(path)
    file, data = _open(path)
    return _check(path, file, memoryview(data))


@dataclass
class _Scan:
    """What a walk over the file collects besides the report itself."""

    summary_channels: dict[int, Channel] = field(default_factory=dict)
    summary_schemas: dict[int, Schema] = field(default_factory=dict)
    statistics: Statistics | None = None
    n_chunk_indexes: int = 0
    readable_by_channel: dict[int, int] = field(default_factory=dict)
    last_chunk_problem: ChunkProblem | None = None


def _check(path: Path, file: Path, view: memoryview) -> BagReport:
    report = BagReport(path=path, mcap_path=file, size_bytes=len(view))
    scan = _walk(path, file, view, report)
    if report.profile != layout.PROFILE:
        report.problems.append(f"profile {report.profile!r}, expected {layout.PROFILE!r}")
    if report.finished and not report.summary_ok:
        report.problems.append("the summary section fails its CRC; it is not trusted")
    if report.finished and report.summary_ok:
        _use_summary(report, scan)
    metadata = _read_metadata_yaml(path, report)
    _reconstruct_from_metadata(report, metadata, scan.readable_by_channel)
    _count_by_topic(report, scan.readable_by_channel)
    if metadata is not None:
        _compare_metadata(report, metadata)
    return report


def _walk(path: Path, file: Path, view: memoryview, report: BagReport) -> _Scan:
    """Walk every item of the file into ``report`` (header first, or nothing is recoverable)."""
    scan = _Scan()
    seen_header = False
    try:
        for item in walk(view):
            if not seen_header:
                if not (item.kind == "record" and isinstance(item.record, Header)):
                    raise DataError(
                        f"bag {path}: {file}: the MCAP header record is missing or broken "
                        f"({item.reason or item.kind} at offset {item.offset}); nothing can be "
                        "recovered"
                    )
                seen_header = True
                report.profile, report.library = item.record.profile, item.record.library
            elif item.kind == "chunk":
                report.n_chunks += 1
                report.n_chunks_intact += 1
                scan.last_chunk_problem = None
            elif item.kind == "corrupt":
                problem = ChunkProblem(item.offset, item.reason)
                report.corrupt.append(problem)
                if item.reason.startswith("chunk") or "framing" in item.reason:
                    report.n_chunks += 1
                scan.last_chunk_problem = problem
            elif item.kind == "truncated":
                report.truncated_at = item.offset
            elif item.kind == "footer":
                report.finished = True
                report.summary_ok = item.reason == "ok"
            else:
                _take_record(item, report, scan)
    except EndOfFile:  # pragma: no cover - the walk bounds every read
        report.truncated_at = report.truncated_at or len(view)
    if not seen_header:
        raise DataError(f"bag {path}: {file}: no MCAP header record; nothing can be recovered")
    return scan


def _take_record(item: Item, report: BagReport, scan: _Scan) -> None:
    """One intact record: count messages, charge lost ones to the channel, keep definitions."""
    record = item.record
    if isinstance(record, Message):
        by_channel = scan.readable_by_channel
        by_channel[record.channel_id] = by_channel.get(record.channel_id, 0) + 1
        report.messages_readable += 1
        if report.start_ns is None or record.log_time < report.start_ns:
            report.start_ns = record.log_time
        if report.end_ns is None or record.log_time > report.end_ns:
            report.end_ns = record.log_time
    elif isinstance(record, MessageIndex):
        if scan.last_chunk_problem is not None and record.records:
            lost = scan.last_chunk_problem.lost_by_channel
            lost[record.channel_id] = lost.get(record.channel_id, 0) + len(record.records)
    elif isinstance(record, Schema):
        target = scan.summary_schemas if item.in_summary else report.schemas_by_id
        target.setdefault(record.id, record)
    elif isinstance(record, Channel):
        channels = scan.summary_channels if item.in_summary else report.channels_by_id
        channels.setdefault(record.id, record)
    elif isinstance(record, Statistics):
        scan.statistics = record
    elif isinstance(record, ChunkIndex) and item.in_summary:
        scan.n_chunk_indexes += 1
    elif isinstance(record, Metadata) and record.name == layout.RUN_METADATA_NAME:
        report.run_metadata = dict(record.metadata)


def _use_summary(report: BagReport, scan: _Scan) -> None:
    """A trusted summary: definitions missing from the data section, and its counts checked."""
    for key, schema in scan.summary_schemas.items():
        report.schemas_by_id.setdefault(key, schema)
    for key, channel in scan.summary_channels.items():
        if key not in report.channels_by_id:
            report.channels_by_id[key] = channel
            report.reconstructed_channels.append(
                f"channel {key} {channel.topic}: definition from the summary"
            )
    statistics = scan.statistics
    if statistics is not None and statistics.message_count != report.messages_readable:
        report.problems.append(
            f"the summary counts {statistics.message_count} messages, "
            f"{report.messages_readable} are readable"
        )
    if scan.n_chunk_indexes != report.n_chunks:
        report.problems.append(
            f"the summary indexes {scan.n_chunk_indexes} chunks, the file has {report.n_chunks}"
        )


def _count_by_topic(report: BagReport, readable_by_channel: dict[int, int]) -> None:
    """Readable and lost messages per topic; messages of undefined channels as a problem."""
    for channel_id, count in sorted(readable_by_channel.items()):
        defined = report.channels_by_id.get(channel_id)
        if defined is None:
            report.messages_undefined += count
            report.problems.append(
                f"{count} messages on channel {channel_id}, whose definition is lost"
            )
            continue
        _topic_report(report, defined).readable += count
    for problem in report.corrupt:
        for channel_id, count in problem.lost_by_channel.items():
            lost_channel = report.channels_by_id.get(channel_id)
            if lost_channel is not None:
                _topic_report(report, lost_channel).lost += count


def _topic_report(report: BagReport, channel: Channel) -> TopicReport:
    entry = report.topics.get(channel.topic)
    if entry is None:
        schema = report.schemas_by_id.get(channel.schema_id)
        entry = TopicReport(channel.topic, schema.name if schema is not None else "?")
        report.topics[channel.topic] = entry
    return entry


def _read_metadata_yaml(path: Path, report: BagReport) -> dict[str, Any] | None:
    if not path.is_dir():
        return None
    if not (path / layout.METADATA_FILE).is_file():
        report.metadata_problems.append("missing")
        return None
    try:
        return reader.read_metadata(path)
    except DataError as error:
        report.metadata_problems.append(str(error))
        return None


def _reconstruct_from_metadata(
    report: BagReport, metadata: dict[str, Any] | None, readable: dict[int, int]
) -> None:
    """Channels lost with their chunk, for a BagWriter bag: ids follow metadata.yaml's topics."""
    missing = [cid for cid in readable if cid not in report.channels_by_id]
    if not missing or metadata is None or not report.library.startswith("hybrid-tunnel/"):
        return
    listed = metadata.get("topics_with_message_count") or []
    schema_ids: dict[str, int] = {}
    for index, entry in enumerate(listed, start=1):
        try:
            topic = entry["topic_metadata"]
            name, type_name = str(topic["name"]), str(topic["type"])
        except (KeyError, TypeError):
            continue
        schema_ids.setdefault(type_name, len(schema_ids) + 1)
        if index not in missing:
            continue
        schema_id = schema_ids[type_name]
        if schema_id not in report.schemas_by_id:
            try:
                text = schemas.schema_text(type_name)
            except (KeyError, ValueError, DataError):
                continue
            report.schemas_by_id[schema_id] = Schema(
                id=schema_id, data=text.encode(), encoding=schemas.SCHEMA_ENCODING, name=type_name
            )
        qos_yaml = yaml.safe_dump(
            topic.get("offered_qos_profiles") or [], default_flow_style=False, sort_keys=False
        ).strip()
        report.channels_by_id[index] = Channel(
            id=index,
            topic=name,
            message_encoding=str(topic.get("serialization_format", schemas.MESSAGE_ENCODING)),
            schema_id=schema_id,
            metadata={
                "offered_qos_profiles": qos_yaml,
                "topic_type_hash": str(topic.get("type_description_hash", "")),
            },
        )
        report.reconstructed_channels.append(
            f"channel {index} {name}: definition from metadata.yaml (its chunk is lost)"
        )


def _compare_metadata(report: BagReport, metadata: dict[str, Any]) -> None:
    problems = report.metadata_problems
    total = metadata.get("message_count")
    if total != report.messages_readable:
        problems.append(f"says {total} messages, {report.messages_readable} are readable")
    listed: dict[str, int] = {}
    for entry in metadata.get("topics_with_message_count") or []:
        try:
            listed[str(entry["topic_metadata"]["name"])] = int(entry["message_count"])
        except (KeyError, TypeError, ValueError):
            problems.append(f"malformed topic entry {entry!r}")
    for name, count in listed.items():
        if name in report.topics:
            report.topics[name].expected = count
        elif count:
            problems.append(f"lists {name} with {count} messages, none is readable")
    for name in report.topics:
        if name not in listed:
            problems.append(f"does not list topic {name}")
    if report.start_ns is not None:
        start = (metadata.get("starting_time") or {}).get("nanoseconds_since_epoch")
        duration = (metadata.get("duration") or {}).get("nanoseconds")
        if start != report.start_ns or duration != (report.end_ns or 0) - report.start_ns:
            problems.append(
                f"start {start} ns and duration {duration} ns, the messages span "
                f"{report.start_ns} ns + {(report.end_ns or 0) - report.start_ns} ns"
            )
    files = metadata.get("relative_file_paths") or []
    if [Path(str(name)).name for name in files] != [report.mcap_path.name]:
        problems.append(f"relative_file_paths {files}, the file is {report.mcap_path.name}")


# --- recover --------------------------------------------------------------------------------------


def default_output(path: str | os.PathLike[str]) -> Path:
    """``<bag>_recovered`` beside the bag (for a bare ``x.mcap``: ``x_recovered``)."""
    path = Path(path)
    name = path.stem if path.is_file() else path.name
    return path.with_name(f"{name}_recovered")


def recover_bag(
    path: str | os.PathLike[str], output: str | os.PathLike[str] | None = None
) -> tuple[BagReport, BagReport]:
    """Write the readable part of a bag into a new bag directory ``output``.

    Returns the report of the source and the report of the copy (which is intact).

    Raises
    ------
    DataError
        if the source is UNREADABLE, or ``output`` exists.
    """
    path = Path(path)
    target = Path(output) if output is not None else default_output(path)
    if target.exists():
        raise DataError(f"recovery target {target} exists already; not overwriting")
    report = check_bag(path)
    if report.status == UNREADABLE:
        raise DataError(f"bag {path}: no readable message; nothing to recover")
    _, data = _open(path)
    partial = target.with_name(f".{target.name}.partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    try:
        _write_copy(report, memoryview(data), partial / f"{target.name}_0.mcap")
        os.replace(partial, target)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    copy = check_bag(target)
    broken = copy.corrupt or copy.truncated_at is not None or not copy.summary_ok
    if broken or copy.metadata_problems:  # pragma: no cover - a bug in this module
        raise RuntimeError(f"recovered bag {target} is not intact:\n{copy.format()}")
    return report, copy


def _write_copy(report: BagReport, view: memoryview, mcap_path: Path) -> None:
    with mcap_path.open("wb") as stream:
        writer = McapWriter(stream, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        writer.start(profile=report.profile, library=report.library or "hybrid-tunnel")
        channel_ids = _register_channels(writer, report)
        counts, start, end = _copy_records(writer, view, channel_ids)
        info = _bag_info(
            report,
            channel_ids=channel_ids,
            counts=counts,
            start=start,
            end=end,
            file_name=mcap_path.name,
        )
        writer.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": yaml.safe_dump(info, sort_keys=False),
                "ROS_DISTRO": layout.ROS_DISTRO,
            },
        )
        writer.finish()
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    (mcap_path.parent / layout.METADATA_FILE).write_text(text, encoding="utf-8")


def _register_channels(writer: McapWriter, report: BagReport) -> dict[int, int]:
    """Register every channel whose schema is known (and its schema); old id -> new id."""
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    for old_id, channel in sorted(report.channels_by_id.items()):
        schema = report.schemas_by_id.get(channel.schema_id)
        if channel.schema_id and schema is None:
            continue
        if schema is not None and schema.id not in schema_ids:
            schema_ids[schema.id] = writer.register_schema(
                schema.name, schema.encoding, bytes(schema.data)
            )
        channel_ids[old_id] = writer.register_channel(
            channel.topic,
            channel.message_encoding,
            schema_ids[schema.id] if schema is not None else 0,
            dict(channel.metadata),
        )
    return channel_ids


def _copy_records(
    writer: McapWriter, view: memoryview, channel_ids: dict[int, int]
) -> tuple[dict[int, int], int | None, int]:
    """Copy every readable message of a registered channel, the attachments and the metadata
    but rosbag2's; messages per old channel id, first and last log time."""
    counts: dict[int, int] = {}
    start: int | None = None
    end = 0
    for item in walk(view):
        if item.kind != "record" or item.in_summary:
            continue
        record = item.record
        if isinstance(record, Message) and record.channel_id in channel_ids:
            writer.add_message(
                channel_ids[record.channel_id],
                log_time=record.log_time,
                data=bytes(record.data),
                publish_time=record.publish_time,
                sequence=record.sequence,
            )
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            start = record.log_time if start is None else min(start, record.log_time)
            end = max(end, record.log_time)
        elif isinstance(record, Attachment):
            writer.add_attachment(
                record.create_time,
                record.log_time,
                record.name,
                record.media_type,
                bytes(record.data),
            )
        elif isinstance(record, Metadata) and record.name != "rosbag2":
            writer.add_metadata(record.name, dict(record.metadata))
    return counts, start, end


def _bag_info(
    report: BagReport,
    *,
    channel_ids: dict[int, int],
    counts: dict[int, int],
    start: int | None,
    end: int,
    file_name: str,
) -> dict[str, Any]:
    """rosbag2 ``metadata.yaml`` contents (version 9), as :class:`msgs_py.bag.writer.BagWriter`
    writes."""
    total = sum(counts.values())
    first = start if start is not None else 0
    duration = end - first if start is not None else 0
    topics = []
    for old_id in channel_ids:
        channel = report.channels_by_id[old_id]
        schema = report.schemas_by_id.get(channel.schema_id)
        try:
            offered = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "")) or []
        except yaml.YAMLError:
            offered = []
        topics.append(
            {
                "topic_metadata": {
                    "name": channel.topic,
                    "type": schema.name if schema is not None else "",
                    "serialization_format": channel.message_encoding,
                    "offered_qos_profiles": offered,
                    "type_description_hash": channel.metadata.get("topic_type_hash", ""),
                },
                "message_count": counts.get(old_id, 0),
            }
        )
    custom = dict(report.run_metadata)
    custom["recovered_from"] = str(report.path)
    return {
        "version": layout.ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": first},
        "message_count": total,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": first},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }
        ],
        "custom_data": custom,
        "ros_distro": layout.ROS_DISTRO,
    }
