"""The bag reader: the messages of a bag, decoded, even of one whose writer was killed.

:func:`read_bag` yields every message of a bag (directory or ``.mcap``, the layout of
:mod:`msgs_py.bag.layout`) with its topic, log time and publish time: a finished file through its
index, a killed one linearly up to its last complete record. :func:`read_run_info` gives the run's
provenance and config text, :func:`control_payloads` the raw bytes of the control topics,
:func:`read_metadata` and :func:`is_finished` what the directory and the file say of themselves.
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Final, NamedTuple

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Attachment, Metadata
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from msgs_py import qos
from msgs_py.bag.layout import CONFIG_ATTACHMENT, METADATA_FILE, RUN_METADATA_NAME
from sim_core.config.schema import yaml_error_text
from sim_core.errors import DataError

_MAGIC: Final = b"\x89MCAP0\r\n"
_FOOTER_OPCODE: Final = 0x02
_FOOTER_RECORD_SIZE: Final = 1 + 8 + 20


class BagRecord(NamedTuple):
    """One message read from a bag: topic, log time in ns, the decoded message, and its publish
    time in ns (the sender's, as the recorder stored it)."""

    topic: str
    stamp_ns: int
    message: Any
    publish_ns: int


def mcap_file(path: str | os.PathLike[str]) -> Path:
    """The MCAP file of a bag directory (per ``metadata.yaml``, else its only ``*.mcap``)."""
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise DataError(f"no bag at {path}")
    metadata = path / METADATA_FILE
    if metadata.is_file():
        files = read_metadata(path).get("relative_file_paths") or []
        if len(files) != 1:
            raise DataError(
                f"{metadata}: expected exactly one file in relative_file_paths, got {files}"
            )
        return path / Path(files[0]).name
    found = sorted(path.glob("*.mcap"))
    if len(found) != 1:
        raise DataError(f"{path}: no metadata.yaml and not exactly one .mcap file ({len(found)})")
    return found[0]


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory's ``metadata.yaml``."""
    metadata = Path(path) / METADATA_FILE
    try:
        document = yaml.safe_load(metadata.read_text(encoding="utf-8"))
    except yaml.YAMLError as error:
        raise DataError(f"{metadata}: {yaml_error_text(error)}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"{metadata}: cannot read: {error}") from None
    if not isinstance(document, dict) or "rosbag2_bagfile_information" not in document:
        raise DataError(f"{metadata}: expected a mapping with rosbag2_bagfile_information")
    info = document["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        raise DataError(f"{metadata}: rosbag2_bagfile_information is not a mapping")
    return info


def is_finished(path: str | os.PathLike[str]) -> bool:
    """Whether the MCAP file of a bag ends with a footer and magic (the writer closed it)."""
    file = mcap_file(path)
    size = file.stat().st_size
    if size < 2 * len(_MAGIC) + _FOOTER_RECORD_SIZE:
        return False
    with file.open("rb") as stream:
        stream.seek(-(len(_MAGIC) + _FOOTER_RECORD_SIZE), io.SEEK_END)
        tail = stream.read()
    return tail[0] == _FOOTER_OPCODE and tail.endswith(_MAGIC)


class _Prefix(io.RawIOBase):
    """Read-only view of the first ``end`` bytes of a file."""

    def __init__(self, stream: io.BufferedReader, end: int) -> None:
        self._stream = stream
        self._remaining = end

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        size = min(len(buffer), self._remaining)
        data = self._stream.read(size)
        buffer[: len(data)] = data
        self._remaining -= len(data)
        return len(data)


def _complete_records_end(stream: io.BufferedReader, size: int, file: Path) -> int:
    """Offset just past the last complete record of a (possibly truncated) MCAP file."""
    stream.seek(0)
    if stream.read(len(_MAGIC)) != _MAGIC:
        raise DataError(f"{file}: not an MCAP file (bad magic); expected a bag directory or .mcap")
    position = len(_MAGIC)
    while position + 9 <= size:
        stream.seek(position)
        _, length = struct.unpack("<BQ", stream.read(9))
        if position + 9 + length > size:
            break
        position += 9 + length
    return position


def read_bag(path: str | os.PathLike[str]) -> Iterator[BagRecord]:
    """Yield every message of a bag (directory or ``.mcap``), decoded, in the order written.

    A finished file is read through its index (``mcap.reader`` with mcap_ros2's
    ``DecoderFactory``); a file whose writer died is read linearly up to its last complete record,
    so every completed chunk is recovered.
    """
    file = mcap_file(path)
    try:
        with file.open("rb") as stream:
            if is_finished(file):
                reader = make_reader(stream, decoder_factories=[DecoderFactory()])
                for _, channel, message, decoded in reader.iter_decoded_messages(
                    log_time_order=False
                ):
                    yield BagRecord(channel.topic, message.log_time, decoded, message.publish_time)
                return
            end = _complete_records_end(stream, file.stat().st_size, file)
            stream.seek(0)
            prefix = io.BufferedReader(_Prefix(stream, end))
            linear = NonSeekingReader(prefix, decoder_factories=[DecoderFactory()])
            try:
                for _, channel, message, decoded in linear.iter_decoded_messages(
                    log_time_order=False
                ):
                    yield BagRecord(channel.topic, message.log_time, decoded, message.publish_time)
            except EndOfFile:
                return
    except (McapError, struct.error, OSError) as error:
        raise DataError(f"cannot read bag {file}: {error}") from error


def control_payloads(path: str | os.PathLike[str]) -> dict[str, list[bytes]]:
    """The raw (CDR) payloads of each control topic (:data:`msgs_py.qos.CONTROL_TOPICS`) in a
    finished bag, in the order written; a lockstep re-send, the sample repeated byte for byte,
    counted once. Two lockstep runs of one config record the same lists."""
    found: dict[str, list[bytes]] = {topic: [] for topic in sorted(qos.CONTROL_TOPICS)}
    with mcap_file(path).open("rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            sent = found.get(channel.topic)
            if sent is not None:
                data = bytes(message.data)
                if not sent or sent[-1] != data:
                    sent.append(data)
    return found


def read_run_info(path: str | os.PathLike[str]) -> tuple[dict[str, str], str]:
    """``(hybrid_tunnel metadata, config text)`` stored in a bag's MCAP file (even if killed)."""
    file = mcap_file(path)
    info: dict[str, str] = {}
    config = ""
    with file.open("rb") as stream:
        end = _complete_records_end(stream, file.stat().st_size, file)
        stream.seek(0)
        reader = StreamReader(io.BufferedReader(_Prefix(stream, end)), emit_chunks=True)
        try:
            for record in reader.records:
                if isinstance(record, Metadata) and record.name == RUN_METADATA_NAME:
                    info = dict(record.metadata)
                elif isinstance(record, Attachment) and record.name == CONFIG_ATTACHMENT:
                    config = bytes(record.data).decode("utf-8")
        except EndOfFile:
            pass
    return info, config
