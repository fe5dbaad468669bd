"""Planning with a belief: the most feasible grasp (Eq. 3) and the minimum-force task (Eq. 4)."""

from gnp.planning.feasible import most_feasible
from gnp.planning.reward import PLANNERS, expected_reward, min_force, normalised_regret

__all__ = ["PLANNERS", "expected_reward", "min_force", "most_feasible", "normalised_regret"]
