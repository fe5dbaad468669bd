"""Fast tests of the neural models on random tensors and a tiny synthetic grasping task."""

from __future__ import annotations

from typing import get_args

import lightning as L
import pytest
import torch
from torch.utils.data import DataLoader, Dataset

from gnp.models.components.decoder import Decoder
from gnp.models.components.encoder import Encoder
from gnp.models.components.grasp_embedding import GraspEmbedder
from gnp.models.components.pointnet import PointNet
from gnp.inference import AmortizedBelief
from gnp.inference.models import GNPModel, ObservationLikelihood
from gnp.model_config import DYNAMICS_DIM, GRASP_DIM, ModelConfig, Pool, TrainConfig
from gnp.models import datamodule
from gnp.models.export import GNPPredictor, ObservationPredictor
from gnp.models.gnp import GNP, ObservationModel, init_from_observation
from gnp.models.loss import dynamics_nll, gnp_loss, observation_loss
from gnp.models.modules import GNPModule, ObservationModule

pytestmark = pytest.mark.filterwarnings("ignore:You defined a `validation_step`")

TINY = ModelConfig(
    global_widths=(16,), global_dim=4, local_widths=(16,), local_dim=4,
    encoder_widths=(32, 32), encoder_head_widths=(32,), decoder_widths=(32, 16),
)


pytestmark = pytest.mark.usefixtures("one_thread")


def random_batch(b: int = 2, t: int = 6, m: int = 4, p: int = 32, n_local: int = 8) -> dict:
    return datamodule.random_batch(b, t, m, p, n_local, torch.Generator().manual_seed(0))


# ---------------------------------------------------------------- components


def test_pointnet_leading_dims_and_permutation_invariance() -> None:
    net = PointNet(3, (8, 16), out_dim=5)
    x = torch.randn(2, 3, 10, 3)
    out = net(x)
    assert out.shape == (2, 3, 5)
    torch.testing.assert_close(net(x[..., torch.randperm(10), :]), out)
    assert net(torch.randn(10, 3)).shape == (5,)


def test_embedder_shapes() -> None:
    emb = GraspEmbedder(GRASP_DIM, (8,), 4, (8,), 6)
    obj = emb.embed_object(torch.randn(2, 32, 3))
    assert obj.shape == (2, 4)
    out = emb.embed_grasps(obj, torch.randn(2, 7, GRASP_DIM), torch.randn(2, 7, 8, 3))
    assert out.shape == (2, 7, emb.embedding_dim) and emb.embedding_dim == GRASP_DIM + 6 + 4
    torch.testing.assert_close(out[:, 3, -4:], obj)


POOLS = get_args(Pool)


def covariance_of(pool: str) -> str:
    """q's family each pool is tested with: the sites need the full covariance."""
    return "full" if pool == "max_mean_sites" else "diagonal"


def standard(pool: str, shape: tuple[int, ...], d: int) -> torch.Tensor:
    """N(0, I)'s scale in the pool's family: σ = 1, or L = I."""
    return torch.eye(d).expand(*shape, d, d) if pool == "max_mean_sites" else torch.ones(*shape, d)


@pytest.mark.parametrize("pool", POOLS)
def test_encoder_empty_set_is_standard_normal(pool: str) -> None:
    enc = Encoder(10, (16, 16), (8,), latent_dim=5, pool=pool, covariance=covariance_of(pool))
    one = standard(pool, (3,), 5)
    mu, sigma = enc.posterior(torch.randn(3, 0, 10), torch.zeros(3, 0))
    assert mu.shape == (3, 5) and sigma.shape == one.shape
    assert torch.equal(mu, torch.zeros(3, 5)) and torch.equal(sigma, one)
    mask = torch.zeros(3, 4, dtype=torch.bool)
    mu, sigma = enc.posterior(torch.randn(3, 4, 10), torch.ones(3, 4), mask)
    assert torch.equal(mu, torch.zeros(3, 5)) and torch.equal(sigma, one)
    mu, sigma = enc.posterior(torch.randn(3, 4, 10), torch.ones(3, 4))
    diagonal = sigma.diagonal(dim1=-2, dim2=-1) if sigma.dim() == 3 else sigma
    assert (diagonal > 1e-4).all() and not torch.equal(sigma, one)


@pytest.mark.parametrize("pool", POOLS)
def test_encoder_extend_equals_full_reencode(pool: str) -> None:
    enc = Encoder(10, (16, 16), (8,), latent_dim=5, pool=pool, covariance=covariance_of(pool))
    emb, labels = torch.randn(2, 6, 10), torch.randint(0, 2, (2, 6)).float()
    cand = torch.randn(2, 4, 10)
    for history in (0, 6):
        pooled = enc.pool(enc.point_features(emb[:, :history], labels[:, :history]))
        for y in (0.0, 1.0):
            ext = enc.extend(pooled, enc.point_features(cand, torch.full((2, 4), y)))
            mu, sigma = enc.head(ext)
            assert mu.shape == (2, 4, 5)
            for j in range(4):
                full_emb = torch.cat([emb[:, :history], cand[:, j : j + 1]], 1)
                full_y = torch.cat([labels[:, :history], torch.full((2, 1), y)], 1)
                ref_mu, ref_sigma = enc.posterior(full_emb, full_y)
                torch.testing.assert_close(mu[:, j], ref_mu)
                torch.testing.assert_close(sigma[:, j], ref_sigma)


@pytest.mark.parametrize("pool", POOLS)
def test_encoder_mask_equals_subset_and_merge_equals_union(pool: str) -> None:
    enc = Encoder(10, (16, 16), (8,), latent_dim=3, pool=pool, covariance=covariance_of(pool))
    emb, labels = torch.randn(2, 6, 10), torch.randint(0, 2, (2, 6)).float()
    mask = torch.tensor([[1, 1, 0, 1, 0, 0]] * 2, dtype=torch.bool)
    keep = mask[0]
    for a, b in zip(enc.posterior(emb, labels, mask), enc.posterior(emb[:, keep], labels[:, keep])):
        torch.testing.assert_close(a, b)
    f = enc.point_features(emb, labels)
    merged = enc.head(enc.merge(enc.pool(f[:, :2]), enc.pool(f[:, 2:])))
    for a, b in zip(merged, enc.head(enc.pool(f))):
        torch.testing.assert_close(a, b)


@pytest.mark.parametrize("pool", POOLS)
def test_only_a_mean_pool_counts_repeated_evidence(pool: str) -> None:
    """The same grasp seen once or five times: a max pools both alike (idempotent), a mean pool
    sees the count."""
    torch.manual_seed(0)
    enc = Encoder(10, (16, 16), (8,), latent_dim=3, pool=pool, covariance=covariance_of(pool))
    emb, labels = torch.randn(1, 1, 10), torch.ones(1, 1)
    once = enc.posterior(emb, labels)
    five = enc.posterior(emb.expand(1, 5, 10), labels.expand(1, 5))
    assert torch.equal(once[1], five[1]) == (pool == "max")


def test_encoder_pool_validated() -> None:
    with pytest.raises(ValueError, match="pool must be"):
        Encoder(10, pool="sum")  # type: ignore[arg-type]


def test_decoder_split_equals_unsplit_reference() -> None:
    dec = Decoder(12, 5, (16, 8))
    emb, z = torch.randn(3, 7, 12), torch.randn(3, 4, 5)
    out = dec.logits(dec.grasp_features(emb), z)
    assert out.shape == (3, 4, 7)
    w = torch.cat([dec.grasp_layer.weight, dec.latent_layer.weight], 1)
    pairs = torch.cat([emb.unsqueeze(1).expand(3, 4, 7, 12), z.unsqueeze(2).expand(3, 4, 7, 5)], -1)
    ref = dec.rest(torch.relu(pairs @ w.T + dec.grasp_layer.bias)).squeeze(-1)
    torch.testing.assert_close(out, ref)


def test_decoder_chunked_equals_unchunked_and_scales() -> None:
    dec = Decoder(20, 5, (32, 16))
    h = dec.grasp_features(torch.randn(50, 20))
    z = torch.randn(300, 5)
    with torch.no_grad():
        full = dec.logits(h, z, max_elements=1 << 30)
        torch.testing.assert_close(dec.logits(h, z, max_elements=50 * 32 * 7), full)
        torch.testing.assert_close(dec.logits(h, z, max_elements=1), full)
        big = dec.logits(dec.grasp_features(torch.randn(200, 20)), torch.randn(10_000, 5))
    assert big.shape == (10_000, 200) and torch.isfinite(big).all()


# ---------------------------------------------------------------- models and losses


def test_gnp_and_observation_model_shapes() -> None:
    batch = random_batch()
    gnp = GNP(TINY)
    emb = gnp.embed(batch["object_cloud"], batch["context_grasps"], batch["context_local"])
    assert emb.shape == (2, 6, gnp.embedder.embedding_dim)
    mu, sigma = gnp.posterior(emb, batch["context_labels"])
    assert mu.shape == sigma.shape == (2, TINY.latent_dim)
    _, targets = gnp.embed_batch(batch)
    assert gnp.logits(targets, mu.unsqueeze(1)).shape == (2, 1, 4)
    probs = gnp.logits(targets, torch.randn(2, 9, TINY.latent_dim)).sigmoid()
    assert probs.shape == (2, 9, 4) and ((probs >= 0) & (probs <= 1)).all()
    obs = ObservationModel(TINY)
    emb = obs.embed(batch["object_cloud"], batch["target_grasps"], batch["target_local"])
    assert obs.logits(emb, torch.randn(2, 11, DYNAMICS_DIM)).shape == (2, 11, 4)


def test_a_gnp_started_from_the_observation_model_predicts_as_it_does() -> None:
    """`init_from_observation`: p(y | grasp, z) of the GNP is the observation model's at
    θ = mean + std · z[:5], the extra latent dims ignored; the encoder is left alone."""
    torch.manual_seed(0)
    batch = random_batch(b=3, m=7)
    obs = ObservationModel(TINY)
    gnp = GNP(TINY.model_copy(update={"latent_dim": DYNAMICS_DIM + 2}))
    encoder = {k: v.clone() for k, v in gnp.encoder.state_dict().items()}
    mean, std = torch.randn(DYNAMICS_DIM), torch.rand(DYNAMICS_DIM) + 0.5
    init_from_observation(gnp, obs, (mean, std))
    z = torch.randn(3, 5, DYNAMICS_DIM + 2)
    with torch.no_grad():
        ours = gnp.logits(gnp.embed(batch["object_cloud"], batch["target_grasps"],
                                    batch["target_local"]), z)
        theirs = obs.logits(obs.embed(batch["object_cloud"], batch["target_grasps"],
                                      batch["target_local"]), mean + std * z[..., :DYNAMICS_DIM])
    torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-5)
    assert all(torch.equal(v, encoder[k]) for k, v in gnp.encoder.state_dict().items())
    with pytest.raises(ValueError, match="latent_dim 3 < the observation model's 5"):
        init_from_observation(GNP(TINY.model_copy(update={"latent_dim": 3})), obs)


@pytest.mark.parametrize("pool", POOLS)
def test_training_and_inference_paths_see_the_same_grasps(pool: str) -> None:
    """A batch's embeddings (loss, modules, metrics) equal those of each object's grasps embedded
    on their own (export, beliefs, sweeps), and every path scores them alike; a belief updated
    in two batches holds the posterior of one."""
    batch = random_batch(b=3, t=7, m=5)
    torch.manual_seed(0)
    gnp = GNP(TINY.model_copy(update={"encoder_pool": pool,
                                      "encoder_covariance": covariance_of(pool)})).eval()
    obs = ObservationModel(TINY).eval()
    with torch.no_grad():
        context, targets = gnp.embed_batch(batch)
        mu, _ = gnp.posterior(context, batch["context_labels"])
        trained = gnp.logits(targets, mu.unsqueeze(1)).squeeze(1)
        exported = GNPPredictor(gnp)(*(batch[k] for k in GNPPredictor.input_names))
        assert torch.allclose(exported, trained.sigmoid())
        for i in range(3):
            one = {k: v[i : i + 1] for k, v in batch.items()}
            cloud = one["object_cloud"]
            x_context = gnp.embed(cloud, one["context_grasps"], one["context_local"])[0]
            x_targets = gnp.embed(cloud, one["target_grasps"], one["target_local"])[0]
            assert torch.allclose(x_context, context[i]) and torch.allclose(x_targets, targets[i])
            belief = AmortizedBelief(GNPModel(gnp), method="mean")
            belief.update(x_context, one["context_labels"][0])
            assert torch.allclose(belief.mean(), mu[i], atol=1e-6)
            assert torch.allclose(belief.predict(x_targets), trained[i].sigmoid())
            belief.reset()
            belief.update(x_context[:3], one["context_labels"][0, :3])
            belief.update(x_context[3:], one["context_labels"][0, 3:])
            assert torch.allclose(belief.mean(), mu[i], atol=1e-6)

        dynamics = batch["dynamics"]
        exported = ObservationPredictor(obs)(*(batch[k] for k in ObservationPredictor.input_names))
        likelihood = ObservationLikelihood(obs)
        for i in range(3):
            h = likelihood.features(batch["object_cloud"][i], batch["target_grasps"][i],
                                    batch["target_local"][i])
            assert torch.allclose(likelihood(dynamics[i : i + 1], h)[0], exported[i])


def test_losses_finite_and_prior_kl_at_t0() -> None:
    batch = random_batch()
    gnp = GNP(TINY)
    for t in (0, 3, 6):
        terms = gnp_loss(gnp, batch, t)
        assert all(torch.isfinite(x) for x in terms)
        terms.loss.backward()
    torch.manual_seed(0)
    terms = gnp_loss(gnp, batch, 0, kl_weight=0.5)
    enc = gnp.encoder
    emb_c = gnp.embed(batch["object_cloud"], batch["context_grasps"], batch["context_local"])
    emb_t = gnp.embed(batch["object_cloud"], batch["target_grasps"], batch["target_local"])
    mu, sigma = enc.posterior(torch.cat([emb_c, emb_t], 1),
                              torch.cat([batch["context_labels"], batch["target_labels"]], 1))
    # KL(N(mu, sigma) || N(0, I)) in closed form
    kl_prior = 0.5 * (sigma**2 + mu**2 - 1 - 2 * torch.log(sigma)).sum(-1).mean()
    torch.testing.assert_close(terms.kl, kl_prior)
    torch.testing.assert_close(terms.loss, terms.bce + 0.5 * terms.kl / 4)
    assert torch.isfinite(observation_loss(ObservationModel(TINY), batch))


def test_dynamics_supervision_term() -> None:
    """−log q(θ | D) is the Gaussian NLL of the true dynamics; it enters the loss only when
    weighted, and its gradient reaches the set encoder."""
    batch = random_batch()
    mu, sigma = torch.tensor([[0.0] * 5]), torch.tensor([[0.5] * 5])
    theta = torch.tensor([[0.5, -0.5, 0.0, 1.0, 0.25]])
    manual = (0.5 * ((theta - mu) / sigma) ** 2 + torch.log(sigma)
              + 0.5 * torch.log(torch.tensor(2 * torch.pi))).sum(-1)
    torch.testing.assert_close(dynamics_nll(mu, sigma, theta), manual)
    gnp = GNP(TINY)
    torch.manual_seed(0)
    plain = gnp_loss(gnp, batch, 3)
    torch.manual_seed(0)
    supervised = gnp_loss(gnp, batch, 3, dynamics_weight=2.0)
    torch.testing.assert_close(plain.dynamics_nll, supervised.dynamics_nll)
    torch.testing.assert_close(supervised.loss, plain.loss + 2.0 * plain.dynamics_nll)
    supervised.loss.backward()
    head = [p.grad for p in gnp.encoder.parameters()]
    assert all(g is not None for g in head) and sum(g.abs().sum() for g in head) > 0


def test_standardised_dynamics_supervision() -> None:
    """With (mean, std) the NLL is that of the standardised θ; the module keeps the stats in its
    hparams (a checkpoint reloads them) and trains with them."""
    gnp, batch = GNP(TINY), random_batch()
    mean, std = torch.full((DYNAMICS_DIM,), 0.1), torch.full((DYNAMICS_DIM,), 0.2)
    torch.manual_seed(0)
    standardised = gnp_loss(gnp, batch, 3, dynamics_weight=1.0, dynamics_stats=(mean, std))
    torch.manual_seed(0)
    plain = gnp_loss(gnp, {**batch, "dynamics": (batch["dynamics"] - 0.1) / 0.2}, 3,
                     dynamics_weight=1.0)
    torch.testing.assert_close(standardised.dynamics_nll, plain.dynamics_nll)
    torch.testing.assert_close(standardised.loss, plain.loss)
    stats = ([0.1] * DYNAMICS_DIM, [0.2] * DYNAMICS_DIM)
    module = GNPModule(TINY, TrainConfig(), stats)
    clone = GNPModule(**module.hparams)
    assert clone.hparams["dynamics_stats"] == stats
    torch.testing.assert_close(clone.dynamics_stats, torch.tensor(stats))
    assert GNPModule(TINY).dynamics_stats is None


def test_module_context_sampling_and_hparams() -> None:
    """The module keeps the data module's context size T, shuffles it and draws t in range."""
    train = TrainConfig(full_context=(3, 4), partial_context=(1, 2), kl_warmup_steps=10)
    module = GNPModule(TINY, train)
    batch = random_batch()
    for _ in range(10):
        shuffled, t = module.sample_context(batch)
        assert 1 <= t <= 2
        for key in ("context_grasps", "context_local", "context_labels"):
            assert shuffled[key].shape == batch[key].shape
        order = [batch["context_grasps"][0].tolist().index(row)
                 for row in shuffled["context_grasps"][0].tolist()]
        assert sorted(order) == list(range(6))
        assert torch.equal(shuffled["context_labels"], batch["context_labels"][:, order])
    assert module.kl_weight() == pytest.approx(0.1)
    clone = GNPModule(**module.hparams)
    assert clone.model_config == TINY and clone.train_config == module.train_config


# ---------------------------------------------------------------- training on a synthetic task


class ThresholdTask(Dataset):
    """Objects with a hidden threshold θ ~ U(-0.8, 0.8): a grasp is stable iff its force > θ.

    Geometry is noise, so only the labelled context reveals θ; the observation model sees θ as
    the first dynamics entry.
    """

    def __init__(self, n_objects: int, n_context: int = 25, n_target: int = 25, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        n = n_context + n_target
        self.theta = torch.rand(n_objects, generator=g) * 1.6 - 0.8
        grasps = torch.rand(n_objects, n, GRASP_DIM, generator=g) * 2 - 1
        labels = (grasps[..., -1] > self.theta[:, None]).float()
        local = torch.randn(n_objects, n, 4, 3, generator=g)
        dynamics = torch.zeros(n_objects, DYNAMICS_DIM)
        dynamics[:, 0] = self.theta
        self.items = {
            "object_cloud": torch.randn(n_objects, 16, 3, generator=g),
            "context_grasps": grasps[:, :n_context], "context_local": local[:, :n_context],
            "context_labels": labels[:, :n_context],
            "target_grasps": grasps[:, n_context:], "target_local": local[:, n_context:],
            "target_labels": labels[:, n_context:], "dynamics": dynamics,
        }

    def __len__(self) -> int:
        return len(self.theta)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[i] for k, v in self.items.items()}


TASK_CONFIG = TINY.model_copy(
    update={"latent_dim": 2, "encoder_widths": (64, 64), "decoder_widths": (64, 32)}
)


def _trainer(max_steps: int) -> L.Trainer:
    return L.Trainer(
        max_steps=max_steps, accelerator="cpu", logger=False, enable_checkpointing=False,
        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0,
    )


@pytest.fixture(scope="module")
def task_loaders() -> tuple[DataLoader, DataLoader]:
    return (
        DataLoader(ThresholdTask(2048, seed=0), batch_size=32, shuffle=True),
        DataLoader(ThresholdTask(256, seed=1), batch_size=128),
    )


@pytest.fixture(scope="module")
def trained_gnp(task_loaders: tuple[DataLoader, DataLoader]) -> tuple[GNPModule, dict, dict]:
    L.seed_everything(0, verbose=False)
    train, val = task_loaders
    module = GNPModule(TASK_CONFIG)
    before = _trainer(1).validate(module, val, verbose=False)[0]
    trainer = _trainer(400)
    trainer.fit(module, train)
    assert {"train/loss", "train/bce", "train/kl"} <= trainer.callback_metrics.keys()
    after = trainer.validate(module, val, verbose=False)[0]
    return module, before, after


def test_gnp_training_reduces_loss(trained_gnp: tuple[GNPModule, dict, dict]) -> None:
    _, before, after = trained_gnp
    assert after["val/bce"] < before["val/bce"] - 0.2
    assert after["val/ap"] > after["val/ap_prior"] + 0.03


def test_posterior_contracts_with_context(
    trained_gnp: tuple[GNPModule, dict, dict], task_loaders: tuple[DataLoader, DataLoader]
) -> None:
    module, _, _ = trained_gnp
    batch = next(iter(task_loaders[1]))
    model = module.model.eval()
    with torch.no_grad():
        emb = model.embed(batch["object_cloud"], batch["context_grasps"], batch["context_local"])
        sigmas = [model.posterior(emb[:, :n], batch["context_labels"][:, :n])[1].mean().item()
                  for n in (0, 1, 5, 10, 25)]
    assert sigmas[0] == 1.0
    assert all(a > b for a, b in zip(sigmas, sigmas[1:])), sigmas


def test_observation_module_trains(task_loaders: tuple[DataLoader, DataLoader]) -> None:
    L.seed_everything(0, verbose=False)
    train, val = task_loaders
    module = ObservationModule(TASK_CONFIG)
    before = _trainer(1).validate(module, val, verbose=False)[0]
    trainer = _trainer(100)
    trainer.fit(module, train)
    assert "train/loss" in trainer.callback_metrics
    after = trainer.validate(module, val, verbose=False)[0]
    assert after["val/bce"] < before["val/bce"] - 0.2
