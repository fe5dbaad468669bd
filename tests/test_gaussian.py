"""q's Gaussian families (`gnp.models.components.gaussian`): every function against torch's
distributions or Monte Carlo, for the diagonal and the full-covariance scale."""

import pytest
import torch
from torch.distributions import MultivariateNormal

from gnp.models.components import gaussian


def _posterior(full: bool, batch: tuple[int, ...] = (3,), d: int = 4, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    mu = torch.randn(*batch, d, generator=g, dtype=torch.float64)
    sigma = 0.3 + torch.rand(*batch, d, generator=g, dtype=torch.float64)
    if not full:
        return mu, sigma
    below = 0.5 * torch.randn(*batch, d * (d - 1) // 2, generator=g, dtype=torch.float64)
    return mu, gaussian.lower_triangular(sigma, below)


def _covariance(mu, scale):
    return scale @ scale.mT if gaussian.is_full(mu, scale) else torch.diag_embed(scale**2)


def test_lower_triangular_puts_sigma_on_the_diagonal_and_the_rest_below():
    sigma, below = torch.tensor([1.0, 2.0, 3.0]), torch.tensor([4.0, 5.0, 6.0])
    assert torch.equal(gaussian.lower_triangular(sigma, below),
                       torch.tensor([[1.0, 0, 0], [4.0, 2.0, 0], [5.0, 6.0, 3.0]]))


@pytest.mark.parametrize("full", [False, True])
def test_log_prob_entropy_kl_and_marginals_match_torch(full):
    mu, scale = _posterior(full)
    other_mu, other_scale = _posterior(full, seed=1)
    cov, other_cov = _covariance(mu, scale), _covariance(other_mu, other_scale)
    q, r = MultivariateNormal(mu, cov), MultivariateNormal(other_mu, other_cov)
    x = torch.randn(5, 3, 4, dtype=torch.float64)
    assert torch.allclose(gaussian.log_prob(mu, scale, x), q.log_prob(x))
    assert torch.allclose(gaussian.entropy(mu, scale), q.entropy())
    assert torch.allclose(gaussian.kl(mu, scale, other_mu, other_scale),
                          torch.distributions.kl_divergence(q, r))
    assert torch.allclose(gaussian.marginal_std(mu, scale), cov.diagonal(dim1=-2, dim2=-1).sqrt())
    lead_mu, lead_scale = gaussian.leading(mu, scale, 2)
    assert torch.allclose(_covariance(lead_mu, lead_scale), cov[..., :2, :2])


@pytest.mark.parametrize("full", [False, True])
def test_draws_variance_along_and_sigma_points_have_qs_moments(full):
    mu, scale = _posterior(full, batch=())
    cov = _covariance(mu, scale)
    z = gaussian.draws(mu, scale, torch.randn(200_000, 4, dtype=torch.float64,
                                              generator=torch.Generator().manual_seed(2)))
    assert torch.allclose(z.mean(0), mu, atol=0.02)
    assert torch.allclose(torch.cov(z.T), cov, atol=0.03)
    g = torch.randn(6, 4, dtype=torch.float64)
    assert torch.allclose(gaussian.variance_along(mu, scale, g), torch.einsum("ni,ij,nj->n", g, cov, g))
    points = gaussian.sigma_points(mu, scale)
    assert points.shape == (8, 4)
    assert torch.allclose(points.mean(0), mu)
    assert torch.allclose(torch.cov(points.T, correction=0), cov)


def test_cross_entropy_is_the_expected_negative_log_density():
    mu, scale = _posterior(True)
    mean, target_scale = _posterior(True, seed=3)
    target = _covariance(mean, target_scale)
    torch.manual_seed(0)
    x = MultivariateNormal(mean, target).sample((400_000,))
    nll = -gaussian.log_prob(mu, scale, x)
    error = (gaussian.cross_entropy(mu, scale, mean, target) - nll.mean(0)).abs()
    assert bool((error < 4 * nll.std(0) / len(x) ** 0.5).all())  # within Monte Carlo's noise
    diag_mu, sigma = _posterior(False)
    var = target.diagonal(dim1=-2, dim2=-1)
    assert torch.allclose(gaussian.cross_entropy(diag_mu, sigma, mean, var),
                          gaussian.cross_entropy(diag_mu, sigma, mean, target))
    with pytest.raises(ValueError, match="covariance"):
        gaussian.cross_entropy(mu, scale, mean, var)


def test_moment_matched_families_predict_like_the_filter_once_its_posterior_is_narrow():
    """`posterior_family.family_predictions` on a toy filter: the particles' own prediction, and
    each family's Gaussian near it after 30 grasps; the prior-box families' draws stay in the box."""
    from inference_toys import HIGH, LOW, Logistic

    from gnp.evaluation.posterior_family import FAMILIES, family_predictions
    from gnp.inference.particle_filter import ParticleFilter
    from gnp.models.components.support import BoxLogit

    model, g = Logistic(), torch.Generator().manual_seed(0)
    theta, x, y = model.simulate(1, 30, g)
    pf = ParticleFilter(model, torch.tensor(LOW), torch.tensor(HIGH), 2000, "ibis", seed=0)
    for i in range(30):
        pf.update(x[0, i : i + 1], y[0, i : i + 1])
    grasps = torch.randn(50, 2, generator=g)
    box = BoxLogit(torch.tensor(LOW, dtype=torch.float64), torch.tensor(HIGH, dtype=torch.float64))
    predictions = family_predictions(pf, box, grasps, 4000, g)
    assert set(predictions) == {"particles", *FAMILIES}
    torch.testing.assert_close(predictions["particles"], pf.predict(grasps))
    for name in FAMILIES:
        assert float((predictions[name] - predictions["particles"]).abs().max()) < 0.05, name
    u = box.logit(pf.particles.double())
    assert bool(((box.latent(u) >= box.low) & (box.latent(u) <= box.high)).all())


def test_box_logit_maps_into_the_box_and_back_with_its_jacobian():
    """`BoxLogit`: z in the box, `logit` inverts `latent`, `jacobian` is dz/du (autograd), and
    `point` (NumPy) gives what `latent` and `jacobian` give for one u; the dims past the box
    pass unchanged."""
    from gnp.models.components.support import BoxLogit

    low, high = torch.tensor([-1.0, 0.0, 2.0]), torch.tensor([1.0, 0.5, 5.0])
    box = BoxLogit(low, high)
    u = torch.randn(7, 4, generator=torch.Generator().manual_seed(0)) * 3
    z = box.latent(u)
    assert bool(((z[:, :3] > low) & (z[:, :3] < high)).all()) and torch.equal(z[:, 3], u[:, 3])
    torch.testing.assert_close(box.logit(z), u, rtol=1e-4, atol=1e-4)
    one = u[0].clone().requires_grad_(True)
    jacobian = torch.autograd.functional.jacobian(box.latent, one)
    torch.testing.assert_close(box.jacobian(u[0]), jacobian.diagonal())
    torch.testing.assert_close(box.log_det(u[0]), jacobian.diagonal().log().sum())
    for got, expected in zip(box.point(u[0]), (box.latent(u[0]), box.jacobian(u[0])), strict=True):
        torch.testing.assert_close(got, expected)
    batched = BoxLogit(low.expand(2, 3), high.expand(2, 3))  # a box per object, draws per box
    assert batched.latent(torch.zeros(2, 5, 4)).shape == (2, 5, 4)


def test_fit_scores_measure_q_in_the_filters_sigma() -> None:
    """z² is q's squared mean error in the filter's σ, averaged over the filter's dims; the ratio
    q's σ over the filter's: 0 and 1 for q equal to the filter's Gaussian, and for a full q only
    its leading block counts."""
    from gnp.evaluation.posterior_fit import fit_scores

    mean, var = torch.tensor([0.0, 1.0]), torch.tensor([4.0, 1.0])
    z2, ratio = fit_scores(mean.clone(), var.sqrt(), mean, var)
    assert float(z2) == 0.0 and float(ratio) == 1.0
    z2, ratio = fit_scores(mean + torch.tensor([2.0, 0.0]), 2 * var.sqrt(), mean, var)
    assert float(z2) == 0.5 and float(ratio) == 2.0  # one σ off in one of two dims; twice as wide
    L = torch.diag(torch.tensor([2.0, 1.0, 7.0]))  # a third latent dim the filter does not have
    z2, ratio = fit_scores(torch.tensor([0.0, 1.0, 5.0]), L, mean, var)
    assert float(z2) == 0.0 and float(ratio) == 1.0
