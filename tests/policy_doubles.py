"""Policy objects with a fixed plan, for tests of what the decision code around a policy does
(the node's guard, DAgger rollouts). They stand in for the model only, never for ROS."""

import numpy as np

from ea_nav_core.policy import Plan


class ForwardPolicy:
    """Every plan drives straight at ``speed`` m/s with no risk predicted (the node and the
    controllers clamp it to the robot's limits). ``cfg``: the ``EANavConfig`` to report, for
    code that reads the horizon from the policy (DAgger)."""

    correction_threshold = 0.5

    def __init__(self, speed: float = 0.3, cfg=None):
        self.speed, self.cfg = speed, cfg

    def reset(self) -> None:
        pass

    def step(self, rgb, depth_m, goal_xy, embodiment, stamp_s, **kwargs):
        wp = np.stack([0.2 * self.speed * np.arange(1, 9), np.zeros(8)], axis=1)
        act = np.tile([self.speed, 0.0], (8, 1))
        return Plan(
            wp,
            act,
            np.ones(8),
            wp,
            act,
            np.ones(8),
            False,
            None,
            None,
            False,
            (self.speed, 0.0),
            True,
            0.0,
            stamp_s,
        )
