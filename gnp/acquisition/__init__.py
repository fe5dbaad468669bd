"""Acquisition: which grasp to try next during adaptation (paper §III-B)."""

from gnp.acquisition.strategies import STRATEGIES, choose, score

__all__ = ["STRATEGIES", "choose", "score"]
