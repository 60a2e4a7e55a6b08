"""Sequential MCAP access that needs no summary: salvage reading and finding a damaged chunk.

An MCAP file cut short (a recorder killed mid-write, a copy that stopped) has no footer and no
summary, so index-based readers refuse it. `scan_mcap` walks the records from the start with the
`mcap` library's streaming reader and yields every message of every chunk that is complete and
whose CRC checks out, then reports where and why it had to stop. The unit of salvage is the chunk
(rosbags and rosbag2 write chunks of about 1 MiB): a chunk cut in half is lost whole, because its
compressed body cannot be trusted past the cut.

`find_damaged_chunk` names the first chunk, in file order, that fails its CRC or does not
decompress (the writer, ``bags.BagWriter``, stores a CRC for every chunk).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

# Chunk record layout after opcode (1 byte) and record length (8 bytes): message_start_time u64,
# message_end_time u64, uncompressed_size u64, uncompressed_crc u32, compression string, records.
_CHUNK_CRC_OFFSET = 1 + 8 + 8 + 8 + 8


@dataclass
class StreamMessage:
    """One message found by the sequential scan; `stamp_ns` is the MCAP log time."""

    topic: str
    msgtype: str
    stamp_ns: int
    data: bytes


@dataclass
class ScanState:
    """What a sequential scan has seen so far; `damage` is set when it stopped early."""

    path: Path
    file_size: int
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages_read: int = 0
    last_stamp_ns: int | None = None
    good_offset: int = 0  # byte offset just after the last record read intact
    damage: str | None = None  # why the scan stopped before the footer
    footer_seen: bool = False

    def msgtype(self, channel_id: int) -> str:
        channel = self.channels[channel_id]
        schema = self.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ''


def _describe(err: BaseException) -> str:
    name = type(err).__name__
    if name == 'EndOfFile':
        return 'the file ends inside a record (truncated)'
    text = str(err) or name
    return f'{name}: {text}'


def scan_mcap(path: Path, state: ScanState) -> Iterator[StreamMessage]:
    """Yield the messages of `path` in file order (log-time order inside each chunk).

    Schemas and channels are collected into `state` as they appear; messages of a channel seen
    before its schema get msgtype ''. The scan never raises for damage: it stops and leaves the
    reason in `state.damage`, with `state.good_offset` at the end of the last intact record.
    """
    with path.open('rb') as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, ValueError, struct.error, zstandard.ZstdError, OSError) as err:
                state.damage = _describe(err)
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except (McapError, ValueError, struct.error, zstandard.ZstdError) as err:
                    state.damage = f'chunk starting after byte {state.good_offset}: ' + _describe(
                        err
                    )
                    return
                pending: list[Message] = []
                for item in inner:
                    if isinstance(item, Schema):
                        state.schemas[item.id] = item
                    elif isinstance(item, Channel):
                        state.channels[item.id] = item
                    elif isinstance(item, Message):
                        pending.append(item)
                state.good_offset = stream.tell()
                pending.sort(key=lambda m: m.log_time)
                for message in pending:
                    yield from _emit(message, state)
            elif isinstance(record, Schema):
                state.schemas[record.id] = record
                state.good_offset = stream.tell()
            elif isinstance(record, Channel):
                state.channels[record.id] = record
                state.good_offset = stream.tell()
            elif isinstance(record, Message):
                state.good_offset = stream.tell()
                yield from _emit(record, state)
            elif isinstance(record, Footer):
                state.footer_seen = True
                state.good_offset = stream.tell()
            else:  # DataEnd, indexes, statistics, metadata: nothing to deliver
                state.good_offset = stream.tell()
    if not state.footer_seen and state.damage is None:
        state.damage = 'the file ends before the MCAP footer (truncated)'


def _emit(message: Message, state: ScanState) -> Iterator[StreamMessage]:
    channel = state.channels.get(message.channel_id)
    if channel is None:
        # A message whose channel was never declared cannot be typed; MCAP forbids this.
        return
    state.messages_read += 1
    state.last_stamp_ns = message.log_time
    yield StreamMessage(
        channel.topic, state.msgtype(message.channel_id), message.log_time, message.data
    )


def find_damaged_chunk(path: Path) -> tuple[int, int, str] | None:
    """(start, end, why) of the first chunk, in file order, that does not decompress or whose
    CRC does not match (indexed MCAP); None when every chunk checks out or the summary is gone.

    This names the damaged place itself, whatever order an indexed reader visited chunks in.
    """
    try:
        with path.open('rb') as bio:
            summary = make_reader(bio).get_summary()
            if summary is None:
                return None
            for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                why = _chunk_problem(bio, index)
                if why is not None:
                    end = index.chunk_start_offset + index.chunk_length
                    return index.chunk_start_offset, end, why
    except (McapError, ValueError, struct.error, OSError):
        return None
    return None


def _chunk_problem(bio, index) -> str | None:
    bio.seek(index.chunk_start_offset + _CHUNK_CRC_OFFSET)
    head = bio.read(8)
    if len(head) < 8:
        return 'the chunk is cut short'
    crc, name_len = struct.unpack('<II', head)
    compression = bio.read(name_len).decode('utf-8', errors='replace')
    (records_len,) = struct.unpack('<Q', bio.read(8))
    body = bio.read(records_len)
    if len(body) != records_len:
        return 'the chunk is cut short'
    if compression == 'zstd':
        try:
            body = zstandard.ZstdDecompressor().decompress(
                body, max_output_size=index.uncompressed_size
            )
        except zstandard.ZstdError as err:
            return f'zstd: {err}'
    elif compression != '':
        return None  # lz4: not checked here
    if len(body) != index.uncompressed_size:
        return f'{len(body)} bytes after decompression, the index says {index.uncompressed_size}'
    if crc and zlib.crc32(body) != crc:
        return f'CRC32 {zlib.crc32(body):#010x} != {crc:#010x} stored'
    return None


def locate_chunk_after(path: Path, last_stamp_ns: int | None) -> tuple[int, int] | None:
    """Byte range of the first chunk holding messages after `last_stamp_ns` (indexed MCAP).

    Used to say where an indexed read failed; None when the summary cannot tell.
    """
    try:
        with path.open('rb') as bio:
            summary = make_reader(bio).get_summary()
    except (McapError, ValueError, struct.error, OSError):
        return None
    if summary is None:
        return None
    for index in sorted(summary.chunk_indexes, key=lambda c: c.message_start_time):
        if last_stamp_ns is None or index.message_end_time > last_stamp_ns:
            return index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
    return None
