"""The robot demo of Fig. 10, in simulation: two weighted blocks, 5 N grasps only.

For each block, antipodal collision-free grasps at 5 N are labelled by the simulator and split
into an adaptation pool and a test pool. Success over 20 test trials — each trial a fresh set of
`trial_pool` test candidates — is measured for the geometry-only baseline (a random antipodal
grasp, what the paper's @0 column ran), for the GNP with no adaptation, and for the GNP after
10 information-gain adaptation grasps (the paper's @10 column). The GNP belief is the one the
config's `evaluation` section sets (`gnp.evaluation.beliefs`), its importance weights' prior N(0, I);
each row names it (`describe`: gnp_samples, gnp_refine_steps, ...).

Two ceilings tell a weak GNP from a hard block: with the observation model, the success of the
grasp it picks at the block's true dynamics (`success_true_dynamics`, what a perfect posterior
would pick, under the filter's model), and the trials in which any candidate holds
(`success_any_stable`, what any chooser could reach). With the observation model the particle
filter (IBIS) adapts too, by its own information gain over candidates drawn alike: whether 10
grasps of the block hold the information the GNP misses (`success_at10_ibis1000`).

The blocks' grasps are labelled under the config's `label` protocol, or under `protocol`
("gnp" or "authors", `gnp.sim.authors`): the paper's robot labels a grasp by whether the block
slips after lifting, which neither protocol is, so the README shows the demo under both. The
models stay those trained on the config's labels; only the blocks' labels change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch

from gnp.acquisition import choose
from gnp.config import Config, GraspConfig, LabelConfig
from gnp.data.features import dense_cloud, dynamics_vector, global_cloud, grasp_vectors, local_clouds
from gnp.data.prior import prior_box
from gnp.evaluation.beliefs import describe, gnp_belief
from gnp.inference.belief import Belief
from gnp.inference.models import GNPModel, ObservationLikelihood
from gnp.inference.particle_filter import ParticleFilter
from gnp.models.gnp import GNP, ObservationModel
from gnp.objects import Dynamics, make_box
from gnp.sim.grasps import sample_grasps
from gnp.sim.labeller import Labeller


@dataclass(frozen=True)
class Block:
    name: str
    mass: float
    sides_cm: tuple[float, float, float]
    com_cm: tuple[float, float, float]
    paper_at0: str
    paper_at10: str


BLOCKS = (
    Block("block 1", 0.236, (6.0, 14.0, 5.5), (-0.2, 3.4, -0.1), "8/20", "18/20"),
    Block("block 2", 0.196, (5.5, 9.0, 5.5), (-0.2, 1.9, -0.15), "15/20", "19/20"),
)
DEMO_FORCE = 5.0
DEMO_FRICTION = 0.3
"""The blocks' friction is not reported. The top of the training range: at 0.2 two 5 N fingers hold at most 2 N, less than the 2.4 N a 236 g block weighs under 10 m/s², so nothing could succeed."""


FILTER_PARTICLES = 1000
"""IBIS's particles in the demo: within 0.001 of 10,000 in median AP on Boxes (docs/results.md)."""


def _adapt(belief: Belief, x: torch.Tensor, labels: np.ndarray, pool_idx: np.ndarray, n_adapt: int,
           trial_pool: int, rng: np.random.Generator, seed: int) -> None:
    """`n_adapt` updates of `belief`: a random first grasp of the adaptation pool, then each the
    information-gain pick among `trial_pool` candidates drawn from those not yet taken."""
    trng = torch.Generator().manual_seed(seed)
    unused = list(pool_idx)
    for step in range(n_adapt):
        pool = rng.choice(unused, size=min(trial_pool, len(unused)), replace=False)
        i = int(pool[0]) if step == 0 else int(pool[choose("ig", belief, x[pool], trng)])
        unused.remove(i)
        belief.update(x[i : i + 1], torch.tensor([float(labels[i])]))


def run_demo(cfg: Config, gnp: GNP, observation: ObservationModel | None = None, n_adapt: int = 10,
             n_trials: int = 20, n_pool: int = 200, trial_pool: int = 20, seed: int = 0,
             protocol: str | None = None) -> pd.DataFrame:
    """One row per block: success counts @0 (geometry only), GNP @0 and GNP @n_adapt, the
    trials with a stable candidate, and with `observation`, its pick at the true dynamics and
    IBIS's @n_adapt; the blocks labelled under `protocol` (default: the config's)."""
    rows = []
    grasp_cfg = GraspConfig(force=(DEMO_FORCE, DEMO_FORCE))
    label_cfg = cfg.label if protocol in (None, cfg.label.protocol) else LabelConfig(protocol=protocol)
    model = GNPModel(gnp)
    for b, block in enumerate(BLOCKS):
        rng = np.random.default_rng([seed, b])
        geometry = make_box(block.name, np.asarray(block.sides_cm) / 100)
        dynamics = Dynamics(block.mass, DEMO_FRICTION, np.asarray(block.com_cm) / 100)
        with Labeller(label_cfg) as labeller:
            labeller.load(geometry, dynamics)
            grasps = sample_grasps(geometry, 2 * n_pool, rng, grasp_cfg, labeller.collides)
            labels, _ = labeller.label(grasps)
        cloud = torch.from_numpy(global_cloud(geometry, cfg.features, rng))
        vectors = grasp_vectors(grasps, cfg.features, cfg.grasps.force)
        local = local_clouds(dense_cloud(geometry, rng), grasps, cfg.features, rng)
        inputs = cloud[None], torch.from_numpy(vectors)[None], torch.from_numpy(local)[None]
        with torch.no_grad():
            x = gnp.embed(*inputs)[0]
        adapt_idx, test_idx = np.arange(n_pool), np.arange(n_pool, 2 * n_pool)
        belief = gnp_belief(cfg.evaluation, model, seed, gnp.support(cloud))
        trials = [rng.choice(test_idx, trial_pool, replace=False) for _ in range(n_trials)]

        def success(chooser) -> int:
            return int(sum(labels[t[chooser(t)]] for t in trials))

        def model_choice(t: np.ndarray) -> int:
            return int(belief.predict(x[t]).argmax())

        baseline = success(lambda t: int(rng.integers(len(t))))
        at0 = success(model_choice)
        _adapt(belief, x, labels, adapt_idx, n_adapt, trial_pool, rng, seed)
        ceilings = {"success_any_stable": f"{int(sum(labels[t].any() for t in trials))}/{n_trials}"}
        if observation is not None:
            theta = torch.from_numpy(dynamics_vector(dynamics, cfg.features, cfg.dynamics))
            likelihood = ObservationLikelihood(observation)
            h = likelihood.features(cloud, inputs[1][0], inputs[2][0])
            with torch.no_grad():
                p_true = observation.decoder.logits(h, theta[None])[0].numpy()
            pf = ParticleFilter(likelihood, *prior_box(cloud), FILTER_PARTICLES, "ibis", seed=seed)
            _adapt(pf, h, labels, adapt_idx, n_adapt, trial_pool, np.random.default_rng([seed, b, 1]), seed)
            ceilings[f"success_at{n_adapt}_ibis{FILTER_PARTICLES}"] = (
                f"{success(lambda t: int(pf.predict(h[t]).argmax()))}/{n_trials}")
            ceilings["success_true_dynamics"] = f"{success(lambda t: int(p_true[t].argmax()))}/{n_trials}"
        rows.append({
            "block": block.name, "protocol": label_cfg.protocol, "mass_g": round(block.mass * 1000),
            "dims_cm": "/".join(map(str, block.sides_cm)), "com_cm": "/".join(map(str, block.com_cm)),
            "stable_fraction_5N": float(labels.mean()),
            "success_at0_geometry": f"{baseline}/{n_trials}", "success_at0_gnp": f"{at0}/{n_trials}",
            f"success_at{n_adapt}_gnp": f"{success(model_choice)}/{n_trials}", **ceilings,
            "paper_at0": block.paper_at0, "paper_at10": block.paper_at10, **describe(belief),
        })
    return pd.DataFrame(rows)
