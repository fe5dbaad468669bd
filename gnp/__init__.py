"""gnp — Grasp Neural Processes."""

from gnp.runtime import quiet_pybullet as _quiet_pybullet

_quiet_pybullet()  # before any gnp module imports PyBullet, in every process (task-runner workers too)
