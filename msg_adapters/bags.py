"""Read recordings and write rosbag2 ones without a ROS install (rosbags + mcap, no rclpy).

Reading (`BagReader` / `open_bag`, in `msg_adapters.bag_reader`): ROS 1 `.bag` files (one or a
split set), rosbag2 directories (MCAP or sqlite3, split or not), a directory of storage files
without metadata.yaml, a bare `.mcap` and a bare `.db3`; only the topics asked for are typed
and deserialised; damaged files are salvaged up to the damage. See that module.

`BagWriter` writes a rosbag2 MCAP directory (or sqlite3 on request) via rosbags' Writer, with
message definitions embedded, zstd chunk compression and chunk CRCs, into `OUT.partial/` first and
renames it to OUT only on a clean close.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys.store import Typestore

from msg_adapters.bag_common import (
    BAG_EPOCH_NS,
    METADATA_PREFIX,
    BagDamagedError,
    BagError,
    bag_metadata,
    jazzy_typestore,
)
from msg_adapters.bag_mcap_stream import stamp_chunk_crcs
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
