"""Depth guard: a geometric check of each command against what the depth camera has seen.

The learned heads judge risk from images; this guard judges the command from geometry, so a
wrong prediction cannot drive the body into an obstacle the camera saw. It is the last step of a
control tick, after ``ea_nav_core.control.decide`` (node and evaluation alike); no ROS, no torch.

Memory. Each depth frame is back-projected with the camera intrinsics and mount
(``pointcloud.depth_to_points`` / ``camera_to_base``, every ``stride``-th pixel, up to
``max_range_m``); the points whose height is in (P_max + ``floor_margin_m``, H] of the body are
obstacles (``geometry.obstacle_mask``'s band, lifted by a margin so that depth noise on a flat
floor is not an obstacle). They go into a map in the odometry frame with one point per
``resolution_m`` cell (the newest sighting wins its cell, with its height). A cell farther than
``memory_radius_m`` from the body is forgotten. With ``view_memory`` (the default) a cell is also
forgotten when a depth frame sees through it: it projects into the image, and the smallest valid
depth in the 3 x 3 pixels about it lies more than ``clear_tolerance_m`` beyond it (no return, or
something in front, clears nothing). A cell out of view is kept however long ago it was seen. So
an obstacle that has left the field of view beside the body still counts (the measured
failures: bodies sliding along a wall they no longer see, a Go2's rear swinging into it while
turning in place, a body that dithered in front of an obstacle for longer than a short memory
held it), and one that has gone (a person who walked off) is forgotten once the camera looks
there again. Without ``view_memory`` (stops 19-20) every cell is forgotten ``memory_s`` after
its last sighting, in view or not; traced failure of that rule: a body twice the TurtleBot 4's
size stood in a gap it did not fit, dithering for over 15 s with the gap's edge beside its front
corner, out of view; the edge was forgotten and the guard let it drive into it.

Check. A command (v, w) is followed as a unicycle arc for the distance the body needs to stop
from v (``latency_s`` x v + v^2 / (2 ``decel_m_s2``)) plus ``margin_m``, or, with v = 0, through
the turn of ``turn_check_s`` x w; the footprint (the embodiment's length x width about the base
origin) is swept along it, the start pose left out. With ``track_velocity`` (the default) the
sweep starts from the body's present velocity instead of from the command: the guard keeps an
estimate of it (each command it sent, reached within the acceleration limits ``decel_m_s2`` and
``angular_decel_rad_s2`` over the time between ticks), the command is approached from there
within the same limits for ``latency_s`` (a turn in place: ``turn_check_s``), and then the body
brakes to rest; plus ``margin_m`` ahead when it drives. The measured failure this closes: a
body twice the TurtleBot 4's footprint at the posts of a narrow gap, turning right at 1.9 rad/s,
was sent a left turn that the at-rest check called safe; it kept turning right while it
decelerated (0.56 rad at 3.2 rad/s^2) and its corner hit the post.

The command is unsafe when the smallest clearance along the sweep is under ``margin_m``; once
the body is already inside the margin, a command must gain ``escape_gain_m`` of clearance along
its sweep (so it can back off an obstacle it is close to, but not creep along or into it: the
measured failure of a 'no closer than now' rule, where each tick's small move shaved off a few
millimetres until contact).

Fallback. An unsafe command is replaced by the first safe one of: v scaled by 0.5 and 0.25; a
turn in place at max(|w|, ``turn_rate_rad_s``) to the side of w, or, with ``keep_turn_side``
(the default) when the tick before also turned in place, to that turn's side; the same turn the
other way; backing off straight at ``reverse_m_s`` (when it is > 0; checked against the
remembered points like any move, though the camera does not see behind); (0, 0). Without
``keep_turn_side`` the side followed w and the velocity estimate and flipped from tick to tick
(traced in the gap world: the body swung +-0.02 rad where it stood for tens of seconds; in
front of a wall it rocked at one angle, where with it the body sweeps to one side until that
side is blocked, then to the other). The turn is never slower than
``turn_rate_rad_s``: a plan pushing straight at a wall has w near 0, and a (0, ~0) fallback held
bodies still in front of it until they timed out (measured in the gap worlds: the Go2's success
fell from 44 to 20-24 % with a (0, w) fallback, 32 % with this one). Reversing is off by
default: on the same 25 Go2 gap worlds it gave 28 % success against 32 % without (no gain within
the noise), and it drives into space the camera has not seen. ``check`` returns the command
and, when it changed, why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ea_nav_core.control import ControlDecision, guarded
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.frames import base_to_odom, integrate_unicycle, odom_to_base, wrap_angle
from ea_nav_core.geometry import pose_clearance
from ea_nav_core.pointcloud import CameraMount, base_to_camera, camera_to_base, depth_to_points

__all__ = [
    'DEFAULT_GUARD_MARGIN_M',
    'GuardConfig',
    'DepthGuard',
    'GuardResult',
    'arc_poses',
    'guard_config',
    'motion_poses',
]

DEFAULT_GUARD_MARGIN_M = 0.05  # the node's depth_guard_margin; gaps leave 0.055 m a side or more

_SPEED_STEPS = (0.5, 0.25)  # fractions of v tried before a turn in place
_EPS = 1e-9


@dataclass(frozen=True)
class GuardConfig:
    """The guard's settings (module docstring); metres, seconds, m/s^2."""

    margin_m: float = DEFAULT_GUARD_MARGIN_M  # clearance the sweep must keep
    decel_m_s2: float = 1.0  # braking the stop distance assumes
    latency_s: float = 0.2  # command to motion (one tick and the drive's own delay)
    turn_check_s: float = 0.3  # a turn in place is checked this far ahead
    # forget a cell when a depth frame sees through it; keep cells out of view (module
    # docstring). False: forget every cell memory_s after its last sighting (stops 19-20)
    view_memory: bool = True
    clear_tolerance_m: float = 0.1  # a ray must reach this far beyond a cell to clear it
    # the fallback's turn in place keeps to the side it turned last tick (module docstring)
    keep_turn_side: bool = True
    memory_s: float = 15.0  # without view_memory: a cell not seen again for this long is forgotten
    memory_radius_m: float = 3.0  # cells farther than this from the body are forgotten
    max_range_m: float = 3.0  # depth beyond this is not used
    floor_margin_m: float = 0.03  # points within P_max + this of the floor are floor
    resolution_m: float = 0.02  # one remembered point per cell
    stride: int = 1  # every stride-th depth pixel
    step_m: float = 0.04  # spacing of the swept poses along the arc
    escape_gain_m: float = 0.005  # inside the margin, a move must gain this much clearance
    turn_rate_rad_s: float = 0.75  # the slowest turn in place the fallback sends
    reverse_m_s: float = 0.0  # the fallback's back-off speed; 0: never reverse (see above)
    angular_decel_rad_s2: float = 3.0  # the body's angular acceleration limit (track_velocity)
    # sweep from the estimated present velocity (module docstring); False: every sweep starts
    # at rest with the command reached at once (the first guard, stop 19)
    track_velocity: bool = True
    motion_dt_s: float = 0.02  # integration step of the velocity-tracking sweep

    def __post_init__(self) -> None:
        for name in (
            'margin_m',
            'decel_m_s2',
            'latency_s',
            'turn_check_s',
            'clear_tolerance_m',
            'memory_s',
            'memory_radius_m',
            'max_range_m',
            'floor_margin_m',
            'resolution_m',
            'step_m',
            'escape_gain_m',
            'turn_rate_rad_s',
            'reverse_m_s',
            'angular_decel_rad_s2',
            'motion_dt_s',
        ):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0:
                raise ValueError(f'GuardConfig.{name} must be finite and >= 0, got {value!r}')
        for name in (
            'decel_m_s2',
            'max_range_m',
            'resolution_m',
            'step_m',
            'angular_decel_rad_s2',
            'motion_dt_s',
        ):
            if float(getattr(self, name)) <= 0:
                raise ValueError(f'GuardConfig.{name} must be > 0')
        if int(self.stride) < 1:
            raise ValueError(f'GuardConfig.stride must be >= 1, got {self.stride!r}')


def guard_config(profile, **changes) -> GuardConfig:
    """The guard's settings for a robot profile (``embodiment.RobotProfile``): its braking and
    angular acceleration, and the stop turn's rate (half ``max_angular_speed``, as
    ``ea_nav_core.policy``'s stop turn); ``changes`` override fields."""
    values = {
        'decel_m_s2': profile.max_linear_accel,
        'angular_decel_rad_s2': profile.max_angular_accel,
        'turn_rate_rad_s': 0.5 * profile.max_angular_speed,
    }
    values.update(changes)
    return GuardConfig(**values)


@dataclass(frozen=True)
class GuardResult:
    cmd: tuple[float, float]  # the command to send
    changed: bool  # the guard replaced the command
    clearance_m: float  # smallest clearance along the sent command's sweep (inf: no points)
    reason: str  # why it changed ('' when it did not)


def arc_poses(v: float, w: float, length_m: float, step_m: float) -> np.ndarray:
    """(N, 3) poses (x, y, yaw) of the unicycle arc from the origin with the curvature w / v,
    every ``step_m`` along it up to ``length_m`` (the start included); v < 0 drives backwards."""
    n = max(1, int(math.ceil(length_m / step_m)))
    s = np.linspace(0.0, length_m, n + 1) * (1.0 if v >= 0 else -1.0)
    k = w / v if abs(v) > _EPS else 0.0
    yaw = k * s
    if abs(k) < 1e-6:
        return np.stack([s, np.zeros_like(s), yaw], axis=1)
    return np.stack([np.sin(yaw) / k, (1.0 - np.cos(yaw)) / k, yaw], axis=1)


def _turn_poses(angle_rad: float, step_rad: float = math.radians(3.0)) -> np.ndarray:
    n = max(1, int(math.ceil(abs(angle_rad) / step_rad)))
    yaw = np.linspace(0.0, angle_rad, n + 1)
    return np.stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw], axis=1)


def _approach(value: float, target: float, step: float) -> float:
    return min(max(target, value - step), value + step)


def motion_poses(v0: float, w0: float, v: float, w: float, hold_s: float, cfg: GuardConfig):
    """(N, 3) poses (x, y, yaw) from the origin of a body moving at (v0, w0) that is sent (v, w)
    for ``hold_s`` and then brakes to rest, each velocity changing within the config's
    acceleration limits per ``motion_dt_s``; a pose is kept every ``step_m`` of travel or 3 deg
    of turn (the start and the last included), and one ``margin_m`` ahead of the last when
    the body drives (v != 0)."""
    dt = cfg.motion_dt_s
    dv, dw = cfg.decel_m_s2 * dt, cfg.angular_decel_rad_s2 * dt
    step_rad = math.radians(3.0)
    x = y = yaw = 0.0
    cv, cw = float(v0), float(w0)
    kept = [(0.0, 0.0, 0.0)]
    t = 0.0
    # phase 1 for hold_s, then braking until at rest (bounded: each step brings both nearer)
    max_steps = (
        int(math.ceil(hold_s / dt))
        + int(math.ceil((abs(cv) + abs(v)) / dv + (abs(cw) + abs(w)) / dw))
        + 2
    )
    for _ in range(max_steps):
        holding = t < hold_s - 1e-12
        tv, tw = (v, w) if holding else (0.0, 0.0)
        cv, cw = _approach(cv, tv, dv), _approach(cw, tw, dw)
        if not holding and abs(cv) <= _EPS and abs(cw) <= _EPS:
            break
        x, y, yaw = integrate_unicycle(x, y, yaw, cv, cw, dt)
        t += dt
        lx, ly, lyaw = kept[-1]
        if math.hypot(x - lx, y - ly) >= cfg.step_m or abs(wrap_angle(yaw - lyaw)) >= step_rad:
            kept.append((x, y, yaw))
    if kept[-1] != (x, y, yaw):
        kept.append((x, y, yaw))
    if abs(v) > _EPS:
        sign = 1.0 if v > 0 else -1.0
        kept.append(
            (x + sign * cfg.margin_m * math.cos(yaw), y + sign * cfg.margin_m * math.sin(yaw), yaw)
        )
    return np.array(kept, np.float64)


class DepthGuard:
    """Remembers obstacle points from depth frames and checks commands against them."""

    def __init__(
        self,
        embodiment: Embodiment,
        K,
        mount: CameraMount,
        config: GuardConfig | None = None,
    ):
        self.embodiment = embodiment
        self.K = np.asarray(K, np.float64)
        self.mount = mount
        self.config = config or GuardConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every remembered point."""
        self._xy = np.zeros((0, 2))  # remembered points, odom frame, one per cell
        self._z = np.zeros(0)  # their heights above the ground, m
        self._keys = np.zeros(0, np.int64)  # their cells
        self._seen = np.zeros(0)  # the stamp each cell was last seen at, s
        self._last_stamp: float | None = None  # of the last depth frame added
        self.velocity = (0.0, 0.0)  # the body's estimated present (v, w) (track_velocity)
        self._sent = (0.0, 0.0)  # the command the last apply sent
        self._sent_stamp: float | None = None
        self._turn_side = 0.0  # the side of the fallback's turn in place last tick (0: none)

    def set_embodiment(self, embodiment: Embodiment) -> None:
        """A new body: the remembered points were filtered for the old one, so forget them."""
        if embodiment != self.embodiment:
            self.embodiment = embodiment
            self.reset()

    def add_depth(self, depth_m, odom_pose, stamp_s: float) -> int:
        """Remember the obstacle points of one depth frame (H, W) m, NaN invalid, taken at
        ``odom_pose`` (x, y, yaw) at ``stamp_s``; returns how many cells it saw."""
        cfg, e = self.config, self.embodiment
        stamp_s = float(stamp_s)
        if self._last_stamp is not None and stamp_s < self._last_stamp:
            self.reset()  # time went backwards (bag loop, simulator reset)
        self._last_stamp = stamp_s
        pts = camera_to_base(
            depth_to_points(depth_m, self.K, stride=int(cfg.stride), max_depth_m=cfg.max_range_m),
            self.mount,
        )
        z = pts[:, 2]
        keep = (z > e.max_traversable_height + cfg.floor_margin_m) & (z <= e.height)
        new = base_to_odom(pts[keep, :2], odom_pose) if keep.any() else np.zeros((0, 2))
        new_keys = self._cells(new)
        old = slice(None)
        if cfg.view_memory and len(self._xy):
            old = ~self._seen_through(depth_m, odom_pose)
        xy = np.concatenate([new, self._xy[old]])  # new points first: they win their cell
        zs = np.concatenate([z[keep], self._z[old]])
        keys = np.concatenate([new_keys, self._keys[old]])
        seen = np.concatenate([np.full(len(new), stamp_s), self._seen[old]])
        _, first = np.unique(keys, return_index=True)
        xy, zs, keys, seen = xy[first], zs[first], keys[first], seen[first]
        kept = np.hypot(xy[:, 0] - odom_pose[0], xy[:, 1] - odom_pose[1]) <= cfg.memory_radius_m
        if not cfg.view_memory:
            kept &= seen >= stamp_s - cfg.memory_s
        self._xy, self._z, self._keys, self._seen = xy[kept], zs[kept], keys[kept], seen[kept]
        return int(len(np.unique(new_keys)))

    def _seen_through(self, depth_m, odom_pose) -> np.ndarray:
        """(M,) bool over the remembered cells: this frame's depth reaches more than
        ``clear_tolerance_m`` beyond the cell at all 3 x 3 pixels about its projection."""
        cfg, s = self.config, int(self.config.stride)
        depth = np.asarray(depth_m, np.float64)[::s, ::s]
        depth = np.where(np.isfinite(depth) & (depth > 0.0), depth, 0.0)  # no return: 0
        rows, cols = depth.shape
        padded = np.pad(depth, 1, mode='edge')  # the border pixels stand for themselves
        across = np.minimum(np.minimum(padded[:-2], padded[1:-1]), padded[2:])  # 3 x 3 min,
        nearest = np.minimum(np.minimum(across[:, :-2], across[:, 1:-1]), across[:, 2:])
        base = np.column_stack([odom_to_base(self._xy, odom_pose), self._z])
        cam = base_to_camera(base, self.mount)
        zc = cam[:, 2]
        ahead = zc > 0.05
        safe_z = np.where(ahead, zc, 1.0)
        col = np.rint((self.K[0, 0] * cam[:, 0] / safe_z + self.K[0, 2]) / s)
        row = np.rint((self.K[1, 1] * cam[:, 1] / safe_z + self.K[1, 2]) / s)
        inside = ahead & (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        reach = np.zeros(len(zc))
        reach[inside] = nearest[row[inside].astype(int), col[inside].astype(int)]
        return inside & (reach > zc + cfg.clear_tolerance_m)

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        c = np.floor(np.asarray(xy) / self.config.resolution_m).astype(np.int64)
        return (c[:, 0] << 32) ^ (c[:, 1] & 0xFFFFFFFF)

    def points_base(self, odom_pose) -> np.ndarray:
        """(M, 2) remembered obstacle points in the base frame of ``odom_pose``."""
        if len(self._xy) == 0:
            return np.zeros((0, 2))
        return odom_to_base(self._xy, odom_pose)

    def apply(
        self,
        decision: ControlDecision,
        depth_m,
        odom_pose,
        stamp_s: float,
        *,
        frame_pose=None,
        now_s: float | None = None,
    ):
        """One control tick, the same for the node and the evaluation: remember the depth frame
        taken at ``stamp_s`` (once per stamp), then ``control.guarded`` on ``check`` of the
        decision's command from ``odom_pose``. Returns the decision to send.

        ``frame_pose``: the odometry pose when the frame was taken (None: ``odom_pose``, as in
        the simulator, which renders at the body's pose); ``now_s``: the time the command goes
        out, which the velocity estimate advances on (None: ``stamp_s``). The node passes both:
        its depth frames are older than its odometry and do not arrive in step with its ticks."""
        stamp_s = float(stamp_s)
        if depth_m is not None and stamp_s != self._last_stamp:
            self.add_depth(depth_m, odom_pose if frame_pose is None else frame_pose, stamp_s)
        now_s = stamp_s if now_s is None else float(now_s)
        self._advance_velocity(now_s)
        side = self._turn_side if self.config.keep_turn_side else 0.0
        result = self.check(decision.cmd, odom_pose, side)
        v, w = float(result.cmd[0]), float(result.cmd[1])
        turned = result.changed and abs(v) <= _EPS and abs(w) > _EPS
        self._turn_side = math.copysign(1.0, w) if turned else 0.0
        self._sent, self._sent_stamp = (v, w), now_s
        return guarded(decision, result)

    def _advance_velocity(self, stamp_s: float) -> None:
        """The velocity estimate at ``stamp_s``: the last sent command approached within the
        acceleration limits since it was sent (reset when time goes backwards)."""
        if self._sent_stamp is None or stamp_s < self._sent_stamp:
            self.velocity, self._sent_stamp = (0.0, 0.0), stamp_s
            return
        dt = stamp_s - self._sent_stamp
        cfg = self.config
        v, w = self.velocity
        self.velocity = (
            _approach(v, self._sent[0], cfg.decel_m_s2 * dt),
            _approach(w, self._sent[1], cfg.angular_decel_rad_s2 * dt),
        )

    def _sweep_clearance(self, pts: np.ndarray, poses: np.ndarray) -> float:
        e = self.embodiment
        return float(pose_clearance(pts, poses, e.length / 2.0, e.width / 2.0).min())

    def _poses_for(self, v: float, w: float) -> np.ndarray:
        cfg = self.config
        if cfg.track_velocity:
            hold = cfg.latency_s if abs(v) > _EPS else max(cfg.latency_s, cfg.turn_check_s)
            return motion_poses(*self.velocity, v, w, hold, cfg)
        if abs(v) > _EPS:
            speed = abs(v)
            length = cfg.latency_s * speed + speed * speed / (2.0 * cfg.decel_m_s2)
            return arc_poses(v, w, length + cfg.margin_m, cfg.step_m)
        return _turn_poses(w * cfg.turn_check_s)

    def check(self, cmd, odom_pose, turn_side: float = 0.0) -> GuardResult:
        """The command to send instead of ``cmd`` (v, w) at ``odom_pose`` (module docstring);
        ``turn_side`` (+1 left, -1 right, 0 the side of w): the fallback's first turn."""
        v, w = float(cmd[0]), float(cmd[1])
        pts = self.points_base(odom_pose)
        if len(pts) == 0 or (abs(v) <= _EPS and abs(w) <= _EPS):
            return GuardResult((v, w), False, math.inf, '')
        e = self.embodiment
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) < e.length + 3.0]  # a cheap crop
        if len(pts) == 0:
            return GuardResult((v, w), False, math.inf, '')
        now = self._sweep_clearance(pts, np.zeros((1, 3)))
        margin = self.config.margin_m
        limit = margin if now >= margin else now + self.config.escape_gain_m
        candidates = [(v, w)]
        if abs(v) > _EPS:
            candidates += [(v * f, w) for f in _SPEED_STEPS]
        side = math.copysign(1.0, turn_side) if turn_side else (1.0 if w >= 0 else -1.0)
        turn = max(abs(w), self.config.turn_rate_rad_s)
        candidates += [(0.0, side * turn), (0.0, -side * turn)]
        if self.config.reverse_m_s > 0 and v >= 0:
            candidates.append((-self.config.reverse_m_s, 0.0))
        for i, (cv, cw) in enumerate(candidates):
            clearance = self._sweep_clearance(pts, self._poses_for(cv, cw)[1:])
            if clearance >= limit:
                if i == 0:
                    return GuardResult((v, w), False, clearance, '')
                return GuardResult(
                    (cv, cw),
                    True,
                    clearance,
                    f'depth guard: ({v:+.2f} m/s, {w:+.2f} rad/s) would come within '
                    f'{self.config.margin_m:.2f} m of an obstacle seen in depth; sent '
                    f'({cv:+.2f}, {cw:+.2f})',
                )
        return GuardResult(
            (0.0, 0.0),
            True,
            now,
            f'depth guard: every move from ({v:+.2f} m/s, {w:+.2f} rad/s) comes within '
            f'{self.config.margin_m:.2f} m of an obstacle seen in depth; stopped',
        )
