"""Read and write rosbag2 recordings without a ROS install (rosbags + mcap, no rclpy).

Inputs `BagReader` / `open_bag` accept: a rosbag2 directory (metadata.yaml + .mcap or .db3), a
directory holding a single .mcap or .db3 without metadata.yaml, a bare `.mcap` file and a bare
`.db3` file. Messages come back as rosbags messages of an explicit typestore (ROS 2 Jazzy unless
another is given); types the store lacks are taken from the definitions embedded in the bag.

Timestamps are rosbag2 log (receive) times in integer nanoseconds since the epoch.

Damage: the messages before a damaged place are delivered, then iteration raises
`BagDamagedError` (a `BagError`) naming the file and how far it got. A bare or directory MCAP
whose footer/summary is gone (truncated) is read sequentially instead (see `bag_mcap_stream`);
there the unit of salvage is the chunk.

`BagWriter` writes a rosbag2 MCAP directory (or sqlite3 on request) via rosbags' Writer, with
message definitions embedded, zstd chunk compression and chunk CRCs, into `OUT.partial/` first and
renames it to OUT only on a clean close.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from msg_adapters.bag_mcap_stream import (
    ScanState,
    locate_chunk_after,
    scan_mcap,
    stamp_chunk_crcs,
)

__all__ = [
    'BAG_EPOCH_NS',
    'METADATA_PREFIX',
    'BagDamagedError',
    'BagError',
    'BagReader',
    'BagWriter',
    'bag_metadata',
    'jazzy_typestore',
    'open_bag',
]

# Log time of sim time 0 in the recordings this package makes (synthetic bag, recorder, demo):
# fixed, so the same command writes the same bag. 2025-06-15 15:06:40 UTC.
BAG_EPOCH_NS = 1_750_000_000_000_000_000
METADATA_PREFIX = 'ea_nav.'  # metadata.yaml custom_data keys this package writes and reads
_IDL_SEPARATOR = '=' * 80 + '\n'


class BagError(RuntimeError):
    """A bag could not be opened, read or written. Library-agnostic: rosbags, mcap or sqlite3.

    Attributes: `path` (the file or directory concerned), `messages_read` (messages delivered
    before the failure), `last_stamp_ns` (log time of the last delivered message, or None) and
    `byte_offset` (end of the last intact record when known, else None).
    """

    def __init__(
        self,
        message: str,
        *,
        path: Path | str | None = None,
        messages_read: int = 0,
        last_stamp_ns: int | None = None,
        byte_offset: int | None = None,
    ) -> None:
        super().__init__(message)
        self.path = None if path is None else Path(path)
        self.messages_read = messages_read
        self.last_stamp_ns = last_stamp_ns
        self.byte_offset = byte_offset


class BagDamagedError(BagError):
    """The bag is truncated or corrupted; the messages before the damage were delivered."""


def jazzy_typestore() -> Typestore:
    """A fresh rosbags typestore with the ROS 2 Jazzy message definitions."""
    return get_typestore(Stores.ROS2_JAZZY)


def bag_metadata(generator: str, **values) -> dict[str, str]:
    """custom_data for a bag this package writes: ``ea_nav.generator`` (the module that made it)
    and ``ea_nav.<name>`` = ``str(value)`` for each of ``values``, in that order."""
    return {
        f'{METADATA_PREFIX}generator': generator,
        **{f'{METADATA_PREFIX}{name}': str(value) for name, value in values.items()},
    }


def _normalise_topic(topic: str) -> str:
    return topic.lstrip('/')


def _format_stamp(stamp_ns: int | None) -> str:
    if stamp_ns is None:
        return 'none'
    return f'{stamp_ns // 1_000_000_000}.{stamp_ns % 1_000_000_000:09d} s ({stamp_ns} ns)'


def _damage(
    path: Path, what: str, read: int, last: int | None, offset: int | None, size: int | None
) -> BagDamagedError:
    where = ''
    if offset is not None:
        where = f' at byte {offset}' + (f' of {size}' if size is not None else '')
    text = (
        f'bag file {path} is damaged{where}: {what}; {read} message(s) were read before it, '
        f'last good stamp {_format_stamp(last)}'
    )
    return BagDamagedError(
        text, path=path, messages_read=read, last_stamp_ns=last, byte_offset=offset
    )


def _register_embedded_types(typestore: Typestore, connections: Iterable[tuple[str, Any, str]]):
    """Add definitions from the bag for types the store lacks; check the others' hashes.

    `connections` yields (msgtype, MessageDefinition-like with .format/.data, rihs01 digest).
    """
    missing: dict[str, Any] = {}
    for msgtype, msgdef, digest in connections:
        if msgtype in typestore.fielddefs:
            if digest and digest.startswith('RIHS01_'):
                have = typestore.hash_rihs01(msgtype)
                if have != digest:
                    raise BagError(
                        f'message type {msgtype!r} in the bag has hash {digest}, the typestore '
                        f'has {have}: the bag was recorded with another definition; pass a '
                        f'typestore that matches it'
                    )
            continue
        if msgdef is None or msgdef.format == MessageDefinitionFormat.NONE or not msgdef.data:
            raise BagError(
                f'message type {msgtype!r} is neither in the typestore nor defined in the bag; '
                f'pass a typestore that has it'
            )
        if msgdef.format == MessageDefinitionFormat.MSG:
            missing.update(get_types_from_msg(msgdef.data, msgtype))
        elif msgdef.data.startswith(f'{_IDL_SEPARATOR}IDL: '):
            for block in msgdef.data.split(_IDL_SEPARATOR)[1:]:
                missing.update(get_types_from_idl(block.split('\n', 1)[1]))
        else:
            missing.update(get_types_from_idl(msgdef.data))
    new = {k: v for k, v in missing.items() if k not in typestore.fielddefs}
    if new:
        typestore.register(new)


class _Definition:
    """MessageDefinition look-alike for schemas read from a damaged MCAP."""

    def __init__(self, encoding: str, data: bytes) -> None:
        self.format = (
            MessageDefinitionFormat.IDL if encoding == 'ros2idl' else MessageDefinitionFormat.MSG
        )
        self.data = data.decode('utf-8', errors='replace')


class BagReader:
    """Iterate a rosbag2 recording as `(topic, stamp_ns, msg)` in log-time order.

    Use as a context manager (or call `open()`/`close()`). `topics` restricts iteration to these
    topic names; a leading '/' is ignored when matching, so 'odom' matches '/odom'. Names absent
    from the bag simply match nothing.

    After opening: `topics` {topic: msgtype}, `message_counts` {topic: count}, `start_ns` and
    `end_ns` (log times of the first and last message, None for an empty bag), `typestore`,
    `files` (the storage files read) and `damage` (the `BagDamagedError` iteration will raise
    at the end for a bag already known to be damaged at open, else None).
    """

    def __init__(
        self,
        path: Path | str,
        topics: Iterable[str] | None = None,
        *,
        typestore: Typestore | None = None,
    ) -> None:
        self.path = Path(path)
        if isinstance(topics, str):
            topics = [topics]
        self._wanted = None if topics is None else {_normalise_topic(t) for t in topics}
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        self.topics: dict[str, str] = {}
        self.message_counts: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.files: list[Path] = []
        self.damage: BagDamagedError | None = None
        self._reader: Reader | None = None
        self._stream_files: list[Path] | None = None
        self._is_open = False

    # -- opening -------------------------------------------------------------------------
    def __enter__(self) -> BagReader:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def open(self) -> None:
        if self._is_open:
            raise BagError(f'bag {self.path} is already open', path=self.path)
        target, files, storage = self._resolve()
        self.files = files
        try:
            reader = Reader(target)
            reader.open()
        except Exception as err:  # rosbags raises ReaderError, struct/zstd/sqlite errors too
            if storage != 'mcap':
                raise BagError(
                    f'cannot open bag {self.path}: {type(err).__name__}: {err}', path=self.path
                ) from err
            self._open_stream(files, err)
        else:
            self._reader = reader
            self._load_index(reader)
        self._is_open = True

    def _resolve(self) -> tuple[Path, list[Path], str]:
        """The path to give rosbags, the storage files, and the storage kind."""
        path = self.path
        if not path.exists():
            raise BagError(f'bag {path} does not exist', path=path)
        if path.is_file():
            if path.suffix not in ('.mcap', '.db3'):
                raise BagError(
                    f'bag file {path} is neither .mcap nor .db3 (suffix {path.suffix!r})',
                    path=path,
                )
            return path, [path], path.suffix[1:]
        storage_files = sorted(path.glob('*.mcap')) + sorted(path.glob('*.db3'))
        if not (path / 'metadata.yaml').exists():
            if len(storage_files) != 1:
                raise BagError(
                    f'bag directory {path} has no metadata.yaml and '
                    f'{len(storage_files)} .mcap/.db3 files (need exactly one)',
                    path=path,
                )
            return self._resolve_file(storage_files[0])
        # rosbags reads metadata.yaml and finds (or misses) the storage files itself.
        kind = storage_files[0].suffix[1:] if storage_files else 'other'
        return path, storage_files or [path], kind

    def _resolve_file(self, file: Path) -> tuple[Path, list[Path], str]:
        return file, [file], file.suffix[1:]

    def _load_index(self, reader: Reader) -> None:
        connections: list[Connection] = list(reader.connections)
        _register_embedded_types(
            self.typestore, ((c.msgtype, c.msgdef, c.digest) for c in connections)
        )
        for conn in connections:
            self.topics.setdefault(conn.topic, conn.msgtype)
            self.message_counts[conn.topic] = (
                self.message_counts.get(conn.topic, 0) + conn.msgcount
            )
        if reader.message_count:
            self.start_ns = reader.start_time
            self.end_ns = reader.end_time - 1  # rosbags' end_time is one past the last message

    def _open_stream(self, files: list[Path], cause: Exception) -> None:
        """Index-less MCAP: one sequential pass learns topics, counts and where damage is."""
        self._stream_files = files
        definitions: list[tuple[str, Any, str]] = []
        for file in files:
            state = ScanState(path=file, file_size=file.stat().st_size)
            for item in scan_mcap(file, state):
                self.topics.setdefault(item.topic, item.msgtype)
                self.message_counts[item.topic] = self.message_counts.get(item.topic, 0) + 1
                if self.start_ns is None or item.stamp_ns < self.start_ns:
                    self.start_ns = item.stamp_ns
                if self.end_ns is None or item.stamp_ns > self.end_ns:
                    self.end_ns = item.stamp_ns
            for channel in state.channels.values():
                self.topics.setdefault(channel.topic, state.msgtype(channel.id))
                self.message_counts.setdefault(channel.topic, 0)
            for schema in state.schemas.values():
                definitions.append((schema.name, _Definition(schema.encoding, schema.data), ''))
            if state.damage is not None:
                read = sum(self.message_counts.values())
                self.damage = _damage(
                    file,
                    f'{state.damage} (index unreadable: {cause})',
                    read,
                    state.last_stamp_ns,
                    state.good_offset,
                    state.file_size,
                )
                break
        _register_embedded_types(self.typestore, definitions)

    def close(self) -> None:
        if self._reader is not None:
            reader, self._reader = self._reader, None
            reader.close()
        self._is_open = False

    # -- iteration -----------------------------------------------------------------------
    def _check_open(self) -> None:
        if not self._is_open:
            raise BagError(
                f'bag {self.path} is not open: use `with open_bag(...)`', path=self.path
            )

    def _selected(self, topic: str, wanted: set[str] | None) -> bool:
        return wanted is None or _normalise_topic(topic) in wanted

    def iter_raw(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield `(topic, msgtype, stamp_ns, cdr_bytes)`; `topics` overrides the filter."""
        self._check_open()
        wanted = self._wanted if topics is None else {_normalise_topic(t) for t in topics}
        if self._reader is not None:
            yield from self._iter_indexed(wanted)
        else:
            yield from self._iter_stream(wanted)

    def _iter_indexed(self, wanted: set[str] | None) -> Iterator[tuple[str, str, int, bytes]]:
        assert self._reader is not None
        connections = [c for c in self._reader.connections if self._selected(c.topic, wanted)]
        if not connections:
            return
        read = 0
        last: int | None = None
        messages = self._reader.messages(connections=connections)
        while True:
            try:
                conn, stamp_ns, data = next(messages)
            except StopIteration:
                return
            except Exception as err:  # damaged chunk, sqlite page, zstd frame...
                file = self.files[0] if len(self.files) == 1 else self.path
                what = f'{type(err).__name__}: {err}'
                offset = None
                if file.suffix == '.mcap' and (span := locate_chunk_after(file, last)):
                    offset = span[0]
                    what += f' (in the chunk at bytes {span[0]}..{span[1]})'
                size = file.stat().st_size if file.is_file() else None
                raise _damage(file, what, read, last, offset, size) from err
            read += 1
            last = stamp_ns
            yield conn.topic, conn.msgtype, stamp_ns, bytes(data)

    def _iter_stream(self, wanted: set[str] | None) -> Iterator[tuple[str, str, int, bytes]]:
        assert self._stream_files is not None
        read = 0
        last: int | None = None
        for file in self._stream_files:
            state = ScanState(path=file, file_size=file.stat().st_size)
            for item in scan_mcap(file, state):
                if self._selected(item.topic, wanted):
                    read += 1
                    last = item.stamp_ns
                    yield item.topic, item.msgtype, item.stamp_ns, item.data
            if state.damage is not None:
                raise _damage(file, state.damage, read, last, state.good_offset, state.file_size)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield `(topic, stamp_ns, msg)` with msg deserialised by `self.typestore`."""
        read = 0
        last: int | None = None
        for topic, msgtype, stamp_ns, data in self.iter_raw(topics):
            try:
                msg = self.typestore.deserialize_cdr(data, msgtype)
            except Exception as err:
                file = self.files[0] if len(self.files) == 1 else self.path
                raise _damage(
                    file,
                    f'message on topic {topic!r} ({msgtype}) at {_format_stamp(stamp_ns)} does '
                    f'not deserialise: {type(err).__name__}: {err}',
                    read,
                    last,
                    None,
                    None,
                ) from err
            read += 1
            last = stamp_ns
            yield topic, stamp_ns, msg

    def __iter__(self) -> Iterator[tuple[str, int, Any]]:
        return self.messages()


def open_bag(
    path: Path | str, topics: Iterable[str] | None = None, *, typestore: Typestore | None = None
) -> BagReader:
    """`with open_bag(path, topics) as bag: for topic, stamp_ns, msg in bag: ...`"""
    return BagReader(path, topics, typestore=typestore)


class BagWriter:
    """Write a rosbag2 directory with rosbags' Writer; OUT appears only on a clean close.

    The bag is built in `OUT.partial/<OUT name>/` and moved to OUT on `close()`; an exception
    inside the `with` block (or `abort()`) deletes `OUT.partial`. `storage` is 'mcap' (default;
    zstd chunk compression unless `compression=None`, chunk CRCs stamped) or 'sqlite3'.
    `custom_data` lands in metadata.yaml. Topics are registered on first use or with
    `add_topic`; message definitions come from `typestore` (Jazzy unless given).
    """

    def __init__(
        self,
        path: Path | str,
        *,
        typestore: Typestore | None = None,
        storage: str = 'mcap',
        compression: str | None = 'zstd',
        custom_data: Mapping[str, str] | None = None,
        version: int = 9,
    ) -> None:
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        if storage not in ('mcap', 'sqlite3'):
            raise BagError(f"BagWriter storage must be 'mcap' or 'sqlite3', got {storage!r}")
        if compression not in (None, 'zstd'):
            raise BagError(f"BagWriter compression must be 'zstd' or None, got {compression!r}")
        if version not in (8, 9):
            raise BagError(f'BagWriter version must be 8 or 9 (rosbag2 format), got {version!r}')
        self.storage = storage
        self.compression = compression
        self.custom_data = dict(custom_data or {})
        self.version = version
        self.partial_path = self.path.with_name(self.path.name + '.partial')
        self.message_counts: dict[str, int] = {}
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def open(self) -> None:
        if self._writer is not None:
            raise BagError(f'bag writer for {self.path} is already open', path=self.path)
        if self.path.exists():
            raise BagError(
                f'output bag {self.path} exists already; not overwriting', path=self.path
            )
        if self.partial_path.exists():
            raise BagError(
                f'{self.partial_path} exists (left by an interrupted write?); remove it first',
                path=self.partial_path,
            )
        self.partial_path.mkdir(parents=True)
        plugin = StoragePlugin.MCAP if self.storage == 'mcap' else StoragePlugin.SQLITE3
        writer = Writer(
            self.partial_path / self.path.name, version=self.version, storage_plugin=plugin
        )
        if self.compression == 'zstd' and self.storage == 'mcap':
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in self.custom_data.items():
            writer.set_custom_data(str(key), str(value))
        try:
            writer.open()
        except Exception as err:
            shutil.rmtree(self.partial_path, ignore_errors=True)
            raise BagError(f'cannot create bag {self.path}: {err}', path=self.path) from err
        self._writer = writer

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise BagError(f'bag writer for {self.path} is not open: use `with BagWriter(...)`')
        return self._writer

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register `topic` as `msgtype` ('pkg/msg/Name'); repeating it is a no-op."""
        writer = self._require_open()
        if not isinstance(topic, str) or not topic:
            raise BagError(f'topic must be a non-empty string, got {topic!r}')
        known = self._connections.get(topic)
        if known is not None:
            if known.msgtype != msgtype:
                raise BagError(
                    f'topic {topic!r} is registered as {known.msgtype}, cannot add it as {msgtype}'
                )
            return
        if msgtype not in self.typestore.fielddefs:
            raise BagError(
                f'msgtype {msgtype!r} for topic {topic!r} is not in the typestore; '
                f'register it or pass a typestore that has it'
            )
        self._connections[topic] = writer.add_connection(topic, msgtype, typestore=self.typestore)
        self.message_counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, msg: Any) -> None:
        """Serialise rosbags message `msg` (its type gives the topic's msgtype) at `stamp_ns`."""
        msgtype = getattr(msg, '__msgtype__', None)
        if not isinstance(msgtype, str):
            raise BagError(
                f'message for topic {topic!r} is not a rosbags message (no __msgtype__): '
                f'{type(msg).__name__}; convert rclpy messages with ea_nav_ros.cdr first'
            )
        self.add_topic(topic, msgtype)
        try:
            data = self.typestore.serialize_cdr(msg, msgtype)
        except Exception as err:
            raise BagError(
                f'cannot serialise {msgtype} for topic {topic!r}: {type(err).__name__}: {err}'
            ) from err
        self._write(topic, stamp_ns, bytes(data))

    def write_raw(self, topic: str, msgtype: str, stamp_ns: int, cdr_bytes: bytes) -> None:
        """Store already serialised CDR bytes (e.g. rclpy.serialization.serialize_message)."""
        self.add_topic(topic, msgtype)
        if not isinstance(cdr_bytes, bytes | bytearray | memoryview) or len(cdr_bytes) < 4:
            raise BagError(f'cdr_bytes for topic {topic!r} must be CDR bytes (>= 4 bytes)')
        self._write(topic, stamp_ns, bytes(cdr_bytes))

    def _write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int) or stamp_ns < 0:
            raise BagError(
                f'stamp_ns for topic {topic!r} must be a non-negative int (ns), got {stamp_ns!r}'
            )
        writer = self._require_open()
        writer.write(self._connections[topic], stamp_ns, data)
        self.message_counts[topic] += 1

    def close(self) -> None:
        """Finish the bag and move it from OUT.partial to OUT."""
        writer = self._require_open()
        self._writer = None
        staged = self.partial_path / self.path.name
        try:
            writer.close()
            if self.storage == 'mcap':
                for file in staged.glob('*.mcap'):
                    stamp_chunk_crcs(file)
            staged.rename(self.path)
        except Exception as err:
            shutil.rmtree(self.partial_path, ignore_errors=True)
            raise BagError(f'could not finish bag {self.path}: {err}', path=self.path) from err
        self.partial_path.rmdir()

    def abort(self) -> None:
        """Drop everything written so far; OUT is not created."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            finally:
                shutil.rmtree(self.partial_path, ignore_errors=True)
