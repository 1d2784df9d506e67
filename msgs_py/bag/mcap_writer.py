"""A chunked MCAP writer on a binary stream whose memory stays flat however long it writes.

:class:`McapStreamWriter` has the interface of ``mcap.writer.Writer`` (mcap 1.6.0, pinned:
``start``, ``register_schema``, ``register_channel``, ``add_message``, ``add_metadata``,
``add_attachment``, ``flush``, ``finish``) and, with the same options, writes the same bytes (a
test compares them). It exists because mcap's writer keeps one ``ChunkIndex`` object per chunk
until ``finish()`` (about 1.3 KiB of Python objects per chunk: MiBs per ten minutes of a
recording, ``benchmarks/soak.py``) and offers no way to put them elsewhere. Here each chunk index
is serialized as its chunk is written and appended to an anonymous temporary file (unlinked at
once, so a crash leaves nothing behind); ``finish()`` copies those bytes into the summary.

It is built from mcap's public record types (``mcap.records``, ``mcap.data_stream``); the layout
is MCAP's: magic, header, chunks (each followed by its message indexes), metadata and attachments
between chunks, data end, summary (schemas, channels, statistics, chunk, attachment and metadata
indexes, summary offsets), footer, magic. The directory layout of a bag sits on top
(:class:`msgs_py.bag.writer.BagWriter`).
"""

from __future__ import annotations

import os
import struct
import tempfile
import zlib
from collections import defaultdict
from typing import IO, Any, Literal

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
Compression = Literal["zstd", "lz4", ""]


class _Chunk:
    """The open chunk: its records and its messages' index entries."""

    def __init__(self) -> None:
        self.records = RecordBuilder()
        self.message_indexes: dict[int, MessageIndex] = {}
        self.start_ns = 0
        self.end_ns = 0
        self.n_messages = 0

    def add_message(self, message: Message) -> None:
        if self.n_messages == 0:
            self.start_ns = message.log_time
        else:
            self.start_ns = min(self.start_ns, message.log_time)
        self.end_ns = max(self.end_ns, message.log_time)
        index = self.message_indexes.setdefault(
            message.channel_id, MessageIndex(channel_id=message.channel_id, records=[])
        )
        index.records.append((message.log_time, self.records.count))
        self.n_messages += 1
        message.write(self.records)

    def reset(self) -> None:
        self.records.end()
        self.message_indexes.clear()
        self.start_ns = self.end_ns = self.n_messages = 0


class _SpilledRecords:
    """Records already serialized in ``spill``: ``write`` copies them into a builder."""

    def __init__(self, spill: IO[bytes]) -> None:
        self.spill = spill

    def write(self, builder: RecordBuilder) -> None:
        self.spill.flush()
        self.spill.seek(0)
        while block := self.spill.read(1 << 20):
            builder.write(block)


class McapStreamWriter:
    """Chunked MCAP on ``stream`` (any binary stream with ``write``; module docstring).

    ``chunk_size`` (bytes, uncompressed) closes a chunk; ``compression`` is ``"zstd"``, ``"lz4"``
    or ``""``; ``spill_dir`` is where the anonymous chunk-index file lives (default: the system's
    temporary directory). :attr:`position` is the number of bytes handed to ``stream``.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        chunk_size: int = 1024 * 1024,
        compression: Compression = "zstd",
        spill_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1 byte, got {chunk_size}")
        self._stream = stream
        self.position = 0
        self._records = RecordBuilder()
        self._chunk = _Chunk()
        self._chunk_size = chunk_size
        self._compression = compression
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes = tempfile.TemporaryFile(dir=spill_dir, prefix=".chunk-index-")
        self._stats = Statistics(
            message_count=0,
            schema_count=0,
            channel_count=0,
            attachment_count=0,
            metadata_count=0,
            chunk_count=0,
            message_start_time=0,
            message_end_time=0,
            channel_message_counts=defaultdict(int),
        )

    # --- the data section ------------------------------------------------------------------

    def start(self, profile: str = "", library: str = "") -> None:
        """Magic and header."""
        self._write(MAGIC)
        Header(profile, library).write(self._records)
        self._emit()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A new schema (written into the open chunk); its id."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._stats.schema_count += 1
        return self._into_chunk(schema)

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> int:
        """A new channel (written into the open chunk); its id."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=metadata,
        )
        self._channels[channel.id] = channel
        self._stats.channel_count += 1
        return self._into_chunk(channel)

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        """One message into the open chunk (times in ns)."""
        message = Message(
            channel_id=channel_id,
            log_time=log_time,
            data=data,
            publish_time=publish_time,
            sequence=sequence,
        )
        stats = self._stats
        if stats.message_count == 0:
            stats.message_start_time = log_time
        else:
            stats.message_start_time = min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        self._chunk.add_message(message)
        self._maybe_close_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record (between chunks), indexed in the summary."""
        self._emit()
        offset = self.position
        self._stats.metadata_count += 1
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(
            MetadataIndex(offset=offset, length=self._records.count, name=name)
        )
        self._emit()

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        """An attachment record (between chunks), indexed in the summary."""
        self._emit()
        offset = self.position
        self._stats.attachment_count += 1
        attachment = Attachment(
            create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data
        )
        attachment.write(self._records)
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=self._records.count,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._emit()

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and hand everything to the stream."""
        self._close_chunk()
        self._emit()
        self._stream.flush()

    # --- chunks ----------------------------------------------------------------------------

    def _into_chunk(self, record: Schema | Channel) -> int:
        """Write a schema or channel into the open chunk (as mcap's writer does); its id."""
        record.write(self._chunk.records)
        self._maybe_close_chunk()
        return record.id

    def _maybe_close_chunk(self) -> None:
        if self._chunk.records.count > self._chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        chunk = self._chunk
        if chunk.n_messages == 0:
            return
        self._stats.chunk_count += 1
        data = chunk.records.end()
        record = Chunk(
            compression=self._compression,
            data=_compress(self._compression, data),
            message_start_time=chunk.start_ns,
            message_end_time=chunk.end_ns,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        self._emit()
        chunk_start = self.position
        record.write(self._records)
        chunk_length = self._records.count
        self._emit()
        offsets: dict[int, int] = {}
        for channel_id, message_index in chunk.message_indexes.items():
            offsets[channel_id] = self.position + self._records.count
            message_index.write(self._records)
        index = ChunkIndex(
            message_start_time=record.message_start_time,
            message_end_time=record.message_end_time,
            chunk_start_offset=chunk_start,
            chunk_length=chunk_length,
            message_index_offsets=offsets,
            message_index_length=self._records.count,
            compression=record.compression,
            compressed_size=len(record.data),
            uncompressed_size=record.uncompressed_size,
        )
        self._emit()
        spill = RecordBuilder()
        index.write(spill)
        self._chunk_indexes.write(spill.end())
        chunk.reset()

    # --- the summary -----------------------------------------------------------------------

    def finish(self) -> None:
        """Close the open chunk; write data end, summary, footer and magic (the stream stays
        open, as with mcap's writer)."""
        self._close_chunk()
        DataEnd(0).write(self._records)
        self._emit()
        summary_start = self.position
        summary = RecordBuilder()
        groups: list[tuple[Opcode, list[Any]]] = [
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [self._stats]),
            (Opcode.CHUNK_INDEX, [_SpilledRecords(self._chunk_indexes)]),
            (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        offsets = []
        for opcode, records in groups:
            start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + start,
                    group_length=summary.count - start,
                )
            )
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(data))
        self._write(data)
        Footer(
            summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc
        ).write(self._records)
        self._emit()
        self._write(MAGIC)
        self._chunk_indexes.close()

    # --- bytes -----------------------------------------------------------------------------

    def _emit(self) -> None:
        self._write(self._records.end())

    def _write(self, data: bytes) -> None:
        if data:
            self._stream.write(data)
            self.position += len(data)


def _compress(compression: Compression, data: bytes) -> bytes:
    if compression == "zstd":
        return bytes(zstandard.compress(data))
    if compression == "lz4":
        return bytes(lz4.frame.compress(data))
    return data
