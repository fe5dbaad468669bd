"""Beliefs: particle filters against a grid-exact posterior, the amortized belief, bad input."""

from __future__ import annotations

import copy
import math
import warnings

import pytest
import torch
from inference_toys import HIGH, LOW, Grid, Logistic, ToyGNP, train

from gnp.inference import AmortizedBelief, DegenerateWeightsWarning, ParticleFilter
from gnp.inference.belief import logit_moments
from gnp.inference.importance import effective_sample_size, importance_sample, log_prior
from gnp.inference.moves import IndependentMH, RandomWalkMH, fit_gaussian
from gnp.inference.resampling import ess, normalise, support, systematic
from gnp.models.components.support import BoxLogit

TASK = Logistic(a=4.0, b=0.5)
X_SCALE = 2.0


pytestmark = pytest.mark.usefixtures("one_thread")


def observations(n: int, seed: int, theta=(0.4, -0.3)) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, 2, generator=g) * X_SCALE
    return x, torch.bernoulli(TASK(torch.tensor([theta]), x)[0], generator=g)


# --- resampling ---------------------------------------------------------------------------------

def test_systematic_resampling_copies_each_particle_floor_or_ceil_of_n_w():
    g = torch.Generator().manual_seed(0)
    log_w = torch.randn(1000, generator=g, dtype=torch.float64) * 3
    log_w[::7] = -torch.inf
    w = normalise(log_w)
    counts = torch.bincount(systematic(log_w, g), minlength=1000).to(torch.float64)
    assert counts.sum() == 1000
    assert bool(((counts >= torch.floor(1000 * w)) & (counts <= torch.ceil(1000 * w))).all())
    assert bool((counts[::7] == 0).all())


def test_ess_is_one_over_sum_of_squared_weights():
    log_w = torch.tensor([0.0, -1.0, -2.0, -700.0])
    w = normalise(log_w)
    assert ess(log_w) == pytest.approx(1 / float((w * w).sum()))
    assert ess(torch.zeros(50)) == pytest.approx(50)


# --- MCMC kernels -------------------------------------------------------------------------------

@pytest.mark.parametrize("kernel", [IndependentMH(), RandomWalkMH()])
def test_kernels_leave_the_posterior_invariant(kernel):
    """Particles drawn from the (grid) posterior stay distributed as the posterior."""
    x, y = observations(20, seed=3)
    grid = Grid(TASK, 401)
    grid.update(x, y)
    g = torch.Generator().manual_seed(1)
    n = 20000
    cell = 2 / 400
    idx = torch.multinomial(grid.weights(), n, replacement=True, generator=g)
    jitter = (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5) * cell
    theta = (grid.points[idx] + jitter).clamp(-1, 1).float()
    pf = ParticleFilter(TASK, LOW, HIGH, n)
    box = pf.box

    def score(p):
        return pf.log_likelihood(p, x, y.double())

    log_lik = score(theta)
    fit = fit_gaussian(theta, torch.full((n,), 1 / n, dtype=torch.float64))
    accepted = 0.0
    for _ in range(10):
        theta, log_lik, acc = kernel(theta, log_lik, score, fit, box, g)
        accepted += float(acc.double().mean()) / 10
    mean = theta.double().mean(0)
    sd = theta.double().std(0)
    grid_sd = (grid.weights() @ (grid.points - grid.mean()) ** 2).sqrt()
    assert accepted > 0.2
    assert torch.allclose(mean, grid.mean(), atol=0.01)
    assert torch.allclose(sd, grid_sd, rtol=0.05)
    assert bool(box.contains(theta).all())


# --- particle filters against the grid posterior -------------------------------------------------

def test_ibis_matches_the_exact_posterior_where_sis_collapses():
    """10,000 particles, 50 updates of 4 grasps each: IBIS tracks the grid posterior mean and
    predictive at every step and keeps a healthy ESS; SIS's weights degenerate."""
    x, y = observations(200, seed=1)
    x_test, _ = observations(30, seed=2)
    grid = Grid(TASK, 201)
    n = 10_000
    ibis = ParticleFilter(TASK, LOW, HIGH, n, pf_algorithm="ibis", seed=0)
    sis = ParticleFilter(TASK, LOW, HIGH, n, pf_algorithm="sis", seed=0)
    d_mean, d_pred = [], []
    for step in range(50):
        batch = slice(4 * step, 4 * step + 4)
        grid.update(x[batch], y[batch])
        ibis.update(x[batch], y[batch])
        sis.update(x[batch], y[batch])
        d_mean.append(float((ibis.mean().double() - grid.mean()).abs().max()))
        d_pred.append(float((ibis.predict(x_test).double() - grid.predict(x_test)).abs().max()))
    centred = grid.points - grid.mean()
    grid_cov = (grid.weights()[:, None] * centred).T @ centred
    assert max(d_mean) < 0.03, d_mean
    assert max(d_pred) < 0.02, d_pred
    assert torch.allclose(ibis.covariance().diagonal(), grid_cov.diagonal(), rtol=0.15)
    assert ibis.ess() > n / 10
    assert ibis.n_resampled > 0
    assert sis.ess() < n / 100
    assert sis.n_resampled == 0


def test_predictions_average_every_weighted_particle():
    pf = ParticleFilter(TASK, LOW, HIGH, 300, pf_algorithm="sis", seed=4)
    x, y = observations(10, seed=5)
    pf.update(x, y)
    x_test, _ = observations(7, seed=6)
    w = pf.weights()
    per_particle = [TASK(pf.particles[i : i + 1], x_test)[0].double() for i in range(300)]
    expected = sum(float(w[i]) * per_particle[i] for i in range(300))
    assert torch.allclose(pf.predict(x_test).double(), expected, atol=1e-6)
    assert torch.allclose(pf.mean().double(), w @ pf.particles.double(), atol=1e-6)


def test_support_merges_duplicates_and_skips_only_negligible_weight():
    particles = torch.tensor([[0.0, 1.0], [2.0, 3.0], [0.0, 1.0], [5.0, 5.0], [7.0, 7.0]])
    weights = torch.tensor([0.25, 0.5, 0.25 - 1e-12, 1e-12, 0.0], dtype=torch.float64)
    kept, w = support(particles, weights, tolerance=1e-9)
    assert {tuple(p.tolist()) for p in kept} == {(0.0, 1.0), (2.0, 3.0)}
    assert float(w.sum()) == pytest.approx(1.0, abs=1e-9)
    assert float(w[[tuple(p.tolist()) for p in kept].index((0.0, 1.0))]) == pytest.approx(0.5)
    pf = ParticleFilter(TASK, LOW, HIGH, 2000, pf_algorithm="ibis", seed=1)
    pf.update(*observations(15, seed=2))
    assert pf.n_resampled > 0
    x_test, _ = observations(9, seed=3)
    full = pf.weights() @ TASK(pf.particles, x_test).double()
    assert (pf.predict(x_test).double() - full).abs().max() < 1e-6  # float32 predictions


def test_reset_returns_to_the_prior_particles():
    pf = ParticleFilter(TASK, LOW, HIGH, 500, seed=2)
    start = pf.particles.clone()
    pf.update(*observations(30, seed=0))
    pf.reset()
    assert torch.equal(pf.particles, start) and pf.ess() == pytest.approx(500)
    assert pf.grasps is None and pf.labels.numel() == 0


def test_impossible_observation_is_reported_not_nan():
    """A likelihood that gives every particle p = 0 for the observed label."""
    pf = ParticleFilter(lambda p, g: torch.zeros(p.shape[0], g.shape[0]), LOW, HIGH, 100)
    before = pf.weights().clone()
    with pytest.warns(DegenerateWeightsWarning, match="every particle"):
        pf.update(torch.zeros(2, 2), torch.tensor([1, 1]))
    assert pf.n_degenerate == 2
    assert torch.allclose(pf.weights(), before)
    for value in (pf.mean(), pf.predict(torch.zeros(3, 2)), torch.tensor(pf.ess()),
                  torch.tensor(pf.entropy())):
        assert bool(torch.isfinite(value).all())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pf.update(torch.zeros(1, 2), torch.tensor([0]))  # p(y = 0) = 1: fine
    assert pf.n_degenerate == 2


def test_near_impossible_observations_keep_weights_finite():
    """Sharp likelihoods that underflow to 0/1 in float32 for most particles."""
    sharp = Logistic(a=500.0)
    pf = ParticleFilter(sharp, LOW, HIGH, 1000, pf_algorithm="ibis")
    x, y = observations(40, seed=8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateWeightsWarning)
        pf.update(x, 1 - y)
    assert bool(torch.isfinite(pf.weights()).all()) and math.isfinite(pf.ess())
    assert bool(torch.isfinite(pf.predict(x)).all())


# --- amortized belief ---------------------------------------------------------------------------

def test_incremental_updates_equal_one_pass_over_the_history():
    torch.manual_seed(0)
    model = ToyGNP().eval()
    belief = AmortizedBelief(model)
    x, y = observations(12, seed=0)
    for batch in (slice(0, 1), slice(1, 5), slice(5, 12)):
        belief.update(x[batch], y[batch])
    with torch.no_grad():
        mu, sigma = model.posterior(x, y)
    assert torch.allclose(belief.posterior()[0], mu)
    assert torch.allclose(belief.posterior()[1], sigma)
    expected = torch.distributions.Normal(mu, sigma).entropy().sum()
    assert belief.entropy() == pytest.approx(float(expected), abs=1e-5)
    assert belief.n_observed == 12
    belief.reset()
    assert torch.equal(belief.posterior()[1], torch.ones(2)) and belief.pooled is None


def test_amortized_predict_monte_carlo_and_posterior_mean():
    torch.manual_seed(1)
    model = ToyGNP().eval()
    belief = AmortizedBelief(model, n_samples=16, seed=3)
    belief.update(*observations(5, seed=1))
    x_test, _ = observations(6, seed=2)
    state = belief.generator.get_state()
    mc = belief.predict(x_test)
    belief.generator.set_state(state)
    z = belief.sample(16)
    with torch.no_grad():
        expected = model.logits(x_test, z).sigmoid().mean(0)
        at_mean = model.logits(x_test, belief.mean()[None]).sigmoid()[0]
    assert torch.allclose(mc, expected)
    assert torch.allclose(belief.predict(x_test, method="mean"), at_mean)


@pytest.fixture(scope="module")
def trained_gnp() -> ToyGNP:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    return train(ToyGNP(width=32), TASK, steps=1500, generator=torch.Generator().manual_seed(0))


def toy_tasks(n: int, seed: int = 123):
    """`n` toy tasks of 20 observations each: `(x, y, x_test, grid-exact predictive of x_test)`."""
    g = torch.Generator().manual_seed(seed)
    for _ in range(n):
        _, x, y = TASK.simulate(1, 20, g)
        x, y = x[0] * X_SCALE, y[0]
        x_test = torch.randn(100, 2, generator=g) * X_SCALE
        grid = Grid(TASK, 201)
        grid.update(x, y)
        yield x, y, x_test, grid.predict(x_test)


def test_trained_gnp_approaches_the_exact_predictive(trained_gnp):
    """After 20 observations the GNP's predictive is close to the grid-exact one."""
    errors = []
    for task, (x, y, x_test, exact) in enumerate(toy_tasks(10)):
        belief = AmortizedBelief(trained_gnp, n_samples=256, seed=task)
        for i in range(20):
            belief.update(x[i : i + 1], y[i : i + 1])
        errors.append(float((belief.predict(x_test).double() - exact).abs().mean()))
    assert sum(errors) / len(errors) < 0.1, errors


def test_refining_the_posterior_recovers_what_a_poor_encoder_misses(trained_gnp):
    """`refine_steps`: gradient steps on the ELBO of the history move q(z | D) towards the
    posterior the decoder implies, so a GNP whose encoder was reset to random weights predicts
    close to the grid-exact predictive again; with 0 steps the belief is the encoder's alone."""
    poor = copy.deepcopy(trained_gnp)
    torch.manual_seed(1)
    for layer in (*poor.encoder, poor.mu):
        if isinstance(layer, torch.nn.Linear):
            layer.reset_parameters()
    errors = {0: [], 100: []}
    for task, (x, y, x_test, exact) in enumerate(toy_tasks(5)):
        for steps, error in errors.items():
            belief = AmortizedBelief(poor, n_samples=256, seed=task, refine_steps=steps)
            for i in range(0, 20, 5):
                belief.update(x[i : i + 5], y[i : i + 5])
            error.append(float((belief.predict(x_test).double() - exact).abs().mean()))
    plain, refined = (sum(e) / len(e) for e in errors.values())
    assert refined < 0.1 and refined < plain / 2, errors
    unrefined = AmortizedBelief(poor, seed=0)
    unrefined.update(x, y)
    mu, sigma = poor.head(poor.pool(poor.point_features(x, y)))
    assert torch.equal(unrefined.posterior()[0], mu) and torch.equal(unrefined.posterior()[1], sigma)


def test_importance_weights_recover_what_a_poor_encoder_misses(trained_gnp):
    """`importance_samples`: draws from the encoder's q weighted by the decoder's likelihood of
    the history under the toy's uniform prior box make the poor encoder's belief predict close to
    the grid-exact predictive; q itself (`posterior`, `entropy`) stays the encoder's."""
    poor = copy.deepcopy(trained_gnp)
    torch.manual_seed(1)
    for layer in (*poor.encoder, poor.mu):
        if isinstance(layer, torch.nn.Linear):
            layer.reset_parameters()
    box = (torch.tensor(LOW), torch.tensor(HIGH))
    errors = {0: [], 2048: []}
    for task, (x, y, x_test, exact) in enumerate(toy_tasks(5)):
        for k, error in errors.items():
            belief = AmortizedBelief(poor, n_samples=256, seed=task, importance_samples=k,
                                     prior_box=box)
            for i in range(0, 20, 5):
                belief.update(x[i : i + 5], y[i : i + 5])
            error.append(float((belief.predict(x_test).double() - exact).abs().mean()))
    plain, weighted = (sum(e) / len(e) for e in errors.values())
    assert weighted < 0.1 and weighted < plain / 2, errors
    belief = AmortizedBelief(poor, seed=0, importance_samples=512, prior_box=box)
    assert belief.ess() is None, "no weights before a grasp"
    belief.update(x, y)
    mu, sigma = poor.head(poor.pool(poor.point_features(x, y)))
    assert torch.equal(belief.posterior()[0], mu) and torch.equal(belief.posterior()[1], sigma)
    assert 1.0 <= belief.ess() <= 512
    draws = belief.sample(1000)
    assert ((draws >= box[0]) & (draws <= box[1])).all(), "no prior support outside the box"
    again = AmortizedBelief(poor, seed=0, importance_samples=512, prior_box=box)
    again.update(x, y)
    assert torch.equal(again.predict(x_test), belief.predict(x_test)), "the same seed, the same belief"
    assert torch.allclose(belief.predict(x_test, method="mean"),
                          poor.logits(x_test, belief.mean()[None])[0].sigmoid())


def test_importance_weights_are_a_normalised_distribution_with_the_prior_as_support():
    model = ToyGNP()
    g = torch.Generator().manual_seed(0)
    x, y = torch.randn(6, 2, generator=g), torch.tensor([1.0, 0, 1, 0, 1, 1])
    mu, sigma = torch.zeros(2), torch.ones(2)
    z, w = importance_sample(model, x, y, mu, sigma, 400, g)
    assert z.shape == (400, 2) and torch.isclose(w.sum(), torch.tensor(1.0, dtype=w.dtype))
    assert (w > 0).all(), "N(0, I) supports every draw"
    box = (torch.tensor([0.0]), torch.tensor([0.5]))
    z, w = importance_sample(model, x, y, mu, sigma, 400, g, box)
    outside = (z[:, 0] < 0) | (z[:, 0] > 0.5)
    assert outside.any() and (w[outside] == 0).all() and torch.isclose(w.sum(), w.new_tensor(1.0))
    assert log_prior(model, z, box)[outside].isneginf().all()
    far = (torch.tensor([10.0]), torch.tensor([11.0]))
    _, w = importance_sample(model, x, y, mu, sigma, 50, g, far)
    assert torch.equal(w, torch.full((50,), 1 / 50, dtype=w.dtype)), "no support: q alone"
    assert effective_sample_size(w) == pytest.approx(50)


# --- bad input ----------------------------------------------------------------------------------

def beliefs():
    torch.manual_seed(0)
    return [AmortizedBelief(ToyGNP().eval()), ParticleFilter(TASK, LOW, HIGH, 50)]


@pytest.mark.parametrize("belief", beliefs(), ids=["gnp", "pf"])
@pytest.mark.parametrize("labels", [[0, 2], [0.5, 1], [-1, 0], [float("nan"), 1]])
def test_labels_outside_0_1_are_rejected_by_value(belief, labels):
    with pytest.raises(ValueError, match="labels must be 0 or 1") as err:
        belief.update(torch.zeros(2, 2), torch.tensor(labels))
    bad = [v for v in labels if v not in (0, 1)]
    assert str(bad[0]) in str(err.value)


@pytest.mark.parametrize("belief", beliefs(), ids=["gnp", "pf"])
def test_misshapen_input_is_rejected(belief):
    with pytest.raises(ValueError, match="shape"):
        belief.update(torch.zeros(3, 2), torch.tensor([0, 1]))
    with pytest.raises(ValueError, match="empty"):
        belief.update(torch.zeros(0, 2), torch.zeros(0))
    with pytest.raises(ValueError, match="0/1"):
        belief.update(torch.zeros(1, 2), "stable")
    belief.update(torch.zeros(1, 2), torch.tensor([1]))
    with pytest.raises(ValueError, match="history"):
        belief.update(torch.zeros(1, 3), torch.tensor([1]))
    with pytest.raises(ValueError, match="history"):
        belief.predict(torch.zeros(2, 3))


def test_bad_configuration_is_rejected():
    with pytest.raises(ValueError, match="pf_algorithm"):
        ParticleFilter(TASK, LOW, HIGH, 10, pf_algorithm="smc")
    with pytest.raises(ValueError, match="low < high"):
        ParticleFilter(TASK, HIGH, LOW, 10)
    with pytest.raises(ValueError, match="kernel"):
        ParticleFilter(TASK, LOW, HIGH, 10, kernel="hmc")
    with pytest.raises(ValueError, match="method"):
        AmortizedBelief(ToyGNP(), method="exact")
    with pytest.raises(ValueError, match="refine_steps"):
        AmortizedBelief(ToyGNP(), refine_steps=-1)
    with pytest.raises(ValueError, match="importance_samples"):
        AmortizedBelief(ToyGNP(), importance_samples=-1)


@pytest.mark.parametrize(("pool", "covariance"), [("max", "diagonal"), ("mean", "diagonal"),
                                                  ("max_mean", "diagonal"), ("max_mean", "full"),
                                                  ("max_mean_sites", "full")])
def test_encoder_head_of_one_state_is_the_batched_heads(pool: str, covariance: str) -> None:
    """A single state (a belief's, read without masks) gives the head of that state in a batch,
    and the empty set's state still gives N(0, I) (σ = 1, or L = I for a full covariance)."""
    from gnp.models.components.encoder import Encoder

    torch.manual_seed(0)
    encoder = Encoder(7, (16, 8), (8,), 5, pool, covariance)
    with torch.no_grad():
        state = encoder.pool(encoder.point_features(torch.randn(4, 7), torch.tensor([1.0, 0, 0, 1])))
    for one, batched in zip(encoder.head(state), encoder.head(state[None]), strict=True):
        torch.testing.assert_close(one, batched[0])
    mu, scale = encoder.head(state)
    if covariance == "full":
        assert scale.shape == (5, 5) and torch.equal(scale, scale.tril()) and bool((scale.diagonal() > 0).all())
        assert bool((scale.tril(-1) != 0).any())
    empty = encoder.pool(torch.zeros(0, encoder.feature_dim))
    mu, scale = encoder.head(empty)
    prior_mu, prior_scale = encoder.prior()
    assert torch.equal(mu, torch.zeros(5)) and torch.equal(mu, prior_mu)
    assert torch.equal(scale, torch.eye(5) if covariance == "full" else torch.ones(5))
    assert torch.equal(scale, prior_scale)


@pytest.mark.parametrize(("pool", "covariance"), [("max", "diagonal"), ("mean", "diagonal"),
                                                  ("max_mean", "diagonal"), ("max_mean", "full"),
                                                  ("max_mean_sites", "full")])
def test_online_gnp_computes_what_the_torch_modules_compute(pool: str, covariance: str) -> None:
    """`OnlineGNP` (NumPy) gives the encoder's state and q after each update of one or several
    grasps, and the decoder's linearised logits, as the torch modules do; `GNPModel` uses it
    for float32 inputs and the modules for others."""
    from gnp.inference.models import GNPModel
    from gnp.model_config import ModelConfig
    from gnp.models.gnp import GNP

    torch.manual_seed(0)
    config = ModelConfig(encoder_pool=pool, encoder_widths=(16, 8), encoder_head_widths=(12, 10),
                         decoder_widths=(16, 12, 8), global_widths=(8,), local_widths=(8,),
                         encoder_covariance=covariance)
    gnp = GNP(config).eval()
    model = GNPModel(gnp)
    assert model.online is not None
    x = torch.randn(9, gnp.embedder.embedding_dim)
    y = torch.tensor([1.0, 0, 0, 1, 1, 0, 1, 0, 1])
    state = None
    for part in (slice(0, 1), slice(1, 4), slice(4, 5), slice(5, 9)):
        state, mu, sigma = model.observe(state, x[part], y[part])
        with torch.no_grad():
            expected = gnp.encoder.pool(gnp.encoder.point_features(x[: part.stop], y[: part.stop]))
            mu_t, sigma_t = gnp.encoder.head(expected)
        torch.testing.assert_close(state, expected)
        torch.testing.assert_close(mu, mu_t)
        torch.testing.assert_close(sigma, sigma_t)
    with torch.no_grad():
        logit_t, grad_t = gnp.linearised_logits(x, mu_t)
    logit, grad = model.linearised_logits(x, mu)
    torch.testing.assert_close(logit, logit_t)
    torch.testing.assert_close(grad, grad_t)
    d = mu.shape[0]
    for box in (None, BoxLogit(torch.linspace(-2.0, -1.0, d - 1), torch.linspace(1.0, 3.0, d - 1))):
        moments = model.logit_moments(x, mu, sigma, box)
        for got, want in zip(moments, logit_moments(gnp, x, mu, sigma, box)):
            torch.testing.assert_close(got, want)
    double = GNPModel(copy.deepcopy(gnp).double())
    assert double.online is None
    _, mu64, _ = double.observe(None, x.double(), y.double())
    assert mu64.dtype == torch.float64
    torch.testing.assert_close(mu64.float(), mu_t, rtol=1e-4, atol=1e-5)


def test_a_full_covariance_belief_samples_scores_and_refuses_refining_with_qs_covariance() -> None:
    """With `encoder_covariance="full"` the belief's draws carry q's correlations, its entropy is
    q's, the linearised IG uses gᵀΣg and the unscented one L's columns; refining (diagonal only)
    is refused before any grasp."""
    from gnp.acquisition.bald import logit_gaussian_mutual_information, mutual_information
    from gnp.acquisition.info_gain import score
    from gnp.inference.models import GNPModel
    from gnp.model_config import ModelConfig
    from gnp.models.gnp import GNP

    torch.manual_seed(0)
    gnp = GNP(ModelConfig(encoder_pool="max_mean", encoder_covariance="full", encoder_widths=(16, 8),
                          encoder_head_widths=(12,), decoder_widths=(16, 8), global_widths=(8,),
                          local_widths=(8,))).eval()
    model = GNPModel(gnp)
    with pytest.raises(ValueError, match="refine_steps refines a diagonal q"):
        AmortizedBelief(model, refine_steps=2)
    x = torch.randn(12, gnp.embedder.embedding_dim)
    y = torch.tensor([1.0, 0, 1, 1])
    belief = AmortizedBelief(model, n_samples=64, information_gain="linearised")
    belief.update(x[:4], y)
    mu, scale = belief.posterior()
    cov = scale @ scale.T
    draws = belief.sample(100_000)
    torch.testing.assert_close(torch.cov(draws.T), cov, atol=0.02 * float(cov.abs().max()), rtol=0)
    q = torch.distributions.MultivariateNormal(mu, scale_tril=scale)
    assert belief.entropy() == pytest.approx(float(q.entropy()), abs=1e-5)
    candidates = x[4:]
    logit, grad = gnp.linearised_logits(candidates, mu)
    variance = torch.einsum("ni,ij,nj->n", grad, cov, grad)
    torch.testing.assert_close(score(belief, candidates), logit_gaussian_mutual_information(logit, variance))
    belief.information_gain = "unscented"
    points = belief.sigma_points()
    torch.testing.assert_close(torch.cov(points.T, correction=0), cov, rtol=1e-4, atol=1e-5)
    weights = torch.full((points.shape[0],), 1.0 / points.shape[0], dtype=torch.float64)
    torch.testing.assert_close(score(belief, candidates),
                               mutual_information(belief.probabilities(points, candidates), weights))
