"""gnp — Grasp Neural Processes."""
