"""`ModelConfig` at its old address, for `gnp.bench.inference` until it imports `gnp.model_config`,
where the model and train sections of the config are now (docs/design.md §12)."""

from gnp.model_config import ModelConfig

__all__ = ["ModelConfig"]
