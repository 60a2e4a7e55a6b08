"""The EA-Nav network: one module per part of the paper's Figure 2.

``from ea_nav_core.model import EANav, EANavConfig``; checkpoints in ``.checkpoint``, the
action / waypoint conversions in ``.kinematics``, image preprocessing in ``.preprocess``.
"""

from .config import EANavConfig
from .eanav import EANav

__all__ = ['EANav', 'EANavConfig']
