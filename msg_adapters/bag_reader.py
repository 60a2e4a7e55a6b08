"""One reader for the recordings people make: ROS 1 ``.bag`` (one file or a split set), rosbag2
directories (MCAP or sqlite3, split or not), a directory of storage files without metadata.yaml,
a bare ``.mcap`` and a bare ``.db3``. Pure Python (rosbags + mcap), no rclpy.

Only the topics asked for are typed and deserialised: a topic nobody asked for may carry a type
that neither the typestore nor the bag defines, and reading goes on. Types come from the
typestore (ROS 2 Jazzy unless another is given) when it has them with the bag's hash, else from
the definitions the bag embeds (rosbag2 MCAP and sqlite3 v9 embed them, ROS 1 bags always do).
ROS 1 messages are deserialised with the bag's own (ROS 1) definitions, so they keep their ROS 1
field names (``header.seq``, CameraInfo ``K``); the adapters read both. `iter_ros2_cdr` gives
every bag as ROS 2 CDR of the Jazzy types (the replay publishes that).

Timestamps are log (receive) times in integer nanoseconds since the epoch; several parts (split
files) are merged in log-time order.

Damage: the messages before a damaged place are delivered, then iteration raises
`BagDamagedError` (a `BagError`) naming the file and how far it got. An indexed MCAP read that
fails names the chunk whose CRC or compression fails. An MCAP whose footer/summary is gone
(truncated) is read sequentially instead (see `bag_mcap_stream`); there the unit of salvage is
the chunk. Things that are read but worth saying (a metadata.yaml that is not rosbag2
metadata, a type read with the bag's own definition) are in `warnings`.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import yaml
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.rosbag2 import Reader as Ros2Reader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from msg_adapters.bag_common import (
    BagDamagedError,
    BagError,
    TopicDict,
    damage_error,
    format_stamp,
    jazzy_typestore,
)
from msg_adapters.bag_mcap_stream import ScanState, find_damaged_chunk, scan_mcap
from msg_adapters.bag_ros1 import to_jazzy

__all__ = ['BagReader', 'open_bag']

_IDL_SEPARATOR = '=' * 80 + '\n'
_STORAGE_SUFFIXES = ('.mcap', '.db3')


def _normalise_topic(topic: str) -> str:
    return topic.lstrip('/')


def _selected(topic: str, wanted: set[str] | None) -> bool:
    return wanted is None or _normalise_topic(topic) in wanted


class _PartDamageError(Exception):
    """Raised inside one part's iteration; the reader turns it into a BagDamagedError."""

    def __init__(self, path: Path, what: str, offset: int | None, size: int | None) -> None:
        super().__init__(what)
        self.path, self.what, self.offset, self.size = path, what, offset, size


class _Definition:
    """MessageDefinition look-alike for schemas read from a damaged MCAP."""

    def __init__(self, encoding: str, data: bytes) -> None:
        self.format = (
            MessageDefinitionFormat.IDL if encoding == 'ros2idl' else MessageDefinitionFormat.MSG
        )
        self.data = data.decode('utf-8', errors='replace')


@dataclass
class _Conn:
    topic: str
    msgtype: str
    msgdef: Any
    digest: str
    raw: Any = None  # the rosbags Connection (indexed parts)


@dataclass
class _Part:
    """One source of messages: an indexed rosbags reader or a sequentially scanned MCAP."""

    kind: str  # 'ros1', 'rosbag2' or 'stream' (index-less MCAP)
    files: list[Path]
    reader: Any = None
    conns: list[_Conn] = field(default_factory=list)
    bag_store: Typestore | None = None  # types defined by this part's own definitions


def _definition_types(msgtype: str, msgdef: Any) -> dict:
    if msgdef.format == MessageDefinitionFormat.MSG:
        return get_types_from_msg(msgdef.data, msgtype)
    types: dict = {}
    if msgdef.data.startswith(f'{_IDL_SEPARATOR}IDL: '):
        for block in msgdef.data.split(_IDL_SEPARATOR)[1:]:
            types.update(get_types_from_idl(block.split('\n', 1)[1]))
    else:
        types.update(get_types_from_idl(msgdef.data))
    return types


def _has_definition(msgdef: Any) -> bool:
    return (
        msgdef is not None and msgdef.format != MessageDefinitionFormat.NONE and bool(msgdef.data)
    )


def _register_new(store: Typestore, types: dict) -> None:
    new = {k: v for k, v in types.items() if k not in store.fielddefs}
    if new:
        store.register(new)


class BagReader:
    """Iterate a recording as `(topic, stamp_ns, msg)` in log-time order.

    Use as a context manager (or call `open()`/`close()`). `path` is a file, a directory or a
    list of ROS 1 ``.bag`` files (one split recording). `topics` restricts iteration to these
    topic names; a leading '/' is ignored when matching, so 'odom' matches '/odom'. Names absent
    from the bag simply match nothing. `topics` and `message_counts` are `TopicDict`s: looking
    a name up ignores a leading '/' the same way (keys are the bag's own names).

    After opening: `kind` ('ros1' or 'rosbag2'), `topics` {topic: msgtype}, `message_counts`
    {topic: count}, `start_ns` and `end_ns` (log times of the first and last message, None for
    an empty bag), `typestore`, `files` (the storage files read), `ros_distro` (as the bag
    says, else None), `warnings` (lines worth showing a user) and `damage` (the
    `BagDamagedError` iteration will raise at the end for a bag already known to be damaged at
    open, else None).
    """

    def __init__(
        self,
        path: Path | str | Sequence[Path | str],
        topics: Iterable[str] | None = None,
        *,
        typestore: Typestore | None = None,
    ) -> None:
        if isinstance(path, (str, Path)):
            self.path = Path(path)
            self._paths = [self.path]
        else:
            self._paths = [Path(p) for p in path]
            if not self._paths:
                raise BagError('no bag given (an empty list of paths)')
            self.path = self._paths[0]
        if isinstance(topics, str):
            topics = [topics]
        self._wanted = None if topics is None else {_normalise_topic(t) for t in topics}
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        self._jazzy = self.typestore
        self.kind = ''
        self.topics: dict[str, str] = TopicDict()
        self.message_counts: dict[str, int] = TopicDict()
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.files: list[Path] = []
        self.ros_distro: str | None = None
        self.warnings: list[str] = []
        self.damage: BagDamagedError | None = None
        self._parts: list[_Part] = []
        self._stores: dict[tuple[int, str, str], Typestore] = {}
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
        try:
            for kind, target, files in self._resolve():
                self.files += files
                self._parts.append(self._open_part(kind, target, files))
        except BaseException:
            self.close()
            raise
        self.kind = 'ros1' if self._parts[0].kind == 'ros1' else 'rosbag2'
        for part in self._parts:
            for conn in part.conns:
                self.topics.setdefault(conn.topic, conn.msgtype)
        self._is_open = True

    def _resolve(self) -> list[tuple[str, Path, list[Path]]]:
        """(kind, path for rosbags, storage files) for each part of the recording."""
        if len(self._paths) > 1:
            for p in self._paths:
                if not p.is_file() or p.suffix != '.bag':
                    raise BagError(
                        f'several paths make one recording only as ROS 1 .bag files; {p} is not',
                        path=p,
                    )
            return [('ros1', p, [p]) for p in sorted(self._paths)]
        path = self.path
        if not path.exists():
            raise BagError(f'bag {path} does not exist', path=path)
        if path.is_file():
            if path.suffix == '.bag':
                return [('ros1', path, [path])]
            if path.suffix not in _STORAGE_SUFFIXES:
                raise BagError(
                    f'bag file {path} is neither .mcap nor .db3 nor a ROS 1 .bag '
                    f'(suffix {path.suffix!r})',
                    path=path,
                )
            return [('rosbag2', path, [path])]
        storage = sorted(p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
        ros1 = sorted(path.glob('*.bag'))
        meta = path / 'metadata.yaml'
        if meta.exists():
            problem = _metadata_problem(meta)
            if problem is None:
                return [('rosbag2', path, storage or [path])]
            if not storage:
                raise BagError(
                    f'bag directory {path}: metadata.yaml is not rosbag2 metadata ({problem}) '
                    'and there is no .mcap or .db3 file to read instead',
                    path=meta,
                )
            self.warnings.append(
                f'{meta} is not rosbag2 metadata ({problem}); read the storage files '
                f'{[p.name for p in storage]} directly instead'
            )
            return [('rosbag2', p, [p]) for p in storage]
        if storage:
            return [('rosbag2', p, [p]) for p in storage]
        if ros1:
            return [('ros1', p, [p]) for p in ros1]
        what = 'an empty directory' if not any(path.iterdir()) else 'a directory'
        raise BagError(
            f'{path} is {what} with no bag in it: no metadata.yaml and no .mcap, .db3 or '
            '.bag file',
            path=path,
        )

    def _open_part(self, kind: str, target: Path, files: list[Path]) -> _Part:
        if kind == 'ros1':
            return self._open_ros1(target)
        try:
            reader = Ros2Reader(target)
            reader.open()
        except Exception as err:  # rosbags raises ReaderError, struct/zstd/sqlite errors too
            mcaps = [f for f in files if f.suffix == '.mcap']
            if not mcaps:
                raise BagError(
                    f'cannot open bag {target}: {type(err).__name__}: {err}', path=target
                ) from err
            return self._open_stream(mcaps, err)
        part = _Part('rosbag2', files, reader)
        self.ros_distro = self.ros_distro or getattr(reader, 'ros_distro', None)
        for conn in reader.connections:
            part.conns.append(_Conn(conn.topic, conn.msgtype, conn.msgdef, conn.digest, conn))
            self.message_counts[conn.topic] = (
                self.message_counts.get(conn.topic, 0) + conn.msgcount
            )
        if reader.message_count:
            self._extend_span(reader.start_time, reader.end_time - 1)  # end_time: one past
        return part

    def _open_ros1(self, path: Path) -> _Part:
        try:
            reader = Ros1Reader(path)
            reader.open()
        except Exception as err:
            try:
                with path.open('rb') as f:
                    head = f.read(13)
            except OSError:
                head = b''
            hint = (
                ' (the file is not a ROS 1 bag: it lacks the #ROSBAG V2.0 header)'
                if not head.startswith(b'#ROSBAG V2.0')
                else ' (a ROS 1 bag cut short or unindexed? `rosbag reindex` repairs it)'
            )
            raise BagError(
                f'cannot open ROS 1 bag {path}: {type(err).__name__}: {err}{hint}', path=path
            ) from err
        part = _Part('ros1', [path], reader, bag_store=get_typestore(Stores.EMPTY))
        self.ros_distro = self.ros_distro or 'ros1'
        for conn in reader.connections:
            part.conns.append(_Conn(conn.topic, conn.msgtype, conn.msgdef, conn.digest, conn))
            self.message_counts[conn.topic] = (
                self.message_counts.get(conn.topic, 0) + conn.msgcount
            )
        if reader.message_count:
            self._extend_span(reader.start_time, reader.end_time - 1)
        return part

    def _extend_span(self, start: int, end: int) -> None:
        self.start_ns = start if self.start_ns is None else min(self.start_ns, start)
        self.end_ns = end if self.end_ns is None else max(self.end_ns, end)

    def _open_stream(self, files: list[Path], cause: Exception) -> _Part:
        """Index-less MCAP: one sequential pass learns topics, counts and where damage is."""
        part = _Part('stream', files)
        seen: dict[str, _Conn] = {}
        counts: dict[str, int] = {}
        for file in files:
            state = ScanState(path=file, file_size=file.stat().st_size)
            for item in scan_mcap(file, state):
                counts[item.topic] = counts.get(item.topic, 0) + 1
                self._extend_span(item.stamp_ns, item.stamp_ns)
            for channel in state.channels.values():
                if channel.topic not in seen:
                    schema = state.schemas.get(channel.schema_id)
                    msgdef = _Definition(schema.encoding, schema.data) if schema else None
                    seen[channel.topic] = _Conn(
                        channel.topic, state.msgtype(channel.id), msgdef, ''
                    )
                counts.setdefault(channel.topic, 0)
            if state.damage is not None:
                read = sum(counts.values())
                self.damage = damage_error(
                    file,
                    f'{state.damage} (index unreadable: {cause})',
                    read,
                    state.last_stamp_ns,
                    state.good_offset,
                    state.file_size,
                )
                break
        part.conns = list(seen.values())
        for topic, n in counts.items():
            self.message_counts[topic] = self.message_counts.get(topic, 0) + n
        return part

    def close(self) -> None:
        for part in self._parts:
            if part.reader is not None:
                reader, part.reader = part.reader, None
                try:
                    reader.close()
                except Exception:  # closing a reader that failed half-way
                    pass
        self._parts = []
        self._is_open = False

    # -- types ---------------------------------------------------------------------------
    def _store_for(self, part: _Part, conn: _Conn) -> Typestore:
        """The typestore that deserialises `conn`'s messages; BagError if none can."""
        key = (id(part), conn.topic, conn.msgtype)
        store = self._stores.get(key)
        if store is not None:
            return store
        where = f'topic {conn.topic!r} of {part.files[0]}'
        try:
            if part.kind == 'ros1':
                if not _has_definition(conn.msgdef):
                    raise BagError(f'{where}: ROS 1 type {conn.msgtype!r} has no definition')
                _register_new(part.bag_store, _definition_types(conn.msgtype, conn.msgdef))
                store = part.bag_store
            elif conn.msgtype in self.typestore.fielddefs:
                store = self.typestore
                digest = conn.digest or ''
                if digest.startswith('RIHS01_') and self.typestore.hash_rihs01(conn.msgtype) != (
                    digest
                ):
                    if not _has_definition(conn.msgdef):
                        raise BagError(
                            f'{where}: message type {conn.msgtype!r} has hash {digest} in the '
                            f'bag, the typestore has {self.typestore.hash_rihs01(conn.msgtype)} '
                            'and the bag carries no definition; pass a typestore that matches'
                        )
                    store = get_typestore(Stores.EMPTY)
                    store.register(_definition_types(conn.msgtype, conn.msgdef))
                    self.warnings.append(
                        f"{where}: {conn.msgtype} differs from the typestore's definition "
                        f"(hash {digest}); read with the bag's own definition"
                    )
            elif _has_definition(conn.msgdef):
                _register_new(self.typestore, _definition_types(conn.msgtype, conn.msgdef))
                store = self.typestore
            else:
                raise BagError(
                    f'{where}: message type {conn.msgtype!r} is neither in the typestore nor '
                    'defined in the bag; pass a typestore that has it'
                )
        except BagError:
            raise
        except Exception as err:  # a definition rosbags cannot parse
            raise BagError(
                f'{where}: the definition of {conn.msgtype!r} does not parse: '
                f'{type(err).__name__}: {err}'
            ) from err
        self._stores[key] = store
        return store

    # -- iteration -----------------------------------------------------------------------
    def _check_open(self) -> None:
        if not self._is_open:
            raise BagError(
                f'bag {self.path} is not open: use `with open_bag(...)`', path=self.path
            )

    def _wanted_set(self, topics: Iterable[str] | None) -> set[str] | None:
        if topics is None:
            return self._wanted
        if isinstance(topics, str):
            topics = [topics]
        return {_normalise_topic(t) for t in topics}

    def _records(self, wanted: set[str] | None) -> Iterator[tuple[int, str, _Part, _Conn, bytes]]:
        """(stamp_ns, topic, part, conn, raw bytes) of the selected topics, all parts merged."""
        self._check_open()
        streams = []
        for index, part in enumerate(self._parts):
            conns = [c for c in part.conns if _selected(c.topic, wanted)]
            if conns:
                gen = enumerate(self._iter_part(part, conns))
                streams.append((s, index, n, t, p, c, d) for n, (s, t, p, c, d) in gen)
        read = 0
        last: int | None = None
        try:
            for stamp, _, _, topic, part, conn, data in heapq.merge(*streams):
                read += 1
                last = stamp
                yield stamp, topic, part, conn, data
        except _PartDamageError as err:
            raise damage_error(err.path, err.what, read, last, err.offset, err.size) from (
                err.__cause__
            )

    def _iter_part(
        self, part: _Part, conns: list[_Conn]
    ) -> Iterator[tuple[int, str, _Part, _Conn, bytes]]:
        if part.kind == 'stream':
            yield from self._iter_stream(part, conns)
            return
        by_raw = {id(c.raw): c for c in conns}
        messages = part.reader.messages(connections=[c.raw for c in conns])
        while True:
            try:
                raw_conn, stamp_ns, data = next(messages)
            except StopIteration:
                return
            except Exception as err:  # damaged chunk, sqlite page, zstd frame, ROS 1 record...
                raise self._indexed_damage(part, err) from err
            conn = by_raw[id(raw_conn)]
            yield stamp_ns, conn.topic, part, conn, bytes(data)

    def _indexed_damage(self, part: _Part, err: Exception) -> _PartDamageError:
        file = part.files[0] if len(part.files) == 1 else self.path
        what = f'{type(err).__name__}: {err}'
        offset = None
        mcaps = [f for f in part.files if f.suffix == '.mcap' and f.is_file()]
        for mcap in mcaps:
            span = find_damaged_chunk(mcap)
            if span is not None:
                file, offset = mcap, span[0]
                what += f' (in the chunk at bytes {span[0]}..{span[1]}: {span[2]})'
                break
        size = file.stat().st_size if file.is_file() else None
        return _PartDamageError(file, what, offset, size)

    def _iter_stream(
        self, part: _Part, conns: list[_Conn]
    ) -> Iterator[tuple[int, str, _Part, _Conn, bytes]]:
        by_topic = {c.topic: c for c in conns}
        for file in part.files:
            state = ScanState(path=file, file_size=file.stat().st_size)
            for item in scan_mcap(file, state):
                conn = by_topic.get(item.topic)
                if conn is not None:
                    yield item.stamp_ns, item.topic, part, conn, item.data
            if state.damage is not None:
                raise _PartDamageError(file, state.damage, state.good_offset, state.file_size)

    def iter_raw(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield `(topic, msgtype, stamp_ns, bytes)` as stored (CDR for rosbag2, ROS 1
        serialisation for .bag: see `kind`); `topics` overrides the filter. Nothing is typed."""
        for stamp, topic, _, conn, data in self._records(self._wanted_set(topics)):
            yield topic, conn.msgtype, stamp, data

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield `(topic, stamp_ns, msg)`, msg deserialised (ROS 1 bags: with ROS 1 fields)."""
        read = 0
        last: int | None = None
        for stamp, topic, part, conn, data in self._records(self._wanted_set(topics)):
            store = self._store_for(part, conn)
            try:
                if part.kind == 'ros1':
                    msg = store.deserialize_ros1(data, conn.msgtype)
                else:
                    msg = store.deserialize_cdr(data, conn.msgtype)
            except Exception as err:
                raise self._undecodable(part, topic, conn, stamp, err, read, last) from err
            read += 1
            last = stamp
            yield topic, stamp, msg

    def iter_ros2_cdr(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Like `iter_raw`, but always ROS 2 CDR of the Jazzy type: a ROS 1 message is
        deserialised and copied into its Jazzy type (`bag_ros1.to_jazzy`) first."""
        if self.kind != 'ros1':
            yield from self.iter_raw(topics)
            return
        read = 0
        last: int | None = None
        for stamp, topic, part, conn, data in self._records(self._wanted_set(topics)):
            store = self._store_for(part, conn)
            try:
                msg = to_jazzy(store.deserialize_ros1(data, conn.msgtype), self._jazzy)
                cdr = bytes(self._jazzy.serialize_cdr(msg, conn.msgtype))
            except BagError:
                raise
            except Exception as err:
                raise self._undecodable(part, topic, conn, stamp, err, read, last) from err
            read += 1
            last = stamp
            yield topic, conn.msgtype, stamp, cdr

    def ros2_cdr(self, topic: str, data: bytes) -> bytes:
        """ROS 2 CDR of the Jazzy type for one record `data` of `topic` from `iter_raw`
        (the bytes themselves for a rosbag2 bag). BagError if the topic is unknown."""
        if self.kind != 'ros1':
            return data
        for part in self._parts:
            for conn in part.conns:
                if conn.topic == topic:
                    store = self._store_for(part, conn)
                    msg = to_jazzy(store.deserialize_ros1(data, conn.msgtype), self._jazzy)
                    return bytes(self._jazzy.serialize_cdr(msg, conn.msgtype))
        raise BagError(f'topic {topic!r} is not in bag {self.path}', path=self.path)

    def _undecodable(self, part, topic, conn, stamp, err, read, last) -> BagDamagedError:
        return damage_error(
            part.files[0],
            f'message on topic {topic!r} ({conn.msgtype}) at {format_stamp(stamp)} does '
            f'not deserialise: {type(err).__name__}: {err}',
            read,
            last,
            None,
            None,
        )

    def __iter__(self) -> Iterator[tuple[str, int, Any]]:
        return self.messages()


def _metadata_problem(meta: Path) -> str | None:
    """Why `meta` is not rosbag2 metadata, or None when it looks like it is."""
    try:
        info = yaml.safe_load(meta.read_text(encoding='utf-8', errors='replace'))
    except yaml.YAMLError as err:
        return f'not YAML: {" ".join(str(err).split())[:200]}'
    except OSError as err:
        return f'unreadable: {err}'
    if not isinstance(info, dict) or not isinstance(info.get('rosbag2_bagfile_information'), dict):
        return 'no rosbag2_bagfile_information mapping'
    body = info['rosbag2_bagfile_information']
    missing = [k for k in ('version', 'storage_identifier') if k not in body]
    if missing:
        return f'rosbag2_bagfile_information lacks {missing}'
    return None


def open_bag(
    path: Path | str | Sequence[Path | str],
    topics: Iterable[str] | None = None,
    *,
    typestore: Typestore | None = None,
) -> BagReader:
    """`with open_bag(path, topics) as bag: for topic, stamp_ns, msg in bag: ...`"""
    return BagReader(path, topics, typestore=typestore)
