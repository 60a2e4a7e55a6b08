"""The top-down plot writes a PNG that shows the obstacles and the trajectory."""

import cv2
import numpy as np

from ea_nav_core.sim.plot import plot_topdown
from ea_nav_core.sim.worlds import make_world


def test_plot_topdown_writes_png(tmp_path):
    world = make_world('overhang', 0)
    traj = np.linspace(world.start[:2], world.goal, 30)
    path = plot_topdown(
        world, {'straight': traj}, tmp_path / 'sub' / 'w.png', risky_points=traj[::10]
    )
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (600, 600, 3)
    # the plot is not blank: dark obstacle pixels and the bar's red hatch are drawn
    assert (img.max(axis=2) < 80).sum() > 1000
    red = (img[..., 2] > 150) & (img[..., 1] < 80) & (img[..., 0] < 80)
    assert red.sum() > 50
