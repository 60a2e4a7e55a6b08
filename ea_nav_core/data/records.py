"""One recorded trajectory in memory, whatever it came from (simulator episode or rosbag2 bag).

All arrays are on a uniform time grid of ``dt_s`` seconds. Frames: ``pose`` is (x, y, yaw) of
the robot base in the odom frame (m, m, rad); ``goal_odom`` is in the same frame; depth is in
metres along the camera optical axis, NaN where invalid; ``intrinsics`` is the pinhole K of the
camera optical frame; the camera sits ``camera_height_m`` above the ground under the base origin,
pitched down by ``camera_pitch_rad``, ``camera_forward_m`` ahead of the base centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['EpisodeRecord']


@dataclass
class EpisodeRecord:
    rgb: np.ndarray  # (T, S, S, 3) uint8
    depth: np.ndarray  # (T, S, S) float16 or float32, metres, NaN invalid
    pose: np.ndarray  # (T, 3) float32 odom x_m, y_m, yaw_rad
    action: np.ndarray  # (T, 2) float32 (v m/s, w rad/s) commanded at each step
    embodiment: np.ndarray  # (4,) float32 [L, W, H, P_max] metres
    intrinsics: np.ndarray  # (3, 3) camera optical frame
    camera_height_m: float
    camera_pitch_rad: float
    dt_s: float
    camera_forward_m: float = 0.0  # optical centre ahead of the base centre
    goal_odom: np.ndarray | None = None  # (2,) odom frame; None: hindsight relabelling only
    category: str = ''
    source: str = ''  # file or bag it came from, for error messages
    world_kind: str = ''
    world_seed: int = -1
    success: bool = True
    collided: bool = False
    obstacles: np.ndarray | None = None  # (M, 8) simulator ground truth (exact risk labels)
    # (T, H, 3) odom x_m, y_m, yaw_rad of the expert's plan from each step (DAgger records:
    # the states are the policy's, the labels the expert's); None: the recorded future poses
    # are the plan (expert demonstrations, bags)
    label_poses: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = self.rgb.shape[0]
        checks = {
            'rgb': (self.rgb.ndim == 4 and self.rgb.shape[-1] == 3, '(T, S, S, 3)'),
            'depth': (self.depth.shape[:1] == (t,) and self.depth.ndim == 3, '(T, S, S)'),
            'pose': (self.pose.shape == (t, 3), f'({t}, 3)'),
            'action': (self.action.shape == (t, 2), f'({t}, 2)'),
            'embodiment': (np.asarray(self.embodiment).shape == (4,), '(4,)'),
            'intrinsics': (np.asarray(self.intrinsics).shape == (3, 3), '(3, 3)'),
        }
        for name, (ok, want) in checks.items():
            if not ok:
                raise ValueError(
                    f'episode {self.source!r}: field {name!r} has shape '
                    f'{np.asarray(getattr(self, name)).shape}, expected {want}'
                )
        if self.label_poses is not None and (
            self.label_poses.ndim != 3
            or self.label_poses.shape[0] != t
            or self.label_poses.shape[2] != 3
        ):
            raise ValueError(
                f"episode {self.source!r}: field 'label_poses' has shape "
                f'{self.label_poses.shape}, expected ({t}, H, 3)'
            )
        if not self.dt_s > 0:
            raise ValueError(f'episode {self.source!r}: dt must be > 0 s, got {self.dt_s}')

    @property
    def length(self) -> int:
        return int(self.rgb.shape[0])
