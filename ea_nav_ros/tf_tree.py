"""A small TF tree without ROS: the transforms of ``/tf`` and ``/tf_static``, and lookups.

tf2_ros (its C++ buffer) is not on PyPI, so the node keeps its own: each child frame has one
parent (REP-105 tree: map -> odom -> base_link -> camera_link -> ...), the newest transform per
edge is kept (no interpolation: the goal and the camera mount move slowly compared with the
control period), and a dynamic edge older than the tolerance counts as missing. Static edges
(``/tf_static``) never age.

A transform ``T = (R, t)`` of ``parent -> child`` maps child coordinates into the parent frame:
``p_parent = R @ p_child + t`` (the TransformStamped convention: header.frame_id is the parent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msg_adapters.transforms import unit_quaternion_matrix

__all__ = [
    'Edge',
    'Transform',
    'TransformError',
    'TransformTree',
    'quaternion_matrix',
    'rotation_pitch_deg',
]


class TransformError(LookupError):
    """No usable transform between two frames; the message names them and says why."""


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """(3, 3) rotation of a quaternion (normalised here); ValueError if it is not finite or
    has no length."""
    q = np.array([x, y, z, w], dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f'rotation is not a quaternion: (x={x}, y={y}, z={z}, w={w})')
    return unit_quaternion_matrix(*(q / norm))


@dataclass(frozen=True)
class Transform:
    """Maps points of the source frame into the target frame: ``R @ p + t``."""

    rotation: np.ndarray  # (3, 3)
    translation: np.ndarray  # (3,) m

    @staticmethod
    def identity() -> Transform:
        return Transform(np.eye(3), np.zeros(3))

    def __matmul__(self, other: Transform) -> Transform:
        return Transform(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def inverse(self) -> Transform:
        rt = self.rotation.T
        return Transform(rt, -rt @ self.translation)

    def apply(self, point) -> np.ndarray:
        return self.rotation @ np.asarray(point, dtype=np.float64) + self.translation

    @property
    def yaw(self) -> float:
        """Heading [rad] of the source frame's x axis in the target frame's xy plane."""
        return math.atan2(self.rotation[1, 0], self.rotation[0, 0])


def rotation_pitch_deg(transform: Transform) -> float:
    """Downward pitch [deg] of a camera optical frame (z = the viewing axis) in a base frame
    (x forward, z up): positive looks down, as ``RobotProfile.camera_pitch_deg``."""
    axis = transform.rotation[:, 2]
    return math.degrees(math.atan2(-axis[2], math.hypot(axis[0], axis[1])))


@dataclass
class Edge:
    parent: str
    transform: Transform
    stamp_ns: int
    static: bool


class TransformTree:
    """Frames and their parent edges; not thread-safe (the node calls it under its lock)."""

    def __init__(self) -> None:
        self._edges: dict[str, Edge] = {}  # child -> its edge to the parent
        self.received = 0  # transforms set, static and dynamic

    def __len__(self) -> int:
        return len(self._edges)

    @property
    def frames(self) -> set[str]:
        return {*self._edges, *(edge.parent for edge in self._edges.values())}

    def set(
        self,
        parent: str,
        child: str,
        stamp_ns: int,
        translation,
        rotation_xyzw,
        static: bool,
    ) -> None:
        """Store ``parent -> child``; a dynamic one older than what is kept is ignored.
        ValueError for empty or equal frame names and non-finite values."""
        parent, child = parent.lstrip('/'), child.lstrip('/')
        if not parent or not child or parent == child:
            raise ValueError(f'transform frames must be two names, got {parent!r} -> {child!r}')
        t = np.asarray(translation, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(t)):
            raise ValueError(f'transform {parent} -> {child}: translation not finite: {t}')
        try:
            transform = Transform(quaternion_matrix(*rotation_xyzw), t)
        except ValueError as exc:
            raise ValueError(f'transform {parent} -> {child}: {exc}') from None
        old = self._edges.get(child)
        if old is not None and not static and not old.static and stamp_ns < old.stamp_ns:
            return
        self._edges[child] = Edge(parent, transform, int(stamp_ns), bool(static))
        self.received += 1

    def _chain(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges and len(chain) <= len(self._edges):
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def _to_root(self, chain: list[str], stop: str, now_ns, tolerance_s) -> Transform:
        """Transform from chain[0] into ``stop`` (an ancestor in the chain)."""
        result = Transform.identity()
        for child in chain[: chain.index(stop)]:
            edge = self._edges[child]
            if not edge.static and now_ns is not None and tolerance_s is not None:
                age_s = (now_ns - edge.stamp_ns) * 1e-9
                if age_s > tolerance_s:
                    raise TransformError(
                        f'transform {edge.parent} -> {child} is {age_s:.2f} s old '
                        f'(transform_tolerance {tolerance_s:g} s)'
                    )
            result = edge.transform @ result
        return result

    def is_ancestor(self, ancestor: str, frame: str) -> bool:
        """``ancestor`` lies on the way from ``frame`` up to its root (or is ``frame``)."""
        return ancestor.lstrip('/') in self._chain(frame.lstrip('/'))

    def can_transform(self, target: str, source: str) -> bool:
        target, source = target.lstrip('/'), source.lstrip('/')
        return target == source or bool(set(self._chain(target)) & set(self._chain(source)))

    def lookup(
        self,
        target: str,
        source: str,
        now_ns: int | None = None,
        tolerance_s: float | None = None,
    ) -> Transform:
        """The transform mapping ``source`` coordinates into ``target``; :class:`TransformError`
        naming both frames when they are not connected or an edge on the way is too old."""
        target, source = target.lstrip('/'), source.lstrip('/')
        if target == source:
            return Transform.identity()
        up_source, up_target = self._chain(source), self._chain(target)
        common = next((frame for frame in up_source if frame in up_target), None)
        if common is None:
            known = ', '.join(sorted(self.frames)) or 'none'
            raise TransformError(
                f'no transform from {source!r} to {target!r} (TF frames known: {known})'
            )
        try:
            source_to_common = self._to_root(up_source, common, now_ns, tolerance_s)
            target_to_common = self._to_root(up_target, common, now_ns, tolerance_s)
        except TransformError as exc:
            raise TransformError(
                f'no current transform from {source!r} to {target!r}: {exc}'
            ) from None
        return target_to_common.inverse() @ source_to_common
