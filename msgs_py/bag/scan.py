"""Record-level reading of MCAP files that may be damaged: truncation, corrupt chunks, framing.

An MCAP file is the magic ``\\x89MCAP0\\r\\n``, then records ``opcode u8, length u64, body``, the
data section ending in a DataEnd record, then the summary section and the Footer, then the magic
again. :func:`walk` yields every record it can read, in file order, as :class:`Item` values, and
reports damage in place instead of raising: a chunk that cannot be decompressed, whose CRC of the
uncompressed data does not match, or whose inner records do not fit (``corrupt``, the walk goes on
after it); an incomplete record at the end of the file (``truncated``); a record whose framing is
broken (unknown opcode, or a length running past the end of a file that goes on), after which the
walk resynchronises on the next intact chunk (found by its framing, decompression and CRC).
Attachment CRCs are checked; the summary CRC is checked against the footer.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Final

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)

MAGIC: Final = b"\x89MCAP0\r\n"
_RECORD_HEADER: Final = 9
_KNOWN_OPCODES: Final = frozenset(int(op) for op in Opcode)
_CHUNK_FIXED: Final = 8 + 8 + 8 + 4 + 4  # start, end, uncompressed size, crc, compression length


class CorruptRecord(Exception):
    """A record that is framed correctly but whose contents are wrong."""


@dataclass
class Item:
    """One event of the walk: a readable record, or a damaged stretch."""

    kind: str  # "record", "chunk", "corrupt", "truncated", "footer"
    offset: int
    record: Any = None
    in_summary: bool = False
    reason: str = ""


def _stream(body: bytes | memoryview) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(bytes(body)))


def _parse(opcode: int, body: memoryview) -> Any:
    """The record object of a framed record body; CorruptRecord if its fields do not fit."""
    parsers: dict[int, Any] = {
        Opcode.HEADER: Header.read,
        Opcode.FOOTER: Footer.read,
        Opcode.SCHEMA: Schema.read,
        Opcode.CHANNEL: Channel.read,
        Opcode.MESSAGE_INDEX: MessageIndex.read,
        Opcode.METADATA: Metadata.read,
        Opcode.STATISTICS: Statistics.read,
        Opcode.CHUNK_INDEX: ChunkIndex.read,
    }
    try:
        if opcode == Opcode.MESSAGE:
            return Message.read(_stream(body), len(body))
        if opcode == Opcode.ATTACHMENT:
            if len(body) < 4 or zlib.crc32(body[:-4]) != struct.unpack("<I", body[-4:])[0]:
                raise CorruptRecord("attachment CRC mismatch")
            return Attachment.read(_stream(body))
        parser = parsers.get(opcode)
        return parser(_stream(body)) if parser is not None else None
    except (EndOfFile, struct.error, UnicodeDecodeError, ValueError) as error:
        raise CorruptRecord(f"malformed {Opcode(opcode).name.lower()} record: {error!r}") from None


def _chunk_records(body: memoryview) -> tuple[Chunk, list[Any]]:
    """Decompress and CRC-check a chunk; its schema, channel and message records."""
    try:
        chunk = Chunk.read(_stream(body))
    except (EndOfFile, struct.error, UnicodeDecodeError) as error:
        raise CorruptRecord(f"malformed chunk record: {error!r}") from None
    try:
        if chunk.compression == "zstd":
            data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise CorruptRecord(f"unknown chunk compression {chunk.compression!r}")
    except (zstandard.ZstdError, RuntimeError, ValueError) as error:
        raise CorruptRecord(f"cannot decompress ({chunk.compression}): {error}") from None
    if len(data) != chunk.uncompressed_size:
        raise CorruptRecord(
            f"uncompressed size {len(data)} bytes, the chunk says {chunk.uncompressed_size}"
        )
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CorruptRecord(
            f"CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed "
            f"{zlib.crc32(data):#010x})"
        )
    view = memoryview(data)
    records = []
    position = 0
    while position < len(view):
        if position + _RECORD_HEADER > len(view):
            raise CorruptRecord(f"incomplete record header inside the chunk at byte {position}")
        opcode, length = struct.unpack_from("<BQ", view, position)
        end = position + _RECORD_HEADER + length
        if end > len(view):
            raise CorruptRecord(f"record inside the chunk at byte {position} runs past its end")
        if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            records.append(_parse(opcode, view[position + _RECORD_HEADER : end]))
        position = end
    return chunk, records


def _plausible_chunk(view: memoryview, offset: int) -> bool:
    """Whether an intact chunk record starts at ``offset`` (framing, then decompression and CRC)."""
    size = len(view)
    if offset + _RECORD_HEADER + _CHUNK_FIXED > size or view[offset] != Opcode.CHUNK:
        return False
    (length,) = struct.unpack_from("<Q", view, offset + 1)
    body = offset + _RECORD_HEADER
    if body + length > size or length < _CHUNK_FIXED + 8:
        return False
    (compression_length,) = struct.unpack_from("<I", view, body + 28)
    if compression_length > 8 or _CHUNK_FIXED + compression_length + 8 > length:
        return False
    (data_length,) = struct.unpack_from("<Q", view, body + _CHUNK_FIXED + compression_length)
    if _CHUNK_FIXED + compression_length + 8 + data_length != length:
        return False
    try:
        _chunk_records(view[body : body + length])
    except CorruptRecord:
        return False
    return True


def _resync(view: memoryview, start: int) -> int | None:
    """Offset of the next intact chunk at or after ``start``, if any."""
    data: Any = view.obj  # the file's bytes
    position = start
    while True:
        position = data.find(bytes([Opcode.CHUNK]), position)
        if position < 0:
            return None
        if _plausible_chunk(view, position):
            return position
        position += 1


def walk(view: memoryview) -> Iterator[Item]:
    """The records of an MCAP file (magic already checked), with damage reported in place."""
    size = len(view)
    position = len(MAGIC)
    in_summary = False
    summary_start = None
    while position < size:
        if position + _RECORD_HEADER > size:
            yield Item("truncated", position)
            return
        opcode, length = struct.unpack_from("<BQ", view, position)
        end = position + _RECORD_HEADER + length
        if opcode not in _KNOWN_OPCODES or end > size:
            item, following = _broken_framing(view, position, opcode, length)
            yield item
            if following is None:
                return
            position = following
            continue
        body = view[position + _RECORD_HEADER : end]
        if opcode == Opcode.DATA_END:
            in_summary = True
            summary_start = end
        elif opcode == Opcode.FOOTER:
            yield from _footer_items(view, body, position, end, summary_start)
            return
        else:
            yield from _record_items(opcode, body, position, in_summary)
        position = end


def _broken_framing(
    view: memoryview, position: int, opcode: int, length: int
) -> tuple[Item, int | None]:
    """The item for a record whose opcode is unknown or whose length runs past the end, and the
    next intact chunk's offset (None: nothing readable after it)."""
    following = _resync(view, position + 1)
    if following is None:
        if opcode in _KNOWN_OPCODES:
            return Item("truncated", position), None
        reason = f"unknown record opcode {opcode:#04x}; nothing readable after it"
        return Item("corrupt", position, reason=reason), None
    broken = "opcode" if opcode not in _KNOWN_OPCODES else "length"
    reason = (
        f"record framing broken ({broken} {opcode:#04x}/{length}); "
        f"{following - position} bytes skipped to the next intact chunk"
    )
    return Item("corrupt", position, reason=reason), following


def _footer_items(
    view: memoryview, body: memoryview, position: int, end: int, summary_start: int | None
) -> Iterator[Item]:
    """The footer (``reason`` "ok" when the file is closed and its summary CRC holds)."""
    try:
        footer = _parse(Opcode.FOOTER, body)
    except CorruptRecord as error:
        yield Item("corrupt", position, reason=str(error))
        return
    closed = view[end:].tobytes() == MAGIC
    summary_ok = closed and _summary_crc_ok(view, footer, position, summary_start)
    yield Item("footer", position, footer, reason="ok" if summary_ok else "")
    if not closed:
        yield Item("corrupt", end, reason="bytes after the footer are not the MCAP magic")


def _record_items(opcode: int, body: memoryview, position: int, in_summary: bool) -> Iterator[Item]:
    """A chunk and the records inside it, or one record outside chunks."""
    if opcode == Opcode.CHUNK:
        try:
            chunk, records = _chunk_records(body)
        except CorruptRecord as error:
            yield Item("corrupt", position, reason=f"chunk: {error}")
            return
        yield Item("chunk", position, chunk)
        for record in records:
            yield Item("record", position, record)
        return
    try:
        record = _parse(opcode, body)
    except CorruptRecord as error:
        yield Item("corrupt", position, reason=str(error))
        return
    if record is not None:
        yield Item("record", position, record, in_summary=in_summary)


def _summary_crc_ok(
    view: memoryview, footer: Footer, footer_offset: int, summary_start: int | None
) -> bool:
    if footer.summary_crc == 0:
        return True
    start = footer.summary_start or footer_offset
    if summary_start is not None and footer.summary_start and footer.summary_start != summary_start:
        return False
    crc = zlib.crc32(view[start : footer_offset + _RECORD_HEADER + 16])
    return crc == footer.summary_crc
