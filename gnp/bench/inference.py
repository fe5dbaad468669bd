"""Timing of belief updates and information-gain scoring: the GNP against particle filters (Fig. 5).

`run` takes the model and per-object grasp data, so the same measurement works on trained models
and real test objects; `random_problem` builds a randomly initialised GNP of the default sizes for
a quick run, and `run_on_sweep` times the beliefs of a sweep's front (`gnp.evaluation.front`) on
its own models and test objects. The GNP beliefs come from a config's `evaluation` section
(`gnp.evaluation.beliefs`), as the sweep builds them. One thread (`torch.set_num_threads(1)`,
and one for NumPy's BLAS, which the GNP's online arithmetic uses) for per-core figures; wall and
CPU time are both reported as mean ± std and median over every timed call (the median is steadier
on a shared machine; the front reads the means).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import torch
from threadpoolctl import threadpool_limits
from torch import Tensor, nn

from gnp.acquisition import bald, info_gain
from gnp.config import Config, EvaluationConfig
from gnp.data.prior import Box
from gnp.evaluation.beliefs import ONE_PASS, front_options, gnp_belief
from gnp.inference.belief import AmortizedModel, Belief, Likelihood
from gnp.inference.models import GNPModel, ObservationLikelihood
from gnp.inference.particle_filter import ParticleFilter
from gnp.model_config import ModelConfig
from gnp.models.gnp import GNP, ObservationModel

if TYPE_CHECKING:
    from gnp.evaluation.runner import TestSet

IMPORTANCE_KEYS = {"encoder": "gnp_importance", "weighted": "gnp_importance_weighted_ig"}
"""Result key of the K-draw GNPs by the posterior their information gain measures."""
SWEEP_BENCH = {"n_objects": 20, "n_updates": 25, "pool_size": 20}
"""What `run_on_sweep` times: updates per object and the IG pool, on the first test objects."""


class BenchObject(NamedTuple):
    """One test object: GNP grasp embeddings `[n, Dx]`, the PF's grasp inputs `[n, ...]`, labels."""

    gnp_grasps: Tensor
    pf_grasps: Tensor
    labels: Tensor


def _stats(samples: list[tuple[float, float]]) -> dict[str, float]:
    wall, cpu = zip(*samples, strict=True)
    sd = statistics.pstdev
    return {
        "wall_mean": statistics.fmean(wall), "wall_std": sd(wall), "wall_median": statistics.median(wall),
        "cpu_mean": statistics.fmean(cpu), "cpu_std": sd(cpu), "cpu_median": statistics.median(cpu),
        "n": len(wall),
    }


def _ratios(m: dict, ref: dict) -> dict[str, float]:
    """Mean update and IG times of `m` over those of `ref`, wall and CPU."""
    return {f"{what}_{clock}": m[what][f"{clock}_mean"] / ref[what][f"{clock}_mean"]
            for what in ("update", "ig") for clock in ("wall", "cpu")}


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def _measure(
    belief: Belief, score: Callable[[Belief, Tensor], Tensor], objects: Sequence[BenchObject],
    pf: bool, n_updates: int, pool_size: int, seed: int,
) -> dict[str, dict[str, float]]:
    """Time `n_updates` one-grasp updates per object, each followed by scoring a random pool;
    the grasps are picked out before the clock starts (the bench's indexing is not the belief's)."""
    rng = torch.Generator().manual_seed(seed)
    updates, scores = [], []
    for obj in objects:
        grasps = obj.pf_grasps if pf else obj.gnp_grasps
        belief.reset()
        for i in torch.randperm(grasps.shape[0], generator=rng)[:n_updates].tolist():
            grasp, label = grasps[i : i + 1], obj.labels[i : i + 1]
            pool = grasps[torch.randperm(grasps.shape[0], generator=rng)[:pool_size]]
            updates.append(_timed(lambda: belief.update(grasp, label)))
            scores.append(_timed(lambda: score(belief, pool)))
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
    importance_samples: Sequence[int] = (2048,),
    evaluation: EvaluationConfig | None = None,
    importance_information_gains: Sequence[str] = tuple(IMPORTANCE_KEYS),
) -> dict:
    """Seconds per belief update and per IG scoring of a pool of `pool_size`, with their ratios
    of the means to the one-pass GNP's, for
    - `gnp`: the one-pass GNP belief (the encoder's posterior alone);
    - `gnp_importance`, `gnp_importance_weighted_ig`: that belief with each number of
      importance-weighted draws (its prior N(0, I): the cost does not depend on it), with the
      information gain of the encoder's Gaussians and of the weighted draws, for each of
      `importance_information_gains`;
    - `gnp_sweep`, only with `evaluation` given: the GNP belief that section configures (what
      a sweep's GNP ran);
    - `pf`: each particle-filter method and size.
    The GNP beliefs take `evaluation`'s other options (`gnp.evaluation.beliefs.gnp_belief`)."""
    def measure(belief: Belief, score: Callable, pf: bool) -> dict:
        _measure(belief, score, objects[:1], pf, n_updates, pool_size, seed)  # warm-up: one object, unreported
        m = _measure(belief, score, objects, pf, n_updates, pool_size, seed)
        if "gnp" in result:
            m["ratio"] = _ratios(m, result["gnp"])
        return m

    ev = evaluation or EvaluationConfig()
    box = None  # a GNP whose q lives on the prior box needs one (its cost does not depend on it)
    if model.bounded:
        box = model.gnp.latent_box(Box(torch.as_tensor(prior_low), torch.as_tensor(prior_high)))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    blas = threadpool_limits(1)
    result: dict = {}
    try:
        result["gnp"] = measure(gnp_belief(ev, model, seed, box, **ONE_PASS), info_gain.score, False)
        for ig in importance_information_gains:
            result[IMPORTANCE_KEYS[ig]] = {
                str(k): measure(gnp_belief(ev, model, seed, box, **front_options(k) | {"information_gain": ig}),
                                info_gain.score, False)
                for k in importance_samples}
        if evaluation is not None:
            result["gnp_sweep"] = measure(gnp_belief(evaluation, model, seed, box), info_gain.score, False)
        pf: dict[str, dict] = {}
        for method in methods:
            pf[method] = {}
            for n in n_particles:
                belief = ParticleFilter(likelihood, prior_low, prior_high, n, method, seed)
                pf[method][str(n)] = measure(belief, bald.score, True)
        result["pf"] = pf
    finally:
        torch.set_num_threads(threads)
        blas.restore_original_limits()
    result["config"] = {
        "threads": 1, "n_objects": len(objects), "n_updates": n_updates, "pool_size": pool_size,
        "n_particles": list(n_particles), "methods": list(methods),
        "importance_samples": list(importance_samples), "torch": torch.__version__,
    }
    if evaluation is not None:
        result["config"]["evaluation"] = evaluation.model_dump(mode="json")
    return result


def random_problem(
    n_objects: int = 2, n_grasps: int = 200, seed: int = 0
) -> tuple[GNPModel, Likelihood, list[BenchObject]]:
    """A randomly initialised GNP of the default sizes (`ModelConfig()`), its decoder as the PF
    likelihood on the box [-1, 1]^d (on precomputed decoder features), and objects with random
    grasp embeddings labelled by the decoder at a random point of the box.

    The latent weights and output gain are scaled up so that, as in a trained model, p(stable)
    depends on z and particle weights degenerate with data; the output bias makes the median
    p(stable) 0.5.
    """
    with torch.random.fork_rng(), torch.no_grad():
        torch.manual_seed(seed)
        gnp = GNP(ModelConfig()).eval()
        decoder = gnp.decoder
        nn.init.normal_(decoder.latent_layer.weight)
        decoder.rest[-1].weight.mul_(10)

        def box(n: int) -> Tensor:
            return torch.rand(n, decoder.latent_dim) * 2 - 1

        xs = [torch.randn(n_grasps, gnp.embedder.embedding_dim) for _ in range(n_objects)]
        decoder.rest[-1].bias -= gnp.logits(xs[0], box(1000)).median()

        @torch.no_grad()
        def likelihood(params: Tensor, h: Tensor) -> Tensor:
            return decoder.logits(h, params).sigmoid()

        objects = []
        for x in xs:
            h = decoder.grasp_features(x)
            objects.append(BenchObject(x, h, torch.bernoulli(likelihood(box(1), h)[0])))
    return GNPModel(gnp), likelihood, objects


def run_on_dataset(dataset_root: str, bundle: str, family: str | None = None, n_objects: int = 100,
                   **kwargs) -> dict:
    """`run` on real test objects (their candidate pools) with trained models: a registry URI
    of a GNP (`models:/gnp-boxes-gnp@champion`) or a bundle file (`run_on_tests`)."""
    from gnp.evaluation.runner import prepare
    if str(bundle).startswith("models:/"):  # a registered GNP and its observation model
        from gnp.models.registry import load_pair

        gnp, observation = load_pair(str(bundle))
    else:  # an offline bundle file (`gnp.models.bundle`)
        from gnp.models.bundle import load_bundle

        gnp, observation = load_bundle(bundle)
    tests = prepare(dataset_root, gnp, observation, n_objects, None if family is None else (family,))
    result = run_on_tests(tests, gnp, observation, **kwargs)
    result["config"] |= {"dataset": str(dataset_root), "models": str(bundle)}
    return result


def run_on_tests(tests: TestSet, gnp: GNP, observation: ObservationModel, **kwargs) -> dict:
    """`run` on prepared test objects (their candidate pools, `gnp.evaluation.runner.prepare`).

    The PF prior box spans every object's CoM box (normalised bounding box of its cloud) and
    the full mass and friction ranges.
    """
    objects = [BenchObject(g.pool_inputs, p.pool_inputs, torch.as_tensor(g.pool_labels, dtype=torch.float32))
               for g, p in zip(tests.gnp, tests.pf, strict=True)]
    low = torch.stack([b[0] for b in tests.prior_boxes]).min(0).values
    high = torch.stack([b[1] for b in tests.prior_boxes]).max(0).values
    return run(GNPModel(gnp), ObservationLikelihood(observation), objects, low, high, **kwargs)


def run_on_sweep(cfg: Config, dataset_root: str | Path, family: str, gnp: GNP,
                 observation: ObservationModel) -> dict:
    """`run` for the front of a sweep of `cfg` (`gnp.evaluation.front`), on its models and the
    first of its family's test objects (`SWEEP_BENCH`): the sweep's GNP (`gnp_sweep`), the
    one-pass GNP, each K of `front_importance_samples` with the weighted draws' information gain
    (as the front's GNPs, `gnp.evaluation.beliefs.front_options`) and each PF algorithm × count."""
    from gnp.evaluation.runner import prepare

    ev = cfg.evaluation
    n = SWEEP_BENCH["n_objects"] if ev.max_objects is None else min(SWEEP_BENCH["n_objects"], ev.max_objects)
    tests = prepare(dataset_root, gnp, observation, n, (family,))
    return run_on_tests(tests, gnp, observation, n_particles=ev.particle_counts, methods=ev.pf_algorithms,
                        n_updates=SWEEP_BENCH["n_updates"], pool_size=SWEEP_BENCH["pool_size"],
                        seed=cfg.seed, importance_samples=ev.front_importance_samples, evaluation=ev,
                        importance_information_gains=("weighted",))
