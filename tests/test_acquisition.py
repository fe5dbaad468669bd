"""Acquisition and planning against brute force (explicit loops), bad input, and the benchmark."""

from __future__ import annotations

import math

import pytest
import torch
from inference_toys import HIGH, LOW, Logistic, ToyGNP

from gnp.acquisition import bald, choose, info_gain, score
from gnp.bench import inference as bench
from gnp.config import GraspConfig
from gnp.inference import AmortizedBelief, ParticleFilter
from gnp.planning import expected_reward, min_force, most_feasible, normalised_regret

TASK = Logistic(a=4.0, b=0.5)
FORCES = GraspConfig().force
F_MAX = FORCES[1]


pytestmark = pytest.mark.usefixtures("one_thread")


def data(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, 2, generator=g) * 2
    return x, torch.bernoulli(TASK(torch.tensor([[0.4, -0.3]]), x)[0], generator=g)


def gnp_belief(n_observed: int, seed: int = 0, **kwargs) -> AmortizedBelief:
    torch.manual_seed(seed)
    belief = AmortizedBelief(ToyGNP().eval(), seed=seed, **kwargs)
    if n_observed:
        belief.update(*data(n_observed, seed))
    return belief


def pf_belief(n_observed: int, seed: int = 0, n: int = 400) -> ParticleFilter:
    belief = ParticleFilter(TASK, LOW, HIGH, n, pf_algorithm="ibis", seed=seed)
    if n_observed:
        belief.update(*data(n_observed, seed))
    return belief


def entropy(sigma: torch.Tensor) -> float:
    return sum(0.5 * math.log(2 * math.pi * math.e) + math.log(float(s)) for s in sigma)


@torch.no_grad()
def brute_force_ig(belief: AmortizedBelief, history, candidates, z) -> list[float]:
    """Eq. 2 with explicit loops: re-encode the whole history plus (a, y) for each a and y."""
    model = belief.model
    x, y = history
    h0 = entropy(model.posterior(x, y)[1]) if x.shape[0] else entropy(torch.ones(2))
    gains = []
    for j in range(candidates.shape[0]):
        a = candidates[j : j + 1]
        p1 = 0.0
        for k in range(z.shape[0]):
            p1 += float(model.logits(a, z[k : k + 1]).sigmoid()) / z.shape[0]
        expected = 0.0
        for label, p in ((0.0, 1 - p1), (1.0, p1)):
            sigma = model.posterior(torch.cat([x, a]), torch.cat([y, torch.tensor([label])]))[1]
            expected += p * entropy(sigma)
        gains.append(h0 - expected)
    return gains


def brute_force_mutual_information(ps: list[list[float]], w: torch.Tensor) -> list[float]:
    """I(y; θ) per candidate by explicit sums: `ps[j][i]` = p(stable | a_j, θ_i), weights `w`."""
    def h(p: float) -> float:
        return -sum(q * math.log(q) for q in (p, 1 - p) if q > 0)

    gains = []
    for pj in ps:
        marginal = sum(float(w[i]) * pj[i] for i in range(len(pj)))
        gains.append(h(marginal) - sum(float(w[i]) * h(pj[i]) for i in range(len(pj))))
    return gains


# --- information gain ---------------------------------------------------------------------------

@pytest.mark.parametrize("n_observed", [0, 6])
def test_information_gain_equals_brute_force(n_observed):
    belief = gnp_belief(n_observed, seed=n_observed)
    history = data(n_observed, n_observed) if n_observed else (torch.zeros(0, 2), torch.zeros(0))
    candidates, _ = data(7, seed=99)
    state = belief.generator.get_state()
    gains = info_gain.score(belief, candidates, n_samples=32)
    belief.generator.set_state(state)
    expected = brute_force_ig(belief, history, candidates, belief.sample(32))
    assert gains.shape == (7,)
    assert torch.allclose(gains, torch.tensor(expected, dtype=torch.float64), atol=1e-5)
    at_mean = info_gain.score(belief, candidates, prediction="mean")
    expected = brute_force_ig(belief, history, candidates, belief.mean()[None])
    assert torch.allclose(at_mean, torch.tensor(expected, dtype=torch.float64), atol=1e-5)


def test_information_gain_is_never_negative():
    """The toy encoder never widens q(z | D) with more data, so every IG must be ≥ 0."""
    lowest = math.inf
    for seed in range(30):
        belief = gnp_belief(seed % 8, seed=seed)
        g = torch.Generator().manual_seed(1000 + seed)
        candidates = torch.randn(20, 2, generator=g) * 3
        lowest = min(lowest, float(info_gain.score(belief, candidates).min()))
    assert lowest > -1e-5


def test_bald_equals_brute_force_and_is_non_negative():
    belief = pf_belief(8, seed=1)
    candidates, _ = data(6, seed=50)
    ps = [[float(TASK(belief.particles[i : i + 1], candidates[j : j + 1])) for i in range(400)]
          for j in range(6)]
    expected = brute_force_mutual_information(ps, belief.weights())
    gains = bald.score(belief, candidates)
    assert torch.allclose(gains, torch.tensor(expected, dtype=torch.float64), atol=1e-6)
    for seed in range(20):
        pool = torch.randn(20, 2, generator=torch.Generator().manual_seed(seed)) * 3
        assert float(bald.score(pf_belief(seed % 5, seed=seed, n=200), pool).min()) > -1e-12


@pytest.mark.parametrize("n_observed", [0, 6])
def test_weighted_information_gain_is_the_mutual_information_of_the_weighted_draws(n_observed):
    """`information_gain="weighted"`: IG is I(y; z) under the belief's importance-weighted draws
    (before a grasp, q's prior draws with equal weights), by explicit loops, and never negative."""
    belief = gnp_belief(n_observed, seed=n_observed, importance_samples=64,
                        information_gain="weighted")
    candidates, _ = data(5, seed=98)
    state = belief.generator.get_state()
    gains = info_gain.score(belief, candidates)
    belief.generator.set_state(state)
    z, w = belief.weighted_draws()
    if n_observed:
        assert not torch.allclose(w, torch.full_like(w, 1 / 64)), "the history weights the draws"

    with torch.inference_mode():
        ps = [[float(belief.model.logits(candidates[j : j + 1], z[k : k + 1]).sigmoid())
               for k in range(64)] for j in range(5)]
    expected = brute_force_mutual_information(ps, w)
    assert torch.allclose(gains, torch.tensor(expected, dtype=torch.float64), atol=1e-6)
    assert float(gains.min()) > -1e-12
    encoder = gnp_belief(n_observed, seed=n_observed, importance_samples=64)
    assert not torch.allclose(info_gain.score(encoder, candidates), gains), \
        "the default measures the encoder's Gaussian posteriors"


@pytest.mark.parametrize("n_observed", [0, 6])
def test_unscented_information_gain_is_the_mutual_information_of_the_sigma_points(n_observed):
    """`information_gain="unscented"`: IG is I(y; z) under q's 2d sigma points μ ± √d σᵢ eᵢ with
    equal weights (explicit loops), deterministic and never negative."""
    belief = gnp_belief(n_observed, seed=n_observed, information_gain="unscented")
    candidates, _ = data(5, seed=97)
    gains = info_gain.score(belief, candidates)
    mu, sigma = belief.posterior()
    d = mu.shape[0]
    points = [mu + sign * math.sqrt(d) * sigma[i] * torch.eye(d)[i] for sign in (1, -1)
              for i in range(d)]
    with torch.inference_mode():
        ps = [[float(belief.model.logits(candidates[j : j + 1], z[None]).sigmoid()) for z in points]
              for j in range(5)]
    w = torch.full((2 * d,), 1 / (2 * d), dtype=torch.float64)
    expected = brute_force_mutual_information(ps, w)
    assert torch.allclose(gains, torch.tensor(expected, dtype=torch.float64), atol=1e-6)
    assert torch.equal(gains, info_gain.score(belief, candidates)) and float(gains.min()) > -1e-12


@pytest.mark.parametrize(("mean", "var"), [(0.0, 0.0), (0.0, 4.0), (1.5, 0.5), (-3.0, 9.0), (4.0, 0.1)])
def test_logit_gaussian_mutual_information_matches_monte_carlo(mean: float, var: float) -> None:
    """The quadrature of I(y; f), f ~ N(mean, var), y ~ Bernoulli(σ(f)), is within 0.002 nats of
    a Monte Carlo estimate, and 0 without spread."""
    g = torch.Generator().manual_seed(0)
    f = mean + math.sqrt(var) * torch.randn(400_000, generator=g, dtype=torch.float64)
    p = torch.sigmoid(f)
    exact = bald.binary_entropy(p.mean()) - bald.binary_entropy(p).mean()
    closed = bald.logit_gaussian_mutual_information(torch.tensor(mean), torch.tensor(var))
    assert abs(float(closed) - float(exact)) < 0.002
    if var == 0:
        assert abs(float(closed)) < 1e-12


@pytest.mark.parametrize("n_observed", [0, 6])
def test_linearised_information_gain_is_the_closed_form_of_the_decoders_gradient(n_observed):
    """`information_gain="linearised"`: the decoder's gradient in z at q's mean is the exact
    one (autograd), and IG is the Gaussian-logit mutual information of N(f(μ), Σ Jᵢ² σᵢ²)."""
    from gnp.inference.models import GNPModel
    from gnp.model_config import ModelConfig
    from gnp.models.gnp import GNP

    belief = gnp_belief(n_observed, seed=n_observed, information_gain="linearised")
    candidates, _ = data(5, seed=97)
    mu, sigma = belief.posterior()
    logit, grad = belief.model.linearised_logits(candidates, mu)
    expected = bald.logit_gaussian_mutual_information(logit, (grad**2) @ (sigma**2))
    assert torch.allclose(info_gain.score(belief, candidates), expected)
    torch.manual_seed(0)
    gnp = GNP(ModelConfig(decoder_widths=(16, 8, 8))).eval()
    x, z = torch.randn(4, gnp.embedder.embedding_dim), torch.randn(gnp.decoder.latent_dim)
    f, j = GNPModel(gnp).linearised_logits(x, z)
    zz = z.clone().requires_grad_(True)
    autograd = torch.stack([torch.autograd.grad(gnp.logits(x[k : k + 1], zz[None])[0, 0], zz)[0]
                            for k in range(4)])
    torch.testing.assert_close(f, gnp.logits(x, z[None])[0].detach())
    torch.testing.assert_close(j, autograd)


def test_outcome_features_are_the_point_features_of_either_label():
    """`Encoder.outcome_features` (information gain's hypothetical posteriors) equals
    `point_features` with every label 0, then 1."""
    from gnp.models.components.encoder import Encoder

    torch.manual_seed(0)
    for widths in ((16,), (16, 8)):
        encoder = Encoder(6, widths, (8,), 5, "max_mean")
        x = torch.randn(3, 4, 6)
        expected = torch.stack([encoder.point_features(x, torch.full((3, 4), float(y)))
                                for y in (0, 1)])
        torch.testing.assert_close(encoder.outcome_features(x), expected)


def test_weighted_information_gain_needs_the_importance_weights():
    with pytest.raises(ValueError, match="importance_samples"):
        AmortizedBelief(ToyGNP(), information_gain="weighted")
    with pytest.raises(ValueError, match="information_gain must be one of"):
        AmortizedBelief(ToyGNP(), importance_samples=8, information_gain="bald")


def test_ig_strategy_dispatches_on_the_belief_and_choose_takes_the_argmax():
    candidates, _ = data(20, seed=7)
    rng = torch.Generator().manual_seed(0)
    pf = pf_belief(5)
    assert choose("ig", pf, candidates, rng) == int(bald.score(pf, candidates).argmax())
    gnp = gnp_belief(5, method="mean")
    assert choose("ig", gnp, candidates, rng) == int(
        info_gain.score(gnp, candidates, prediction="mean").argmax()
    )
    assert torch.equal(score(lambda b, c: c[:, 0], pf, candidates), candidates[:, 0])


def test_random_strategy_is_uniform():
    candidates = torch.zeros(4, 2)
    rng = torch.Generator().manual_seed(0)
    belief = pf_belief(0)
    picks = [choose("random", belief, candidates, rng) for _ in range(400)]
    counts = torch.bincount(torch.tensor(picks), minlength=4)
    assert int(counts.min()) > 70


@pytest.mark.parametrize("strategy", ["random", "ig"])
@pytest.mark.parametrize("make", [gnp_belief, pf_belief], ids=["gnp", "pf"])
def test_empty_pools_are_rejected(strategy, make):
    with pytest.raises(ValueError, match="candidate pool is empty"):
        choose(strategy, make(2), torch.zeros(0, 2), torch.Generator())


def test_unknown_strategy_and_wrong_pool_shape_are_rejected():
    with pytest.raises(ValueError, match="strategy"):
        score("greedy", pf_belief(0), torch.zeros(3, 2))
    with pytest.raises(ValueError, match="features"):
        info_gain.score(gnp_belief(3), torch.zeros(3, 5))
    with pytest.raises(ValueError, match=r"\[n, Dx\]"):
        info_gain.score(gnp_belief(3), torch.zeros(3))
    with pytest.raises(TypeError):
        bald.score(gnp_belief(3), torch.zeros(3, 2))


# --- planners -----------------------------------------------------------------------------------

@pytest.mark.parametrize("make", [gnp_belief, pf_belief], ids=["gnp", "pf"])
def test_most_feasible_is_the_brute_force_argmax_under_the_limit(make):
    belief = make(6)
    candidates, _ = data(30, seed=11)
    forces = torch.linspace(5, 20, 30)
    for limit in (10.0, 15.0, 20.0):
        state = belief.generator.get_state()
        chosen = most_feasible(belief, candidates, forces, limit)
        belief.generator.set_state(state)
        p = belief.predict(candidates)
        best = max((j for j in range(30) if forces[j] <= limit), key=lambda j: float(p[j]))
        assert chosen == best and forces[chosen] <= limit
    assert most_feasible(belief, candidates, forces, 4.0) is None
    with pytest.raises(ValueError, match="forces"):
        most_feasible(belief, candidates, forces[:5], 20.0)
    with pytest.raises(ValueError, match="empty"):
        most_feasible(belief, candidates[:0], forces[:0], 20.0)


@pytest.mark.parametrize("planner", ["mc", "ml"])
@pytest.mark.parametrize("make", [gnp_belief, pf_belief], ids=["gnp", "pf"])
def test_min_force_is_the_brute_force_argmax_of_expected_reward(make, planner):
    belief = make(6)
    candidates, _ = data(40, seed=12)
    forces = 5 + 15 * torch.rand(40, generator=torch.Generator().manual_seed(3))
    state = belief.generator.get_state()
    chosen = min_force(belief, candidates, forces, FORCES, planner=planner)
    belief.generator.set_state(state)
    params = belief.sample(128) if planner == "mc" else belief.mean()[None]
    rewards = []
    for j in range(40):
        p = sum(
            float(belief.probabilities(params[k : k + 1], candidates[j : j + 1]))
            for k in range(params.shape[0])
        ) / params.shape[0]
        rewards.append(p * (F_MAX - float(forces[j])) + (1 - p) * -F_MAX)
    assert chosen == max(range(40), key=rewards.__getitem__)
    with pytest.raises(ValueError, match="planner"):
        min_force(belief, candidates, forces, FORCES, planner="greedy")


def test_expected_reward_and_regret():
    p = torch.tensor([1.0, 0.0, 0.5])
    forces = torch.tensor([5.0, 10.0, 20.0])
    assert expected_reward(p, forces, F_MAX).tolist() == [15.0, -20.0, -10.0]
    labels = torch.tensor([0, 1, 1])
    assert normalised_regret(forces, labels, 1, FORCES) == 0.0
    assert normalised_regret(forces, labels, 2, FORCES) == pytest.approx(10 / 15)
    assert normalised_regret(forces, labels, 0, FORCES) == pytest.approx((10 + 20) / 15)
    assert normalised_regret(forces, torch.zeros(3), 0, FORCES) is None


def test_reward_and_regret_scale_come_from_the_force_range():
    """F_max is the range's top and the regret's scale its width: 5–20 N gives 20 and 15, another
    range other numbers, and a single force no regret for a stable choice."""
    p = torch.tensor([1.0, 0.0])
    forces = torch.tensor([12.0, 30.0])
    assert expected_reward(p, forces, 40.0).tolist() == [28.0, -40.0]
    labels = torch.tensor([1, 1])
    assert normalised_regret(forces, labels, 1, (10.0, 40.0)) == pytest.approx(18 / 30)
    assert normalised_regret(torch.tensor([5.0, 5.0]), labels, 0, (5.0, 5.0)) == 0.0


# --- benchmark ----------------------------------------------------------------------------------

def test_benchmark_reports_update_and_ig_times():
    model, likelihood, objects = bench.random_problem(n_objects=1, n_grasps=30)
    result = bench.run(
        model, likelihood, objects, [-1.0] * 5, [1.0] * 5, n_particles=(10, 100), n_updates=2,
        pool_size=5, importance_samples=(64,),
    )
    assert set(result) == {"gnp", "gnp_importance", "gnp_importance_weighted_ig", "pf", "config"}
    stats = {"wall_mean", "wall_std", "wall_median", "cpu_mean", "cpu_std", "cpu_median", "n"}
    assert set(result["gnp"]) == {"update", "ig"} and set(result["gnp"]["update"]) == stats
    for key in ("gnp_importance", "gnp_importance_weighted_ig"):
        weighted = result[key]["64"]
        assert set(weighted["update"]) == stats and weighted["update"]["n"] == 2
        assert all(v > 0 for v in weighted["ratio"].values())
    assert set(result["pf"]) == {"sis", "ibis"}
    for pf_algorithm in ("sis", "ibis"):
        assert set(result["pf"][pf_algorithm]) == {"10", "100"}
        entry = result["pf"][pf_algorithm]["100"]
        assert set(entry["update"]) == stats and entry["update"]["n"] == 2
        assert set(entry["ratio"]) == {"update_wall", "update_cpu", "ig_wall", "ig_cpu"}
        assert all(v > 0 for v in entry["ratio"].values())
    assert result["config"]["threads"] == 1


def test_benchmark_times_the_gnp_belief_a_config_sets():
    """With a config's `evaluation` section the bench adds the belief that section sets
    (`gnp_sweep`), and its K-draw GNPs take only the information gains asked for."""
    from gnp.config import EvaluationConfig

    model, likelihood, objects = bench.random_problem(n_objects=1, n_grasps=30)
    evaluation = EvaluationConfig(gnp_importance_samples=32, gnp_information_gain="weighted")
    result = bench.run(model, likelihood, objects, [-1.0] * 5, [1.0] * 5, n_particles=(10,), methods=("sis",),
                       n_updates=2, pool_size=5, importance_samples=(16,), evaluation=evaluation,
                       importance_information_gains=("weighted",))
    assert set(result) == {"gnp", "gnp_importance_weighted_ig", "gnp_sweep", "pf", "config"}
    assert result["gnp_sweep"]["update"]["n"] == 2 and set(result["gnp_sweep"]["ratio"]) == {
        "update_wall", "update_cpu", "ig_wall", "ig_cpu"}
    assert result["config"]["evaluation"]["gnp_importance_samples"] == 32
