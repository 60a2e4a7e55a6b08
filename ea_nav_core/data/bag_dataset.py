"""Training records from recordings, held in memory: the streaming loader, then copied to RAM.

`load_bag_record` reads one bag with ``bag_stream.stream_bag_record`` (the one implementation
of topic roles, decoding, the camera mount and the resampling onto the ``dt_s`` grid; see that
module) into a temporary cache, copies the frames into memory and removes the cache. Use it for
small bags and tests; training on real bags streams (``bag_stream.records_from_config``).

Topics: the node's names (docs/DESIGN.md; a leading '/' in the bag is fine), or ``topics``
(role -> topic, ``msg_adapters.bag_topics``). A bag has no goal, so every sample's goal is a
hindsight goal. Embodiment: a robot preset name (``turtlebot4``, ``go2``, ...; it also gives
the camera mount when the bag has no ``/tf_static``) or ``L,W,H,P_max`` metres (the mount then
comes from ``/tf_static`` or from ``camera_height_m`` / ``camera_pitch_rad``).
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ea_nav_core.data.bag_stream import BagSource, parse_embodiment_spec, stream_bag_record
from ea_nav_core.data.records import EpisodeRecord
from msg_adapters import topics as names

__all__ = ['BAG_TOPICS', 'load_bag_record', 'load_bag_records', 'parse_embodiment_spec']

BAG_TOPICS = {
    'rgb': names.TOPIC_RGB,
    'rgb_compressed': names.TOPIC_RGB_COMPRESSED,
    'depth': names.TOPIC_DEPTH,
    'info': names.TOPIC_CAMERA_INFO,
    'odom': names.TOPIC_ODOM,
}


def load_bag_record(
    path: str | Path,
    embodiment: str,
    image_size: int = 64,
    dt_s: float = 0.1,
    camera_height_m: float | None = None,
    camera_pitch_rad: float | None = None,
    category: str = 'bag',
    max_frame_age_s: float = 0.5,
    topics: Mapping[str, str] | None = None,
) -> EpisodeRecord:
    """One bag as an in-memory EpisodeRecord (see the module docstring). A mount given as
    ``camera_height_m`` and ``camera_pitch_rad`` wins over ``/tf_static`` and the preset's."""
    if (camera_height_m is None) != (camera_pitch_rad is None):
        raise ValueError(f'bag {path}: give both camera_height_m and camera_pitch_rad, or neither')
    mount = 'tf'
    if camera_height_m is not None:
        mount = f'{camera_height_m!r},{math.degrees(camera_pitch_rad)!r}'
    source = BagSource(str(path), embodiment, dict(topics or {}), mount, None, category)
    with tempfile.TemporaryDirectory(prefix='ea_nav_bag_') as cache:
        rec = stream_bag_record(
            source, cache, image_size=image_size, dt_s=dt_s, max_frame_age_s=max_frame_age_s
        )
        # copy the memory-mapped frames into RAM before the cache goes
        return replace(rec, rgb=np.array(rec.rgb), depth=np.array(rec.depth))


def load_bag_records(
    paths: Sequence[str | Path],
    embodiments: Sequence[str],
    category: str = '',
    image_size: int = 64,
    dt_s: float = 0.1,
) -> list[EpisodeRecord]:
    """One record per bag; ``embodiments`` has one spec per bag, or one for all."""
    if len(embodiments) == 1:
        embodiments = list(embodiments) * len(paths)
    if len(embodiments) != len(paths):
        raise ValueError(
            f'--bag-embodiment needs one value per bag or one for all: '
            f'{len(paths)} bags, {len(embodiments)} embodiments'
        )
    return [
        load_bag_record(p, e, image_size=image_size, dt_s=dt_s, category=category or 'bag')
        for p, e in zip(paths, embodiments, strict=True)
    ]
