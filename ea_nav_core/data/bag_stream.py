"""Fine-tuning records from your own bags, streamed from disk with bounded memory.

One `BagSource` per bag says which topic plays which role (``msg_adapters.bag_topics``: flags
``role=/topic`` or a YAML ``topics:`` map; RGB raw or compressed, depth raw or
``compressedDepth``), the body (a preset name or ``L,W,H,P_max`` metres) and the camera mount:
``tf`` (the default: from the bag's ``/tf_static``, the chain from the base frame to the RGB
image's ``frame_id``) or ``H,PITCH_DEG[,FORWARD]`` (camera height above the ground [m], pitch
down [deg], optical centre ahead of the base centre [m]). A preset body without a mount flag or
``/tf_static`` uses the preset's mount. Intrinsics come from the camera-info topic or from
``intrinsics`` (fx, fy, cx, cy in pixels of the recorded image).

Mount from tf: the base frame is ``base_footprint`` when the tree has it (on the ground), else
``base_link`` (taken to be on the ground: decision, documented; give the mount as flags when
your base_link is not). The camera's forward axis is z for an ``*optical*`` frame (REP-103
optical convention), x otherwise.

Streaming (`stream_bag_record`): one pass over the bag in log-time order. Each frame is decoded,
resized to ``image_size`` and appended to a file in ``cache_dir``; only stamps and 2-D poses
stay in RAM. After the pass the grid frames are gathered chunk by chunk into ``.npy`` files that
the record maps read-only (``np.load(mmap_mode='r')``). Memory bound, independent of the bag's
length: one decoded message at full resolution (plus the reader's current MCAP chunk, about
1 MiB, or ROS 1 chunk), one resized frame, ``GATHER_CHUNK`` resized frames while gathering, and
24 bytes per RGB, depth and odometry message for stamps and poses (a 1-hour bag at 30 fps:
about 8 MB).

Resampling onto the ``dt_s`` grid (this is the one implementation; ``bag_dataset``'s in-memory
loader calls it): from the first instant every stream has a message to the last odometry
message, the latest RGB and depth frame not newer than each grid time (header stamps), the
odometry pose interpolated linearly (yaw on the circle); a frame older than ``max_frame_age_s``
ends the usable span, since a camera gap would teach stale input. Images are resized to
``image_size`` (depth nearest-neighbour, so invalid pixels stay NaN) and K is scaled.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment

__all__ = [
    'GATHER_CHUNK',
    'BagPlan',
    'BagSource',
    'parse_embodiment_spec',
    'parse_mount',
    'plan_bag',
    'stream_bag_record',
]

GATHER_CHUNK = 256  # grid frames copied at a time from the source files to the record
_ROLES_USED = ('rgb', 'rgb_compressed', 'depth', 'info', 'odom', 'tf_static')


def parse_embodiment_spec(spec: str) -> tuple[Embodiment, float | None, float | None]:
    """'go2' -> (body, camera height m, camera pitch rad); 'L,W,H,P' -> (body, None, None)."""
    spec = spec.strip()
    if spec in ROBOT_PROFILES:
        prof = ROBOT_PROFILES[spec]
        return prof.embodiment, prof.camera_height, float(np.deg2rad(prof.camera_pitch_deg))
    try:
        values = [float(v) for v in spec.split(',')]
    except ValueError:
        values = []
    if len(values) != 4:
        raise ValueError(
            f'bag embodiment {spec!r} is neither a robot preset '
            f'{sorted(ROBOT_PROFILES)} nor four numbers L,W,H,P_max in metres'
        )
    return Embodiment(*values), None, None


def _interp_pose(times: np.ndarray, poses: np.ndarray, grid: np.ndarray) -> np.ndarray:
    x = np.interp(grid, times, poses[:, 0])
    y = np.interp(grid, times, poses[:, 1])
    yaw = np.interp(grid, times, np.unwrap(poses[:, 2]))
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    return np.stack([x, y, yaw], axis=1).astype(np.float32)


def parse_mount(spec: str | None) -> tuple[float, float, float] | str | None:
    """'tf' | 'H,PITCH_DEG[,FORWARD]' -> 'tf' | (height m, pitch rad, forward m); None: None."""
    if spec is None or str(spec).strip() in ('', 'tf'):
        return None if spec is None else 'tf'
    try:
        values = [float(v) for v in str(spec).split(',')]
    except ValueError:
        values = []
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values) or values[0] <= 0:
        raise ValueError(
            f"camera mount {spec!r} is neither 'tf' nor H,PITCH_DEG[,FORWARD] "
            '(height > 0 m above the ground, pitch down in degrees, forward m)'
        )
    forward = values[2] if len(values) == 3 else 0.0
    return values[0], math.radians(values[1]), forward


@dataclass
class BagSource:
    """One bag and how to read it (see the module docstring)."""

    path: str
    embodiment: str = 'turtlebot4'
    topics: dict[str, str] = field(default_factory=dict)  # role -> topic overrides
    mount: str = 'tf'  # 'tf' or 'H,PITCH_DEG[,FORWARD]'
    intrinsics: tuple[float, float, float, float] | None = None  # fx, fy, cx, cy [px]
    category: str = 'bag'


@dataclass
class BagPlan:
    """What a bag offers for training (the dry-run's report); from log times, no decoding."""

    path: str
    kind: str
    roles: dict[str, str]
    problems: list[str]
    rates_hz: dict[str, float]
    counts: dict[str, int]
    duration_s: float
    usable_frames: int
    warnings: list[str]

    def lines(self) -> list[str]:
        out = [f'{self.path} ({self.kind}, {self.duration_s:.1f} s)']
        for role in _ROLES_USED:
            topic = self.roles.get(role)
            if topic is not None:
                out.append(
                    f'  {role:15s} {topic}  {self.counts.get(topic, 0)} msgs, '
                    f'{self.rates_hz.get(topic, 0.0):.1f} Hz'
                )
        out.append(f'  usable frames at the training grid: {self.usable_frames}')
        out += [f'  PROBLEM: {p}' for p in self.problems]
        out += [f'  warning: {w}' for w in self.warnings]
        return out


def _roles(bag_types: dict[str, str], source: BagSource) -> tuple[dict[str, str], list[str]]:
    from msg_adapters.bag_topics import resolve_roles

    roles, problems = resolve_roles(bag_types, source.topics)
    if 'rgb' not in roles and 'rgb_compressed' not in roles:
        problems.append('no RGB topic (give rgb=/your/image topic)')
    if 'depth' not in roles:
        problems.append('no depth topic (give depth=/your/depth topic; compressedDepth is fine)')
    if 'odom' not in roles:
        problems.append('no odometry topic (give odom=/your/odom)')
    if 'info' not in roles and source.intrinsics is None:
        problems.append('no camera-info topic and no intrinsics given (info=... or fx,fy,cx,cy)')
    if source.mount == 'tf' and 'tf_static' not in roles:
        _, preset_h, _ = parse_embodiment_spec(source.embodiment)
        if preset_h is None:
            problems.append('mount tf but the bag has no /tf_static; give H,PITCH_DEG')
    return roles, problems


def _grid_count(rgb_t, depth_t, odom_t, dt_s: float, max_age_s: float) -> int:
    if min(len(rgb_t), len(depth_t), len(odom_t)) < 2:
        return 0
    rgb_t, depth_t, odom_t = (np.sort(np.asarray(v, np.int64)) for v in (rgb_t, depth_t, odom_t))
    t0 = max(rgb_t[0], depth_t[0], odom_t[0])
    grid = np.arange(t0, odom_t[-1] + 1, int(round(dt_s * 1e9)), dtype=np.int64)
    ri = np.searchsorted(rgb_t, grid, side='right') - 1
    di = np.searchsorted(depth_t, grid, side='right') - 1
    age = np.maximum(grid - rgb_t[ri], grid - depth_t[di])
    stale = np.nonzero(age > max_age_s * 1e9)[0]
    return int(stale[0]) if len(stale) else len(grid)


def plan_bag(source: BagSource, dt_s: float = 0.1, max_frame_age_s: float = 0.5) -> BagPlan:
    """The dry-run: topics, rates, duration and usable frames, from log times (nothing typed)."""
    from msg_adapters.bags import open_bag

    with open_bag(source.path) as bag:
        types, counts = dict(bag.topics), dict(bag.message_counts)
        roles, problems = _roles(types, source)
        stamps: dict[str, list[int]] = {t: [] for t in roles.values()}
        for topic, _, stamp, _ in bag.iter_raw(list(stamps)):
            stamps[topic].append(stamp)
        span = 0.0 if bag.start_ns is None else (bag.end_ns - bag.start_ns) / 1e9
        kind, warnings = bag.kind, list(bag.warnings)
    rates = {}
    for topic, ts in stamps.items():
        rates[topic] = (len(ts) - 1) / ((ts[-1] - ts[0]) / 1e9) if len(ts) > 1 else 0.0
    rgb = roles.get('rgb', roles.get('rgb_compressed'))
    usable = _grid_count(
        stamps.get(rgb, []),
        stamps.get(roles.get('depth'), []),
        stamps.get(roles.get('odom'), []),
        dt_s,
        max_frame_age_s,
    )
    return BagPlan(str(source.path), kind, roles, problems, rates, counts, span, usable, warnings)


class _Appender:
    """Frames appended to a raw file; `array()` maps them read-only."""

    def __init__(self, path: Path, dtype, shape: tuple[int, ...]) -> None:
        self.path, self.dtype, self.shape = path, np.dtype(dtype), shape
        self.count = 0
        self._file = path.open('wb')

    def add(self, frame: np.ndarray) -> None:
        self._file.write(np.ascontiguousarray(frame, dtype=self.dtype).tobytes())
        self.count += 1

    def array(self) -> np.ndarray:
        self._file.close()
        if self.count == 0:
            return np.zeros((0, *self.shape), self.dtype)
        return np.memmap(self.path, dtype=self.dtype, mode='r', shape=(self.count, *self.shape))


def _mount_from_tf(transforms, camera_frame: str) -> tuple[float, float, float]:
    from msg_adapters.transforms import chain

    frames = {t.parent for t in transforms} | {t.child for t in transforms}
    base = 'base_footprint' if 'base_footprint' in frames else 'base_link'
    pose = chain(transforms, base, camera_frame)
    axis = pose[:3, 2] if 'optical' in camera_frame else pose[:3, 0]
    pitch = math.atan2(-axis[2], math.hypot(axis[0], axis[1]))
    return float(pose[2, 3]), float(pitch), float(pose[0, 3])


def _cache_key(source: BagSource, image_size: int, dt_s: float) -> str:
    files = sorted(Path(source.path).rglob('*')) if Path(source.path).is_dir() else []
    files = files or [Path(source.path)]
    stat = [(str(f), f.stat().st_size, f.stat().st_mtime_ns) for f in files if f.is_file()]
    text = json.dumps([stat, source.topics, source.mount, source.intrinsics, image_size, dt_s])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stream_bag_record(
    source: BagSource,
    cache_dir: str | Path,
    image_size: int = 64,
    dt_s: float = 0.1,
    max_frame_age_s: float = 0.5,
    progress: bool = False,
) -> EpisodeRecord:
    """The bag as one EpisodeRecord whose frames are memory-mapped files in ``cache_dir``.

    A second call with the same bag and settings reuses the cache (``<cache_dir>/<key>/``).
    """
    body, preset_h, preset_p = parse_embodiment_spec(source.embodiment)
    mount = parse_mount(source.mount)  # a bad flag fails before the bag is read
    out_dir = Path(cache_dir) / _cache_key(source, image_size, dt_s)
    if (out_dir / 'record.json').is_file():
        return _load_cached(out_dir, source)
    work = out_dir.with_name(out_dir.name + '.partial')
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    s = image_size
    got = _read_bag(source, work, s, progress)
    K, info_size = _intrinsics(source, got)
    cam_h, cam_p, cam_f = _camera_mount(source, got, mount, preset_h, preset_p)
    record = _resample(
        source, work, got.rgb.array(), got.depth.array(),
        (got.rgb_t, got.depth_t, got.odom_t, got.odom),
        (K, info_size, s), (body, cam_h, cam_p, cam_f), dt_s, max_frame_age_s,
    )  # fmt: skip
    for name in ('rgb_src.u8', 'depth_src.f2'):
        (work / name).unlink()
    shutil.rmtree(out_dir, ignore_errors=True)
    work.rename(out_dir)
    return _load_cached(out_dir, source) if record is not None else record


@dataclass
class _Gathered:
    """What one pass over a bag keeps: resized frames on disk, stamps, poses, camera facts."""

    rgb: _Appender
    depth: _Appender
    rgb_t: list = field(default_factory=list)
    depth_t: list = field(default_factory=list)
    odom_t: list = field(default_factory=list)
    odom: list = field(default_factory=list)
    K: np.ndarray | None = None
    info_size: tuple | None = None
    rgb_size: tuple | None = None
    camera_frame: str | None = None
    transforms: list = field(default_factory=list)


def _read_bag(source: BagSource, work: Path, s: int, progress: bool) -> _Gathered:
    """One pass over the bag's used topics; frames resized to s x s as they arrive."""
    from msg_adapters.bags import open_bag

    got = _Gathered(
        _Appender(work / 'rgb_src.u8', np.uint8, (s, s, 3)),
        _Appender(work / 'depth_src.f2', np.float16, (s, s)),
    )
    with open_bag(source.path) as bag:
        roles, problems = _roles(dict(bag.topics), source)
        if problems:
            raise ValueError(f'bag {source.path}: ' + '; '.join(problems))
        kind_of = {topic: role for role, topic in roles.items() if role in _ROLES_USED}
        total = sum(bag.message_counts.get(t, 0) for t in kind_of)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=total, desc=f'reading {Path(source.path).name}', unit='msg')
        for topic, log_ns, msg in bag.messages(list(kind_of)):
            _keep(got, kind_of[topic], msg, log_ns, s)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
    return got


def _keep(got: _Gathered, role: str, msg, log_ns: int, s: int) -> None:
    from msg_adapters import (
        camera_info_to_intrinsics,
        image_to_depth,
        image_to_rgb,
        odometry_to_pose2d,
    )
    from msg_adapters.transforms import tf_message_transforms

    if role in ('rgb', 'rgb_compressed'):
        image = image_to_rgb(msg)
        if got.rgb_size is None:
            got.rgb_size = (image.shape[1], image.shape[0])
            got.camera_frame = str(msg.header.frame_id).lstrip('/')
        got.rgb_t.append(_stamp_ns(msg, log_ns))
        got.rgb.add(cv2.resize(image, (s, s), interpolation=cv2.INTER_AREA))
    elif role == 'depth':
        depth = image_to_depth(msg)
        got.depth_t.append(_stamp_ns(msg, log_ns))
        got.depth.add(cv2.resize(depth, (s, s), interpolation=cv2.INTER_NEAREST))
    elif role == 'info' and got.K is None:
        got.K = camera_info_to_intrinsics(msg)
        got.info_size = (int(msg.width), int(msg.height))
    elif role == 'odom':
        got.odom_t.append(_stamp_ns(msg, log_ns))
        got.odom.append(odometry_to_pose2d(msg))
    elif role == 'tf_static':
        got.transforms += tf_message_transforms(msg)


def _intrinsics(source: BagSource, got: _Gathered):
    """(K, (width, height)) from the camera info, else from ``source.intrinsics``."""
    if got.K is not None:
        return got.K, got.info_size
    if source.intrinsics is None or got.rgb_size is None:
        raise ValueError(f'bag {source.path}: intrinsics unknown (no camera info)')
    fx, fy, cx, cy = source.intrinsics
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), got.rgb_size


def _camera_mount(source: BagSource, got: _Gathered, mount, preset_h, preset_p):
    """(height m, pitch deg, forward m): the flag (``parse_mount``), else /tf_static, else the
    robot preset."""
    if isinstance(mount, tuple):
        return mount
    if got.transforms and got.camera_frame:
        return _mount_from_tf(got.transforms, got.camera_frame)
    if preset_h is not None:
        return preset_h, preset_p, 0.0
    raise ValueError(
        f'bag {source.path}: no camera mount: /tf_static has no transform to '
        f'{got.camera_frame!r}; give the mount as H,PITCH_DEG[,FORWARD]'
    )


def _stamp_ns(msg, fallback: int) -> int:
    from msg_adapters import stamp_to_ns

    try:
        ns = stamp_to_ns(msg.header)
    except Exception:
        return fallback
    return ns if ns > 0 else fallback


def _resample(source, work, rgb_src, depth_src, series, camera, mount, dt_s, max_age_s):
    from ea_nav_core.data.samples import poses_to_actions

    rgb_t, depth_t, odom_t, odom = series
    K, info_size, s = camera
    body, cam_h, cam_p, cam_f = mount
    for name, seq in (('rgb', rgb_t), ('depth', depth_t), ('odom', odom_t)):
        if len(seq) < 2:
            raise ValueError(f'bag {source.path}: {name} has {len(seq)} messages, need 2')
    sx, sy = s / info_size[0], s / info_size[1]
    K = np.array(
        [
            [K[0, 0] * sx, K[0, 1] * sx, (K[0, 2] + 0.5) * sx - 0.5],
            [0.0, K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5],
            [0.0, 0.0, 1.0],
        ]
    )
    rgb_t, depth_t, odom_t = (np.asarray(v, np.int64) for v in (rgb_t, depth_t, odom_t))
    ro, do, oo = (np.argsort(v, kind='stable') for v in (rgb_t, depth_t, odom_t))
    rgb_t, depth_t, odom_t, odom = rgb_t[ro], depth_t[do], odom_t[oo], np.asarray(odom)[oo]
    t0 = max(rgb_t[0], depth_t[0], odom_t[0])
    grid = np.arange(t0, odom_t[-1] + 1, int(round(dt_s * 1e9)), dtype=np.int64)
    ri = np.searchsorted(rgb_t, grid, side='right') - 1
    di = np.searchsorted(depth_t, grid, side='right') - 1
    stale = np.nonzero(np.maximum(grid - rgb_t[ri], grid - depth_t[di]) > max_age_s * 1e9)[0]
    n = int(stale[0]) if len(stale) else len(grid)
    if n < 2:
        raise ValueError(f'bag {source.path}: fewer than 2 grid steps with fresh camera frames')
    grid, ri, di = grid[:n], ro[ri[:n]], do[di[:n]]
    rgb = np.lib.format.open_memmap(work / 'rgb.npy', 'w+', np.uint8, (n, s, s, 3))
    depth = np.lib.format.open_memmap(work / 'depth.npy', 'w+', np.float16, (n, s, s))
    for a in range(0, n, GATHER_CHUNK):
        b = min(n, a + GATHER_CHUNK)
        rgb[a:b] = rgb_src[ri[a:b]]
        depth[a:b] = depth_src[di[a:b]]
    rgb.flush()
    depth.flush()
    del rgb, depth
    pose = _interp_pose((odom_t - t0) / 1e9, odom, (grid - t0) / 1e9)
    action = np.zeros((n, 2), np.float32)
    action[:-1] = poses_to_actions(pose, dt_s)
    np.save(work / 'pose.npy', pose)
    np.save(work / 'action.npy', action)
    meta = {
        'embodiment': body.as_vector().tolist(),
        'intrinsics': K.tolist(),
        'camera_height_m': float(cam_h),
        'camera_pitch_rad': float(cam_p),
        'camera_forward_m': float(cam_f),
        'dt_s': dt_s,
        'source': str(source.path),
    }
    (work / 'record.json').write_text(json.dumps(meta, indent=1))
    return meta


def _load_cached(out_dir: Path, source: BagSource) -> EpisodeRecord:
    meta = json.loads((out_dir / 'record.json').read_text())
    return EpisodeRecord(
        rgb=np.load(out_dir / 'rgb.npy', mmap_mode='r'),
        depth=np.load(out_dir / 'depth.npy', mmap_mode='r'),
        pose=np.load(out_dir / 'pose.npy'),
        action=np.load(out_dir / 'action.npy'),
        embodiment=np.asarray(meta['embodiment'], np.float32),
        intrinsics=np.asarray(meta['intrinsics']),
        camera_height_m=meta['camera_height_m'],
        camera_pitch_rad=meta['camera_pitch_rad'],
        camera_forward_m=meta['camera_forward_m'],
        dt_s=meta['dt_s'],
        goal_odom=None,
        category=source.category,
        source=meta['source'],
    )


def sources_from_config(cfg) -> list[BagSource]:
    """One BagSource per ``cfg.bags`` entry from the ``bag_*`` fields of a TrainConfig:
    a layout first, then the YAML map, then ``--bag-topic`` flags (later ones win);
    ``bag_embodiment`` and ``bag_mount`` take one value per bag or one for all."""
    from msg_adapters.bag_topics import load_topic_map, parse_topic_flags

    topics: dict[str, str] = {}
    embodiment, mount = 'turtlebot4', 'tf'
    if cfg.bag_layout:
        from ea_nav_core.bagtools.layouts import layout

        chosen = layout(cfg.bag_layout)
        topics.update(chosen['topics'])
        embodiment, mount = chosen['embodiment'], chosen['mount']
    if cfg.bag_topics_yaml:
        topics.update(load_topic_map(cfg.bag_topics_yaml))
    topics.update(parse_topic_flags(cfg.bag_topic))
    n = len(cfg.bags)
    bodies = _per_bag(cfg.bag_embodiment or [embodiment], n, '--bag-embodiment')
    mounts = _per_bag(cfg.bag_mount or [mount], n, '--bag-mount')
    intrinsics = None
    if cfg.bag_intrinsics:
        values = [float(v) for v in cfg.bag_intrinsics.split(',')]
        if len(values) != 4:
            raise ValueError(f'--bag-intrinsics needs fx,fy,cx,cy, got {cfg.bag_intrinsics!r}')
        intrinsics = tuple(values)
    for spec in mounts:
        parse_mount(spec)  # refuse a bad mount before any bag is read
    return [
        BagSource(str(p), b, dict(topics), m, intrinsics, cfg.bag_category or 'bag')
        for p, b, m in zip(cfg.bags, bodies, mounts, strict=True)
    ]


def _per_bag(values: list[str], n: int, flag: str) -> list[str]:
    if len(values) == 1:
        return list(values) * n
    if len(values) != n:
        raise ValueError(f'{flag} needs one value per bag or one for all: {n} bags, {values}')
    return list(values)


def records_from_config(cfg, image_size: int, progress: bool = False) -> list[EpisodeRecord]:
    """The bags of a TrainConfig as memory-mapped records (cache: ``bag_cache`` or
    ``<out_dir>/bag_cache``)."""
    cache = Path(cfg.bag_cache or Path(cfg.out_dir) / 'bag_cache')
    return [
        stream_bag_record(src, cache, image_size=image_size, progress=progress and cfg.progress)
        for src in sources_from_config(cfg)
    ]
