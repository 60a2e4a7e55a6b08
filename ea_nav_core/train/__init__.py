"""Training: datasets from simulator episodes and rosbag2 bags, the two-stage loop, DDP.

``ea-nav train`` (``ea_nav_core.cli``) is the command line; :func:`train` with a
:class:`TrainConfig` is the same from Python.
"""

from ea_nav_core.train.config import TrainConfig
from ea_nav_core.train.loop import train

__all__ = ['TrainConfig', 'train']
