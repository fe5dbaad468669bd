"""Beliefs over an object's unseen dynamics: the amortized GNP posterior and particle filters."""

from gnp.inference.amortized import AmortizedBelief
from gnp.inference.belief import AmortizedModel, Belief, Likelihood
from gnp.inference.particle_filter import DegenerateWeightsWarning, ParticleFilter

__all__ = [
    "AmortizedBelief", "AmortizedModel", "Belief", "DegenerateWeightsWarning", "Likelihood",
    "ParticleFilter",
]
