"""MuJoCo as the collision authority: place the body box, detect collisions, read contacts."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ea_nav_core.sim.mjcf import SimModel

__all__ = ['MujocoCollider']


class MujocoCollider:
    """Contacts between the body box at a floor pose and the obstacles relevant for the body.

    Which obstacles are relevant was fixed when the model was built (``mjcf.build_model``):
    stepped-over and passed-under boxes have their contacts filtered out by contype/conaffinity.
    """

    def __init__(self, sim_model: SimModel, data: mujoco.MjData | None = None):
        self.sim_model = sim_model
        self.model = sim_model.model
        self.data = data if data is not None else mujoco.MjData(self.model)
        self._geom_to_obstacle = np.full(self.model.ngeom, -1, np.int32)
        self._geom_to_obstacle[sim_model.obstacle_geoms] = np.arange(
            len(sim_model.obstacle_geoms), dtype=np.int32
        )

    def place(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Put the body at a world pose and update positions (``mj_kinematics``)."""
        a = self.sim_model.qpos_adr
        self.data.qpos[a : a + 7] = (
            x_m,
            y_m,
            0.0,
            math.cos(yaw_rad / 2.0),
            0.0,
            0.0,
            math.sin(yaw_rad / 2.0),
        )
        mujoco.mj_kinematics(self.model, self.data)

    def contacts(self, x_m: float, y_m: float, yaw_rad: float) -> list[int]:
        """Indices into ``world.obstacles`` of the boxes the body touches or penetrates."""
        self.place(x_m, y_m, yaw_rad)
        mujoco.mj_collision(self.model, self.data)
        hits = set()
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            for g in (c.geom1, c.geom2):
                if self._geom_to_obstacle[g] >= 0:
                    hits.add(int(self._geom_to_obstacle[g]))
        return sorted(hits)

    def collides(self, x_m: float, y_m: float, yaw_rad: float) -> bool:
        self.place(x_m, y_m, yaw_rad)
        mujoco.mj_collision(self.model, self.data)
        return self.data.ncon > 0
