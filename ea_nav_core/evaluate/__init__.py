"""The paper's five experiments in the simulator (``ea-nav eval``): tables and plots.

:func:`run_evaluation` with an :class:`EvalConfig`; closed-loop episodes run the policy directly
against the simulator in-process (no ROS).
"""

from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.run import run_evaluation

__all__ = ['EvalConfig', 'run_evaluation']
