"""tf2_msgs/TFMessage -> rigid transforms, and the chain between two frames (numpy, no tf2).

Each transform is ``parent -> child``: a point p_child in the child frame is
``R @ p_child + t`` in the parent frame (geometry_msgs/TransformStamped convention). ROS 1 and
ROS 2 TFMessages read the same (a ROS 1 header's ``seq`` is ignored).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msg_adapters.errors import AdapterError
from msg_adapters.fields import as_finite_float, as_str, get_field
from msg_adapters.stamps import stamp_to_ns

__all__ = [
    'Transform',
    'chain',
    'quaternion_to_matrix',
    'tf_message_transforms',
    'unit_quaternion_matrix',
]


@dataclass(frozen=True)
class Transform:
    parent: str
    child: str
    stamp_ns: int
    translation: np.ndarray  # (3,) metres, child origin in the parent frame
    rotation: np.ndarray  # (3, 3), child axes in the parent frame

    def matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.translation
        return out


def quaternion_to_matrix(x: float, y: float, z: float, w: float, label: str) -> np.ndarray:
    q = np.array([x, y, z, w], dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not abs(norm - 1.0) < 1e-3:
        raise AdapterError(f'{label}: quaternion {q.tolist()} is not of unit length ({norm:g})')
    return unit_quaternion_matrix(*(q / norm))


def unit_quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """(3, 3) rotation of a unit quaternion (the caller has checked and normalised it)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def tf_message_transforms(msg) -> list[Transform]:
    """The transforms of a TFMessage (frame names without a leading '/', as tf2 does)."""
    out = []
    for i, item in enumerate(get_field(msg, 'transforms', 'TFMessage')):
        label = f'TFMessage.transforms[{i}]'
        parent = as_str(get_field(item, 'header.frame_id', label), f'{label}.header.frame_id')
        child = as_str(get_field(item, 'child_frame_id', label), f'{label}.child_frame_id')
        t = [
            as_finite_float(get_field(item, f'transform.translation.{a}', label), label)
            for a in 'xyz'
        ]
        q = [
            as_finite_float(get_field(item, f'transform.rotation.{a}', label), label)
            for a in 'xyzw'
        ]
        out.append(
            Transform(
                parent.lstrip('/'),
                child.lstrip('/'),
                stamp_to_ns(get_field(item, 'header', label)),
                np.array(t),
                quaternion_to_matrix(*q, label=f'{label}.transform.rotation'),
            )
        )
    return out


def chain(transforms: list[Transform], source: str, target: str) -> np.ndarray:
    """4x4 pose of frame `target` in frame `source` through the tree of `transforms`.

    Walks edges both ways (tf is a tree; an edge may be used inverted). AdapterError when the
    two frames are not connected.
    """
    source, target = source.lstrip('/'), target.lstrip('/')
    edges: dict[str, list[tuple[str, np.ndarray]]] = {}
    for tr in transforms:
        m = tr.matrix()
        edges.setdefault(tr.parent, []).append((tr.child, m))
        edges.setdefault(tr.child, []).append((tr.parent, np.linalg.inv(m)))
    pose = {source: np.eye(4)}
    todo = [source]
    while todo:
        frame = todo.pop()
        for nxt, m in edges.get(frame, []):
            if nxt not in pose:
                pose[nxt] = pose[frame] @ m
                todo.append(nxt)
    if target not in pose:
        raise AdapterError(
            f'tf: no chain from {source!r} to {target!r} (frames known: {sorted(edges)})'
        )
    return pose[target]
