"""The adaptation protocol: a random first grasp, fresh pools of unused candidates, no candidate
acquired twice, only the chosen labels revealed, and replay giving the belief exactly the
recorded grasps in their order."""

from __future__ import annotations

import numpy as np
import torch
from inference_toys import HIGH, LOW, Logistic

from gnp.evaluation.adaptation import ObjectGrasps, adapt
from gnp.inference import ParticleFilter

TASK = Logistic(a=4.0, b=0.5)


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
    return Recording(TASK, LOW, HIGH, 200, method="ibis", seed=0)


def test_each_strategy_acquires_distinct_candidates_and_scores_the_chosen_steps():
    obj = toy_object()
    for strategy in ("random", "ig"):
        b = belief()
        records, acquired = adapt(b, obj, strategy, n_steps=12, steps={0, 1, 5, 12},
                                  pool_size=6, seed=3)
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
    firsts = {s: adapt(belief(), obj, s, n_steps=1, steps={1}, pool_size=6, seed=11)[1][0]
              for s in ("random", "ig")}
    assert firsts["random"] == firsts["ig"]
    drawn = {adapt(belief(), obj, "ig", n_steps=1, steps={1}, pool_size=6, seed=s)[1][0]
             for s in range(12)}
    assert len(drawn) > 6, drawn


def test_replay_feeds_the_recorded_grasps_in_order():
    obj = toy_object()
    _, acquired = adapt(belief(), obj, "ig", n_steps=8, steps={8}, pool_size=6, seed=5)
    b = belief()
    records, replayed = adapt(b, obj, "ig", n_steps=8, steps={8}, pool_size=6, seed=99,
                              replay=acquired)
    assert replayed == acquired
    assert torch.equal(torch.cat(b.shown), obj.pool_inputs[acquired])
