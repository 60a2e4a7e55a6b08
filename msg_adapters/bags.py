"""Read recordings and write rosbag2 ones without a ROS install (rosbags + mcap, no rclpy).

Reading (`BagReader` / `open_bag`, in `msg_adapters.bag_reader`): ROS 1 `.bag` files (one or a
split set), rosbag2 directories (MCAP or sqlite3, split or not), a directory of storage files
without metadata.yaml, a bare `.mcap` and a bare `.db3`; only the topics asked for are typed
and deserialised; damaged files are salvaged up to the damage. See that module.

`BagWriter` writes a rosbag2 directory the way rosbag2 Jazzy does where tools look
(`msg_adapters.bag_jazzy`): absolute topic names, ``ros_distro: jazzy``, offered QoS profiles
per topic, RIHS01 type hashes, full ``ros2msg`` definitions. MCAP (default) is written with the
`mcap` library: profile ``ros2``, zstd chunks with CRCs, channel metadata
``offered_qos_profiles`` + ``topic_type_hash``, the ``rosbag2`` metadata record; sqlite3 on
request via rosbags' Writer. It writes into `OUT.partial/` first and renames it to OUT only on a
clean close.
"""

from __future__ import annotations

import shutil
import sqlite3
from collections.abc import Mapping, Sequence
from importlib.metadata import version as package_version
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys.store import Typestore

from msg_adapters.bag_common import (
    BAG_EPOCH_NS,
    METADATA_PREFIX,
    BagDamagedError,
    BagError,
    TopicDict,
    bag_metadata,
    jazzy_typestore,
)
from msg_adapters.bag_jazzy import (
    QOS_DEFAULT,
    absolute_topic,
    bag_info,
    dump_bag_info,
    dump_qos_profiles,
    message_definition,
    qos_profile,
    type_hash,
)
from msg_adapters.bag_reader import BagReader, open_bag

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

_CHUNK_BYTES = 1 << 20


class _Topic:
    """One registered topic: its type, QoS, hash, channel and what was written to it."""

    def __init__(self, name: str, msgtype: str, qos: list[dict], rihs01: str) -> None:
        self.name, self.msgtype, self.qos, self.rihs01 = name, msgtype, qos, rihs01
        self.channel: Any = None  # MCAP channel id, or the rosbags Connection (sqlite3)
        self.count = 0


def _profiles(qos: Mapping | Sequence[Mapping] | None) -> list[dict]:
    if qos is None:
        return [dict(QOS_DEFAULT)]
    items = [qos] if isinstance(qos, Mapping) else list(qos)
    out = []
    for item in items:
        # rebuild through qos_profile so a malformed profile fails here, naming the field
        out.append(
            qos_profile(
                str(item['reliability']),
                str(item['durability']),
                int(item['depth']),
                str(item['history']),
            )
        )
    return out


def _rosbags_qos(profile: Mapping) -> Qos:
    forever = QosTime(profile['deadline']['sec'], profile['deadline']['nsec'])
    return Qos(
        QosHistory[profile['history'].upper()],
        profile['depth'],
        QosReliability[profile['reliability'].upper()],
        QosDurability[profile['durability'].upper()],
        forever,
        forever,
        QosLiveliness[profile['liveliness'].upper()],
        forever,
        bool(profile['avoid_ros_namespace_conventions']),
    )


class BagWriter:
    """Write a rosbag2 directory as rosbag2 Jazzy does; OUT appears only on a clean close.

    The bag is built in `OUT.partial/<OUT name>/` and moved to OUT on `close()`; an exception
    inside the `with` block (or `abort()`) deletes `OUT.partial`. `storage` is 'mcap' (default;
    zstd chunks unless `compression=None`, chunk CRCs) or 'sqlite3'. `custom_data` lands in
    metadata.yaml. Topics are registered on first use or with `add_topic`; names are stored
    absolute ('odom' -> '/odom'; a private '~/' name is refused). `qos` gives the offered QoS
    profiles per topic ({topic: profile or [profiles]}, see `msg_adapters.bag_jazzy`; default
    `QOS_DEFAULT`). Definitions and hashes come from the installed interface packages, else
    from `typestore` (Jazzy unless given), which also serialises rosbags messages.
    `message_counts` is keyed by the stored (absolute) names; lookups ignore a leading '/'.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        typestore: Typestore | None = None,
        storage: str = 'mcap',
        compression: str | None = 'zstd',
        custom_data: Mapping[str, str] | None = None,
        qos: Mapping[str, Mapping | Sequence[Mapping]] | None = None,
    ) -> None:
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        if storage not in ('mcap', 'sqlite3'):
            raise BagError(f"BagWriter storage must be 'mcap' or 'sqlite3', got {storage!r}")
        if compression not in (None, 'zstd'):
            raise BagError(f"BagWriter compression must be 'zstd' or None, got {compression!r}")
        self.storage = storage
        self.compression = compression
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.qos = {absolute_topic(t): _profiles(q) for t, q in (qos or {}).items()}
        self.partial_path = self.path.with_name(self.path.name + '.partial')
        self.message_counts: dict[str, int] = TopicDict()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._mcap: McapWriter | None = None
        self._stream: BinaryIO | None = None
        self._sqlite: Writer | None = None
        self._is_open = False
        self._first_ns: int | None = None
        self._last_ns = 0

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

    @property
    def _staged(self) -> Path:
        return self.partial_path / self.path.name

    @property
    def _file_name(self) -> str:
        return f'{self.path.name}.{"mcap" if self.storage == "mcap" else "db3"}'

    def open(self) -> None:
        if self._is_open:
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
        try:
            self.partial_path.mkdir(parents=True)
            if self.storage == 'mcap':
                self._staged.mkdir()
                self._stream = (self._staged / self._file_name).open('xb')
                self._mcap = McapWriter(
                    self._stream,
                    chunk_size=_CHUNK_BYTES,
                    compression=(
                        CompressionType.ZSTD if self.compression else CompressionType.NONE
                    ),
                    enable_crcs=True,
                )
                self._mcap.start(
                    profile='ros2',
                    library=f'ea_nav msg_adapters.bags, mcap {package_version("mcap")}',
                )
            else:
                writer = Writer(self._staged, version=9, storage_plugin=StoragePlugin.SQLITE3)
                for key, value in self.custom_data.items():
                    writer.set_custom_data(key, value)
                writer.open()
                self._sqlite = writer
        except Exception as err:
            self._close_stream()
            shutil.rmtree(self.partial_path, ignore_errors=True)
            raise BagError(f'cannot create bag {self.path}: {err}', path=self.path) from err
        self._is_open = True

    def _require_open(self) -> None:
        if not self._is_open:
            raise BagError(f'bag writer for {self.path} is not open: use `with BagWriter(...)`')

    def add_topic(
        self, topic: str, msgtype: str, qos: Mapping | Sequence[Mapping] | None = None
    ) -> None:
        """Register `topic` as `msgtype` ('pkg/msg/Name') offered with `qos` (a profile or a
        list; default: the writer's `qos` for the topic, else `QOS_DEFAULT`). Repeating it is
        a no-op."""
        self._require_open()
        try:
            name = absolute_topic(topic)
        except ValueError as err:
            raise BagError(str(err)) from None
        known = self._topics.get(name)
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
        try:
            profiles = _profiles(qos) if qos is not None else self.qos.get(name) or _profiles(None)
        except (KeyError, TypeError, ValueError) as err:
            raise BagError(f'offered QoS for topic {topic!r} is malformed: {err}') from None
        entry = _Topic(name, msgtype, profiles, type_hash(msgtype, self.typestore))
        text, encoding = message_definition(msgtype, self.typestore)
        if self._mcap is not None:
            schema_id = self._schemas.get(msgtype)
            if schema_id is None:
                schema_id = self._mcap.register_schema(msgtype, encoding, text.encode())
                self._schemas[msgtype] = schema_id
            entry.channel = self._mcap.register_channel(
                name,
                'cdr',
                schema_id,
                {
                    'offered_qos_profiles': dump_qos_profiles(profiles),
                    'topic_type_hash': entry.rihs01,
                },
            )
        else:
            assert self._sqlite is not None
            entry.channel = self._sqlite.add_connection(
                name,
                msgtype,
                msgdef=text,
                rihs01=entry.rihs01,
                offered_qos_profiles=[_rosbags_qos(p) for p in profiles],
            )
        self._topics[name] = entry
        self.message_counts[name] = 0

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
        self._require_open()
        entry = self._topics[absolute_topic(topic)]
        if self._mcap is not None:
            self._mcap.add_message(entry.channel, stamp_ns, data, stamp_ns)
        else:
            assert self._sqlite is not None
            self._sqlite.write(entry.channel, stamp_ns, data)
        entry.count += 1
        self.message_counts[entry.name] = entry.count
        self._first_ns = stamp_ns if self._first_ns is None else min(self._first_ns, stamp_ns)
        self._last_ns = max(self._last_ns, stamp_ns)

    def info(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping of what has been written so far."""
        count = sum(t.count for t in self._topics.values())
        first = self._first_ns if self._first_ns is not None else 0
        return bag_info(
            storage=self.storage,
            files=[(self._file_name, first, self._last_ns - first if count else 0, count)],
            topics=[(t.name, t.msgtype, t.qos, t.rihs01, t.count) for t in self._topics.values()],
            custom_data=self.custom_data,
        )

    def close(self) -> None:
        """Finish the bag (Jazzy metadata in the storage file and metadata.yaml) and move it
        from OUT.partial to OUT."""
        self._require_open()
        self._is_open = False
        info = self.info()
        try:
            if self._mcap is not None:
                self._mcap.add_metadata(
                    'rosbag2', {'serialized_metadata': dump_bag_info(info, outer=False)}
                )
                self._mcap.finish()
                self._close_stream()
            else:
                assert self._sqlite is not None
                writer, self._sqlite = self._sqlite, None
                writer.close()
                _jazzy_sqlite_metadata(self._staged / self._file_name, info)
            (self._staged / 'metadata.yaml').write_text(dump_bag_info(info, outer=True))
            self._staged.rename(self.path)
        except Exception as err:
            self._close_stream()
            shutil.rmtree(self.partial_path, ignore_errors=True)
            raise BagError(f'could not finish bag {self.path}: {err}', path=self.path) from err
        self.partial_path.rmdir()

    def _close_stream(self) -> None:
        stream, self._stream, self._mcap = self._stream, None, None
        if stream is not None:
            stream.close()

    def abort(self) -> None:
        """Drop everything written so far; OUT is not created."""
        was_open, self._is_open = self._is_open, False
        writer, self._sqlite = self._sqlite, None
        try:
            if writer is not None:
                writer.abort()
            self._close_stream()
        finally:
            if was_open:
                shutil.rmtree(self.partial_path, ignore_errors=True)


def _jazzy_sqlite_metadata(db3: Path, info: Mapping) -> None:
    """rosbags stamps its sqlite3 file 'rosbags'; store the distro and metadata as Jazzy."""
    con = sqlite3.connect(db3)
    try:
        con.execute('UPDATE schema SET ros_distro = ?', ('jazzy',))
        con.execute('UPDATE metadata SET metadata = ?', (dump_bag_info(info, outer=False),))
        con.commit()
    finally:
        con.close()
