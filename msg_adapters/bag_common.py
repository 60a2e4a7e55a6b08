"""What the bag reader and writer share: errors, the recording epoch, metadata keys, stores."""

from __future__ import annotations

from pathlib import Path

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    'BAG_EPOCH_NS',
    'METADATA_PREFIX',
    'BagDamagedError',
    'BagError',
    'TopicDict',
    'bag_metadata',
    'damage_error',
    'format_stamp',
    'jazzy_typestore',
]

# Log time of sim time 0 in the recordings this package makes (synthetic bag, recorder, demo):
# fixed, so the same command writes the same bag. 2025-06-15 15:06:40 UTC.
BAG_EPOCH_NS = 1_750_000_000_000_000_000
METADATA_PREFIX = 'ea_nav.'  # metadata.yaml custom_data keys this package writes and reads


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


class TopicDict(dict):
    """{topic: value} whose lookups ignore a leading '/': ``d['odom']`` finds ``'/odom'`` and
    the other way round, so code written for the relative names of older bags reads bags with
    the absolute names rosbag2 (and this package, now) stores. Keys stay as stored."""

    @staticmethod
    def _other(key):
        if not isinstance(key, str):
            return key
        return key[1:] if key.startswith('/') else f'/{key}'

    def __getitem__(self, key):
        if dict.__contains__(self, key) or not dict.__contains__(self, self._other(key)):
            return dict.__getitem__(self, key)
        return dict.__getitem__(self, self._other(key))

    def __contains__(self, key) -> bool:
        return dict.__contains__(self, key) or dict.__contains__(self, self._other(key))

    def get(self, key, default=None):
        return self[key] if key in self else default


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


def format_stamp(stamp_ns: int | None) -> str:
    if stamp_ns is None:
        return 'none'
    return f'{stamp_ns // 1_000_000_000}.{stamp_ns % 1_000_000_000:09d} s ({stamp_ns} ns)'


def damage_error(
    path: Path, what: str, read: int, last: int | None, offset: int | None, size: int | None
) -> BagDamagedError:
    where = ''
    if offset is not None:
        where = f' at byte {offset}' + (f' of {size}' if size is not None else '')
    text = (
        f'bag file {path} is damaged{where}: {what}; {read} message(s) were read before it, '
        f'last good stamp {format_stamp(last)}'
    )
    return BagDamagedError(
        text, path=path, messages_read=read, last_stamp_ns=last, byte_offset=offset
    )
