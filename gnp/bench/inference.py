"""Timing of belief updates and information-gain scoring: the GNP against particle filters (Fig. 5).

`run` takes the model and per-object grasp data, so the same measurement works on trained models
and real test objects; `random_problem` builds a randomly initialised model of the real sizes for
a quick run. One thread (`torch.set_num_threads(1)`) for per-core figures; wall and CPU time are
both reported as mean ± std over every timed call.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch
from torch import Tensor, nn

from gnp.acquisition import bald, info_gain
from gnp.inference.amortized import AmortizedBelief
from gnp.inference.belief import AmortizedModel, Belief, Likelihood
from gnp.inference.particle_filter import ParticleFilter


class BenchObject(NamedTuple):
    """One test object: GNP grasp embeddings `[n, Dx]`, the PF's grasp inputs `[n, ...]`, labels."""

    gnp_grasps: Tensor
    pf_grasps: Tensor
    labels: Tensor


def _stats(samples: list[tuple[float, float]]) -> dict[str, float]:
    wall, cpu = zip(*samples, strict=True)
    sd = statistics.pstdev
    return {
        "wall_mean": statistics.fmean(wall), "wall_std": sd(wall),
        "cpu_mean": statistics.fmean(cpu), "cpu_std": sd(cpu), "n": len(wall),
    }


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def _measure(
    belief: Belief, score: Callable[[Belief, Tensor], Tensor], objects: Sequence[BenchObject],
    pf: bool, n_updates: int, pool_size: int, seed: int,
) -> dict[str, dict[str, float]]:
    """Time `n_updates` one-grasp updates per object, each followed by scoring a random pool."""
    rng = torch.Generator().manual_seed(seed)
    updates, scores = [], []
    for obj in objects:
        grasps = obj.pf_grasps if pf else obj.gnp_grasps
        belief.reset()
        for i in torch.randperm(grasps.shape[0], generator=rng)[:n_updates].tolist():
            pool = torch.randperm(grasps.shape[0], generator=rng)[:pool_size]
            updates.append(_timed(lambda: belief.update(grasps[i : i + 1], obj.labels[i : i + 1])))
            scores.append(_timed(lambda: score(belief, grasps[pool])))
    return {"update": _stats(updates), "ig": _stats(scores)}


def run(
    model: AmortizedModel,
    likelihood: Likelihood,
    objects: Sequence[BenchObject],
    prior_low: Sequence[float] | Tensor,
    prior_high: Sequence[float] | Tensor,
    n_particles: Sequence[int] = (10, 100, 1000, 10000),
    methods: Sequence[str] = ("sis", "ibis"),
    n_updates: int = 25,
    pool_size: int = 20,
    seed: int = 0,
) -> dict:
    """Seconds per belief update and per IG scoring of a pool of `pool_size`, for the GNP belief
    and for each particle-filter method and size, with PF/GNP ratios of the means."""
    def measure(belief: Belief, score: Callable, pf: bool, objs: Sequence[BenchObject], n: int):
        return _measure(belief, score, objs, pf, n, pool_size, seed)

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        gnp = AmortizedBelief(model, seed=seed)
        measure(gnp, info_gain.score, False, objects[:1], 1)  # warm-up, not reported
        result = {"gnp": measure(gnp, info_gain.score, False, objects, n_updates)}
        pf: dict[str, dict] = {}
        for method in methods:
            pf[method] = {}
            for n in n_particles:
                belief = ParticleFilter(likelihood, prior_low, prior_high, n, method, seed)
                measure(belief, bald.score, True, objects[:1], 1)
                m = measure(belief, bald.score, True, objects, n_updates)
                ref = result["gnp"]
                m["ratio"] = {
                    f"{what}_{clock}": m[what][f"{clock}_mean"] / ref[what][f"{clock}_mean"]
                    for what in ("update", "ig") for clock in ("wall", "cpu")
                }
                pf[method][str(n)] = m
        result["pf"] = pf
    finally:
        torch.set_num_threads(threads)
    result["config"] = {
        "threads": 1, "n_objects": len(objects), "n_updates": n_updates, "pool_size": pool_size,
        "n_particles": list(n_particles), "methods": list(methods), "torch": torch.__version__,
    }
    return result


class RandomGNP(nn.Module):
    """A randomly initialised GNP of the real sizes (decoder 128-128-1, latent 5), for timing.

    The latent weights and output gain are scaled up so that, as in a trained model, p(stable)
    depends on z (by about ±0.25 over the prior box) and particle weights degenerate with data.
    """

    def __init__(self, dx: int = 45, width: int = 128, latent: int = 5):
        super().__init__()
        self.latent_dim = latent
        self.encoder = nn.Sequential(
            nn.Linear(dx + 1, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(),
            nn.Linear(width, width),
        )
        self.head_net = nn.Sequential(
            nn.Linear(width, width), nn.ReLU(), nn.Linear(width, 2 * latent)
        )
        self.grasp = nn.Linear(dx, width)
        self.latent = nn.Linear(latent, width, bias=False)
        self.decoder = nn.Sequential(
            nn.ReLU(), nn.Linear(width, width), nn.ReLU(), nn.Linear(width, 1)
        )
        with torch.no_grad():
            nn.init.normal_(self.latent.weight)
            self.decoder[-1].weight.mul_(10)

    def point_features(self, x: Tensor, labels: Tensor) -> Tensor:
        return self.encoder(torch.cat([x, labels.unsqueeze(-1)], -1))

    def pool(self, features: Tensor) -> Tensor:
        return features.max(-2).values

    def extend(self, pooled: Tensor, new_features: Tensor) -> Tensor:
        return torch.maximum(pooled.unsqueeze(-2), new_features)

    def head(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        mu, s = self.head_net(pooled).chunk(2, -1)
        return mu, 1e-4 + nn.functional.softplus(s)

    def prior(self, batch_shape: tuple[int, ...]) -> tuple[Tensor, Tensor]:
        return torch.zeros(*batch_shape, self.latent_dim), torch.ones(*batch_shape, self.latent_dim)

    def grasp_features(self, x: Tensor) -> Tensor:
        return self.grasp(x)

    def logits(self, h: Tensor, z: Tensor) -> Tensor:
        return self.decoder(h.unsqueeze(-3) + self.latent(z).unsqueeze(-2)).squeeze(-1)


def random_problem(
    n_objects: int = 2, n_grasps: int = 200, seed: int = 0
) -> tuple[RandomGNP, Likelihood, list[BenchObject]]:
    """A random model, its decoder as the PF likelihood on the box [-1, 1]⁵ (on precomputed
    decoder features), and objects with random grasp embeddings labelled by the decoder at a
    random point of the box; the output bias makes the median p(stable) 0.5."""
    with torch.random.fork_rng(), torch.no_grad():
        torch.manual_seed(seed)
        model = RandomGNP().eval()

        def box(n: int) -> Tensor:
            return torch.rand(n, model.latent_dim) * 2 - 1

        xs = [torch.randn(n_grasps, model.grasp.in_features) for _ in range(n_objects)]
        model.decoder[-1].bias -= model.logits(model.grasp_features(xs[0]), box(1000)).median()

        @torch.no_grad()
        def likelihood(params: Tensor, h: Tensor) -> Tensor:
            return model.logits(h, params).sigmoid()

        objects = []
        for x in xs:
            h = model.grasp_features(x)
            objects.append(BenchObject(x, h, torch.bernoulli(likelihood(box(1), h)[0])))
    return model, likelihood, objects


def run_on_dataset(dataset_root: str, bundle: str, family: str | None = None, n_objects: int = 100,
                   **kwargs) -> dict:
    """`run` on real test objects (their candidate pools) with trained models: a registry URI
    of a GNP (`models:/gnp-boxes-gnp@champion`) or a bundle file.

    The PF prior box spans every object's CoM box (normalised bounding box of its cloud) and
    the full mass and friction ranges.
    """
    from gnp.evaluation.runner import prepare
    from gnp.inference.models import GNPModel, ObservationLikelihood
    if str(bundle).startswith("models:/"):  # a registered GNP and its observation model
        from gnp.models.registry import load_pair

        gnp, observation = load_pair(str(bundle))
    else:  # an offline bundle file (`gnp.models.bundle`)
        from gnp.models.bundle import load_bundle

        gnp, observation = load_bundle(bundle)
    tests = prepare(dataset_root, gnp, observation, n_objects, None if family is None else (family,))
    objects = [BenchObject(g.pool_inputs, p.pool_inputs, torch.as_tensor(g.pool_labels, dtype=torch.float32))
               for g, p in zip(tests.gnp, tests.pf, strict=True)]
    low = torch.stack([b[0] for b in tests.prior_boxes]).min(0).values
    high = torch.stack([b[1] for b in tests.prior_boxes]).max(0).values
    result = run(GNPModel(gnp), ObservationLikelihood(observation), objects, low, high, **kwargs)
    result["config"] |= {"dataset": str(dataset_root), "models": str(bundle)}
    return result
