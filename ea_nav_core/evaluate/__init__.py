"""The paper's five experiments in the simulator (``ea-nav eval``): tables and plots.

:func:`run_evaluation` with an :class:`EvalConfig`; closed-loop episodes run the policy directly
against the simulator (no ROS), in ``EvalConfig.workers`` spawned worker processes
(``parallel``). A script that calls :func:`run_evaluation` with ``workers > 1`` needs the usual
``if __name__ == '__main__':`` guard (``spawn`` re-imports the main module); ``ea-nav eval`` has
it.
"""

from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.run import run_evaluation

__all__ = ['EvalConfig', 'run_evaluation']
