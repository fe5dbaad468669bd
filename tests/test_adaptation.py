"""The adaptation protocol: a random first grasp, fresh pools of unused candidates, no candidate
acquired twice, only the chosen labels revealed, and replay giving the belief exactly the
recorded grasps in their order."""

from __future__ import annotations

import numpy as np
import torch
from inference_toys import HIGH, LOW, Logistic, ToyGNP

from gnp.config import GraspConfig
from gnp.evaluation.adaptation import ObjectGrasps, adapt
from gnp.inference import AmortizedBelief, ParticleFilter

TASK = Logistic(a=4.0, b=0.5)
FORCES = GraspConfig().force


def toy_object(n_eval: int = 40, n_pool: int = 60, seed: int = 0) -> ObjectGrasps:
    g = torch.Generator().manual_seed(seed)
    theta = torch.tensor([[0.4, -0.3]])
    x_eval, x_pool = torch.randn(n_eval, 2, generator=g), torch.randn(n_pool, 2, generator=g)
    label = lambda x: torch.bernoulli(TASK(theta, x)[0], generator=g).numpy()  # noqa: E731
    force = lambda n: np.linspace(5.0, 20.0, n)  # noqa: E731
    return ObjectGrasps("toy", x_eval, label(x_eval), force(n_eval), x_pool, label(x_pool),
                        force(n_pool))


class Recording(ParticleFilter):
    """A particle filter that remembers which grasps it was shown, in order."""

    def reset(self) -> None:
        super().reset()
        self.shown: list[torch.Tensor] = []

    def update(self, grasps: torch.Tensor, labels: torch.Tensor) -> None:
        self.shown.append(grasps.clone())
        super().update(grasps, labels)


def belief() -> Recording:
    return Recording(TASK, LOW, HIGH, 200, pf_algorithm="ibis", seed=0)


def test_each_strategy_acquires_distinct_candidates_and_scores_the_chosen_steps():
    obj = toy_object()
    for strategy in ("random", "ig"):
        b = belief()
        records, acquired = adapt(b, obj, strategy, n_steps=12, steps={0, 1, 5, 12},
                                  pool_size=6, seed=3, force_range=FORCES)
        assert len(acquired) == 12 and len(set(acquired)) == 12
        assert all(0 <= i < len(obj.pool_labels) for i in acquired)
        assert [r["step"] for r in records] == list(range(13))
        assert [r["step"] for r in records if r["scored"]] == [0, 1, 5, 12]
        assert all("ap" in r for r in records if r["scored"])
        assert all("ap" not in r for r in records if not r["scored"])
        shown = torch.cat(b.shown)
        assert torch.equal(shown, obj.pool_inputs[acquired])
        assert torch.equal(b.labels.float(), torch.as_tensor(obj.pool_labels[acquired]).float())


def test_the_first_grasp_is_random_whatever_the_strategy():
    """Step 1 draws from the whole pool with the seeded generator, not from the strategy."""
    obj = toy_object()
    firsts = {s: adapt(belief(), obj, s, n_steps=1, steps={1}, pool_size=6, seed=11,
                       force_range=FORCES)[1][0] for s in ("random", "ig")}
    assert firsts["random"] == firsts["ig"] == np.random.default_rng(11).choice(len(obj.pool_labels))
    drawn = {adapt(belief(), obj, "ig", n_steps=1, steps={1}, pool_size=6, seed=s,
                   force_range=FORCES)[1][0] for s in range(12)}
    assert len(drawn) > 6, drawn


def test_no_candidate_is_acquired_twice_until_the_pool_is_used_up():
    """As many steps as candidates: every candidate exactly once, the last pools smaller than
    `pool_size` because only unused candidates are drawn."""
    obj = toy_object(n_pool=9)
    for strategy in ("random", "ig"):
        _, acquired = adapt(belief(), obj, strategy, n_steps=9, steps={9}, pool_size=4, seed=2,
                            force_range=FORCES)
        assert sorted(acquired) == list(range(9)), strategy


def test_replay_feeds_the_recorded_grasps_in_order():
    obj = toy_object()
    _, acquired = adapt(belief(), obj, "ig", n_steps=8, steps={8}, pool_size=6, seed=5,
                        force_range=FORCES)
    b = belief()
    records, replayed = adapt(b, obj, "ig", n_steps=8, steps={8}, pool_size=6, seed=99,
                              force_range=FORCES, replay=acquired)
    assert replayed == acquired
    assert torch.equal(torch.cat(b.shown), obj.pool_inputs[acquired])


def test_a_particle_filter_replaying_the_gnps_grasps_sees_them_in_the_gnps_order():
    """The paper's protocol (`pf_sources: replay`): the GNP chooses by information gain on its
    own inputs; the filter, on its own inputs of the same candidates, is given those candidates
    one at a time in the GNP's order, with their labels, whatever its seed."""
    gnp_obj = toy_object()
    torch.manual_seed(0)
    gnp = AmortizedBelief(ToyGNP().eval(), seed=0)
    _, chosen = adapt(gnp, gnp_obj, "ig", n_steps=10, steps={10}, pool_size=6, seed=5,
                      force_range=FORCES)
    assert gnp.n_observed == 10 and len(set(chosen)) == 10
    pf_obj = ObjectGrasps("toy", 3 * gnp_obj.eval_inputs, gnp_obj.eval_labels, gnp_obj.eval_forces,
                          3 * gnp_obj.pool_inputs, gnp_obj.pool_labels, gnp_obj.pool_forces)
    for seed in (5, 123):
        pf = belief()
        _, replayed = adapt(pf, pf_obj, "ig", n_steps=10, steps={10}, pool_size=6, seed=seed,
                            force_range=FORCES, replay=chosen)
        assert replayed == chosen
        assert [int((pf_obj.pool_inputs == g).all(1).nonzero()) for g in pf.shown] == chosen
        assert pf.labels.tolist() == gnp_obj.pool_labels[chosen].tolist()
