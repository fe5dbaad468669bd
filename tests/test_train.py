"""Training the GNP and the observation model: MLflow tracking, registry reload, posterior
contraction, resume after an interruption, input checks, the flow and CLI, the benchmark."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import lightning as L
import mlflow
import numpy as np
import pandas as pd
import pytest
import torch
import yaml

from gnp.config import Config, ConfigError
from gnp.data import generate as gen
from gnp.data import store
from gnp.model_config import DYNAMICS_DIM, ModelConfig, TrainConfig
from gnp.models.datamodule import ContextSplit, GraspDataModule
from gnp.models.modules import GNPModule, ObservationModule
from gnp.evaluation.beliefs import (BELIEF_TAG, belief_params, belief_tags, describe,
                                   registered_belief)
from gnp.models.identity import train_key
from gnp.models.export import GNPPredictor, ObservationPredictor
from gnp.models.metrics import EVAL_CONTEXTS
from gnp.models.training import TrainResult, summary
from gnp.training.train import train

SMALL_MODEL = {"global_widths": [16, 32], "local_widths": [16, 32], "encoder_widths": [32, 32],
               "encoder_head_widths": [32], "decoder_widths": [32, 32]}
TINY = {
    "name": "tiny-train", "seed": 3, "objects_per_chunk": 4,
    "families": [{"name": "boxes", "train_geometries": 4, "test_geometries": 2,
                  "dynamics_per_geometry": 2}],
    "grasps": {"train_per_object": 50, "val_per_object": 10, "eval_per_object": 60,
               "pool_per_object": 0},
    "features": {"global_points": 32, "local_points": 16},
    "model": SMALL_MODEL,
    "train": {"epochs": 30, "batch_size": 2, "lr": 3e-3},
    "evaluation": {"gnp_samples": 9, "gnp_information_gain": "linearised"},
}
"""A training of a tiny dataset; its evaluation section names a belief other than the defaults,
which the registered GNP version carries."""
PER_EPOCH = ("train/loss", "train/bce", "train/kl", "val/bce", "val/accuracy", "val/ap")


def tiny(**train: object) -> Config:
    return Config.model_validate({**TINY, "train": {**TINY["train"], **train}})


def val_batch(root: Path) -> dict:
    """The first validation batch (3 objects) of the dataset at `root`: a reloaded model's input."""
    data = GraspDataModule(root, TrainConfig(batch_size=3))
    data.setup()
    return next(iter(data.val_dataloader()))


@pytest.fixture(scope="module")
def uri(tmp_path_factory: pytest.TempPathFactory) -> str:
    """One MLflow store for the module (creating a SQLite store takes seconds)."""
    return f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory, uri: str) -> tuple[Path, str]:
    """8 training objects × (50 train + 10 val) grasps and 4 test objects × 60 evaluation
    grasps (for the latent probe), tracked as a dataset run."""
    from flows.generate import track_dataset

    cfg, root = tiny(), tmp_path_factory.mktemp("dataset")
    summaries = [gen.run_chunk(cfg, root, i, c) for i, c in enumerate(gen.plan(cfg))]
    manifest = gen.finish(cfg, root, summaries, wall_s=1.0)
    return root, track_dataset.fn(cfg, root, manifest, uri)


@pytest.fixture(scope="module")
def trained(dataset: tuple[Path, str], uri: str, tmp_path_factory: pytest.TempPathFactory
            ) -> TrainResult:
    return train(tiny(), dataset[0], "gnp", tracking_uri=uri,
                 out_dir=tmp_path_factory.mktemp("gnp"))


def test_context_split_sizes() -> None:
    split = ContextSplit(TrainConfig(full_context=(20, 45), targets=None), seed=0)
    for _ in range(20):
        size, n_targets = split.sizes(50)
        assert 20 <= size <= 45 and size + n_targets == 50
    assert ContextSplit(TrainConfig(), seed=0).sizes(50) == (40, 10)
    assert ContextSplit(TrainConfig(full_context=(30, 50)), seed=0).sizes(35) == (25, 10)
    with pytest.raises(ValueError, match="targets"):
        TrainConfig(targets=None)


def test_batches_have_the_module_layout(dataset: tuple[Path, str]) -> None:
    data = GraspDataModule(dataset[0], TrainConfig(batch_size=3, full_context=(5, 8)))
    data.setup()
    batch = next(iter(data.train_dataloader()))
    n = batch["context_grasps"].shape[1]
    assert 5 <= n <= 8 and batch["target_grasps"].shape[:2] == (3, 10)
    assert batch["context_local"].shape == (3, n, 16, 3) and batch["dynamics"].shape == (3, DYNAMICS_DIM)
    val = next(iter(data.val_dataloader()))
    assert val["context_labels"].shape == (3, 50) and val["target_labels"].shape == (3, 10)


def test_training_is_tracked_per_epoch(trained: TrainResult, dataset: tuple[Path, str],
                                       uri: str) -> None:
    client = mlflow.MlflowClient(uri)
    run = client.get_run(trained.run_id)
    tags = run.data.tags
    assert tags["gnp.stage"] == "train" and tags["gnp.kind"] == "gnp"
    assert tags["gnp.family"] == "boxes" and tags["gnp.dataset_run_id"] == dataset[1]
    assert client.get_experiment(run.info.experiment_id).name == "tiny-train"
    assert run.data.params["train.epochs"] == "30" and run.data.params["model.latent_dim"] == "5"
    for name in PER_EPOCH:
        assert len(client.get_metric_history(trained.run_id, name)) == 30, name
    assert {f"eval/ap_ctx_{k}" for k in EVAL_CONTEXTS} | {"eval/ap_z0"} <= run.data.metrics.keys()
    assert trained.epochs == 30 and trained.checkpoint.is_file()


def test_last_checkpoint_is_the_last_epoch_and_kept_when_asked(
        trained: TrainResult, dataset: tuple[Path, str], uri: str, tmp_path: Path) -> None:
    folder = trained.checkpoint.parent
    last = torch.load(folder / "last.ckpt", map_location="cpu", weights_only=False)
    assert last["epoch"] == trained.epochs - 1  # not the best epoch's copy (Lightning 2.6 save_last)
    done = json.loads((folder.parent / "finished.json").read_text())
    assert Path(done["last_checkpoint"]) == folder / "last.ckpt"
    result = train(tiny(epochs=3, checkpoint="last"), dataset[0], "gnp", tracking_uri=uri,
                   out_dir=tmp_path)
    assert result.checkpoint == tmp_path / "checkpoints" / "last.ckpt"
    kept = GNPPredictor(GNPModule.load_from_checkpoint(result.checkpoint, map_location="cpu").model.eval())
    mlflow.set_tracking_uri(uri)
    registered = mlflow.pytorch.load_model(result.model_uri)
    batch = val_batch(dataset[0])
    args = [batch[k] for k in GNPPredictor.input_names]
    with torch.no_grad():
        assert torch.equal(registered(*args), kept(*args))


def test_cosine_schedule_decays_the_rate_to_zero_and_keys_the_epochs(
        dataset: tuple[Path, str], uri: str, tmp_path: Path) -> None:
    cfg = tiny(epochs=2, lr_schedule="cosine")
    result = train(cfg, dataset[0], "gnp", tracking_uri=uri, out_dir=tmp_path)
    saved = torch.load(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    assert saved["optimizer_states"][0]["param_groups"][0]["lr"] == pytest.approx(0.0, abs=1e-9)
    assert result.epochs == 2
    manifest = json.loads((dataset[0] / "manifest.json").read_text())
    keys = {train_key(tiny(epochs=e, lr_schedule=s), manifest["dataset_hash"])
            for e in (2, 3) for s in ("constant", "cosine")}
    assert len(keys) == 3  # constant: epochs resumable; cosine: each length its own training


def test_registered_gnp_carries_its_belief_and_a_robot_builds_it(
        trained: TrainResult, uri: str) -> None:
    cfg = tiny()
    version = mlflow.MlflowClient(uri).get_model_version(trained.registered_name, trained.version)
    assert {k: v for k, v in version.tags.items() if k.startswith(BELIEF_TAG)} == belief_tags(cfg.evaluation)
    belief = registered_belief(trained.model_uri, uri)
    assert describe(belief) == belief_params(cfg.evaluation, None)


def test_registered_model_reloads_with_identical_predictions(
        trained: TrainResult, dataset: tuple[Path, str], uri: str) -> None:
    mlflow.set_tracking_uri(uri)
    assert trained.model_uri == f"models:/gnp-boxes-gnp/{trained.version}"
    reloaded = mlflow.pytorch.load_model(trained.model_uri)
    module = GNPModule.load_from_checkpoint(trained.checkpoint, map_location="cpu")
    original = GNPPredictor(module.model.eval())
    batch = val_batch(dataset[0])
    with torch.no_grad():
        for n_objects, n_context in ((3, 50), (1, 7), (2, 1)):
            args = [batch[k][:n_objects] for k in GNPPredictor.input_names]
            args[1:4] = [a[:, :n_context] for a in args[1:4]]
            assert torch.equal(reloaded(*args), original(*args))


def test_latent_probe_is_logged_and_blind_without_context(trained: TrainResult, uri: str) -> None:
    """On the test objects: with no grasp every posterior is the prior, so the linear read-out
    predicts the training mean (R² ≤ 0 up to noise) and a sibling's posterior scores the same."""
    probe = trained.probe
    assert {f"{w}_ctx_{k}" for w in ("com_r2", "mass_r2", "friction_r2", "ap_own", "ap_other")
            for k in (0, 5, 10)} == probe.keys()
    assert probe["com_r2_ctx_0"] <= 0.05 and probe["mass_r2_ctx_0"] <= 0.05
    assert probe["ap_own_ctx_0"] == probe["ap_other_ctx_0"]
    assert 0 < probe["ap_own_ctx_10"] <= 1
    logged = mlflow.MlflowClient(uri).get_run(trained.run_id).data.metrics
    assert logged["probe/com_r2_ctx_10"] == pytest.approx(probe["com_r2_ctx_10"])
    assert "eval/ap_obj_ctx_50" in logged and 0 < trained.evaluation["ap_obj_ctx_50"] <= 1


def test_posterior_contracts_with_context(trained: TrainResult) -> None:
    """The prior's σ is 1; any context contracts it. (Beyond the first grasps a model this small
    need not keep contracting: the standardised dynamics term fits σ to what it can identify.)"""
    sigmas = [trained.evaluation[f"sigma_ctx_{k}"] for k in EVAL_CONTEXTS]
    assert sigmas[0] == 1.0
    assert all(s < 0.95 for s in sigmas[1:]), sigmas


class Interrupt(L.Callback):
    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch == 1:
            raise RuntimeError("simulated interruption")


def test_training_resumes_from_last_checkpoint(dataset: tuple[Path, str], uri: str,
                                               tmp_path: Path) -> None:
    cfg = tiny(epochs=3)
    with pytest.raises(RuntimeError, match="simulated interruption"):
        train(cfg, dataset[0], "gnp", tracking_uri=uri, out_dir=tmp_path, callbacks=[Interrupt()])
    last = tmp_path / "checkpoints" / "last.ckpt"
    saved_epoch = torch.load(last, map_location="cpu", weights_only=False)["epoch"]
    run_id = (tmp_path / "mlflow_run_id").read_text()
    result = train(cfg, dataset[0], "gnp", tracking_uri=uri, out_dir=tmp_path)
    assert result.run_id == run_id and result.epochs == 3
    history = mlflow.MlflowClient(uri).get_metric_history(run_id, "train/loss")
    steps = [m.step for m in history]
    assert len(history) == 3 and steps == sorted(set(steps)), (saved_epoch, steps)
    with pytest.raises(ConfigError, match="last.ckpt: trained with another config.*lr"):
        train(tiny(epochs=3, lr=1e-2), dataset[0], "gnp", tracking_uri=uri, out_dir=tmp_path)


def test_resume_check_reads_old_checkpoints_as_their_key_does(tmp_path: Path) -> None:
    """A checkpoint saved before `dynamics_standardise` existed counts at its legacy value (raw
    θ), which matters only with a dynamics term, and the observation model ignores the GNP's
    loss fields, as `train_key` does."""
    from gnp.training.trainer import resume_point

    def saved(module: L.LightningModule, **train: object) -> Path:
        hparams = {**module.hparams, "train_config": {**module.hparams["train_config"], **train}}
        hparams["train_config"].pop("dynamics_standardise")
        path = tmp_path / str(len(list(tmp_path.iterdir()))) / "last.ckpt"
        path.parent.mkdir()
        torch.save({"hyper_parameters": hparams}, path)
        return path

    observation = ObservationModule(ModelConfig(), TrainConfig())
    path = saved(observation, dynamics_weight=0.0, kl_weight=0.5)
    assert resume_point(observation, path.parent) == path
    with pytest.raises(ConfigError, match="lr: 0.01 -> 0.001"):
        resume_point(observation, saved(ObservationModule(ModelConfig(), TrainConfig(lr=1e-2)),
                                        ).parent)
    stats = ([0.0] * DYNAMICS_DIM, [1.0] * DYNAMICS_DIM)
    gnp = GNPModule(ModelConfig(), TrainConfig(), stats)
    with pytest.raises(ConfigError, match="dynamics_standardise: False -> True"):
        resume_point(gnp, saved(gnp).parent)
    elbo = GNPModule(ModelConfig(), TrainConfig(dynamics_weight=0.0), stats)
    path = saved(elbo)
    assert resume_point(elbo, path.parent) == path  # no dynamics term: θ's scaling is moot


def _copy(root: Path, to: Path) -> Path:
    shutil.copytree(root, to, ignore=shutil.ignore_patterns("chunks"))
    return to


def test_bad_inputs_fail_before_training(dataset: tuple[Path, str], uri: str,
                                         tmp_path: Path, capsys) -> None:
    from gnp.cli import main

    root = dataset[0]
    data = {**TINY, "name": "mismatch", "features": {"global_points": 64, "local_points": 16}}
    with pytest.raises(store.DatasetError,
                       match=r"manifest.json: .*features.global_points = 32 in the dataset, 64"):
        train(Config.model_validate(data), root, tracking_uri=uri, out_dir=tmp_path / "out")
    assert not (tmp_path / "out").exists()
    assert mlflow.MlflowClient(uri).get_experiment_by_name("mismatch") is None
    path = tmp_path / "mismatch.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["train", str(path), "--dataset", str(root), "--tracking-uri", uri]) == 2
    assert "features.global_points = 32 in the dataset" in capsys.readouterr().err

    missing = _copy(root, tmp_path / "missing")
    grasps = pd.read_parquet(missing / store.GRASPS)
    grasps.drop(columns=["label"]).to_parquet(missing / store.GRASPS)
    with pytest.raises(store.DatasetError, match=r"grasps.parquet: missing columns \['label'\]"):
        train(tiny(), missing, tracking_uri=uri, out_dir=tmp_path / "out")

    no_train = _copy(root, tmp_path / "no-train")
    objects = pd.read_parquet(no_train / store.OBJECTS)
    objects.assign(split="test").to_parquet(no_train / store.OBJECTS)
    with pytest.raises(store.DatasetError, match="no training objects"):
        train(tiny(), no_train, tracking_uri=uri, out_dir=tmp_path / "out")

    with pytest.raises(ConfigError, match="no family 'shapenet_style'"):
        train(tiny(), root, tracking_uri=uri, family="shapenet_style")
    assert not (tmp_path / "out").exists()


def test_gnp_trains_on_synthetic_objects_of_the_trained_observation_model(
        dataset: tuple[Path, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`train.synthetic_fraction` needs the family's observation model (a clear error before any
    run otherwise), finds it in its default folder, and changes what the GNP learns; with
    `train.from_observation: frozen` the GNP keeps that model's embedder and decoder and trains
    its encoder alone."""
    monkeypatch.chdir(tmp_path)  # default folders under ./runs
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"  # its own registry: the module's counts versions
    cfg = tiny(epochs=2, synthetic_fraction=1.0)
    client = mlflow.MlflowClient(uri)
    experiment = client.create_experiment("tiny-train")
    with pytest.raises(ConfigError, match=r"train.synthetic_fraction: 1.0 .*observation model of "
                                          r"family 'boxes'.*train it first"):
        train(cfg, dataset[0], "gnp", tracking_uri=uri)
    assert client.search_runs([experiment]) == [] and list(Path("runs").glob("*/boxes-gnp")) == []
    train(cfg, dataset[0], "observation", tracking_uri=uri)
    synthetic = train(cfg, dataset[0], "gnp", tracking_uri=uri)
    real = train(tiny(epochs=2), dataset[0], "gnp", tracking_uri=uri, out_dir=tmp_path / "real")
    weights = [GNPModule.load_from_checkpoint(r.checkpoint).model.state_dict()
               for r in (synthetic, real)]
    assert synthetic.epochs == 2
    assert any(not torch.equal(weights[0][k], weights[1][k]) for k in weights[0])

    frozen = train(tiny(epochs=1, from_observation="frozen"), dataset[0], "gnp", tracking_uri=uri)
    gnp = GNPModule.load_from_checkpoint(frozen.checkpoint).model
    observation = ObservationModule.load_from_checkpoint(
        train(cfg, dataset[0], "observation", tracking_uri=uri).checkpoint).model
    assert all(torch.equal(v, observation.embedder.state_dict()[k])
               for k, v in gnp.embedder.state_dict().items())
    assert all(torch.equal(v, observation.decoder.rest.state_dict()[k])
               for k, v in gnp.decoder.rest.state_dict().items())
    mean, std = torch.load(frozen.checkpoint, weights_only=False)["hyper_parameters"]["dynamics_stats"]
    w = observation.decoder.latent_layer.weight
    torch.testing.assert_close(gnp.decoder.latent_layer.weight, w * torch.tensor(std))
    torch.testing.assert_close(gnp.decoder.grasp_layer.bias,
                               observation.decoder.grasp_layer.bias + w @ torch.tensor(mean))


def test_cli_trains_both_models_with_the_flow(prefect_harness, dataset: tuple[Path, str],
                                              uri: str, tmp_path: Path, monkeypatch, capsys
                                              ) -> None:
    from gnp.cli import main

    monkeypatch.chdir(tmp_path)  # default checkpoint folder: ./runs
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY, "train": {**TINY["train"], "epochs": 2}}))
    assert main(["train", str(path), "--dataset", str(dataset[0]), "--tracking-uri", uri]) == 0
    out = capsys.readouterr().out
    assert "GNP AP" in out and "GNP mean sigma" in out and "z = 0 ablation AP" in out
    assert "observation model AP (true dynamics)" in out and "models:/gnp-boxes-observation/" in out
    assert len(list((tmp_path / "runs").glob("tiny-train-*/boxes-*/checkpoints/last.ckpt"))) == 2
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["tiny-train"],
                              filter_string="tags.`gnp.kind` = 'observation'")
    assert len(runs) == 1 and runs.iloc[0]["metrics.eval/ap_dynamics"] > 0
    reloaded = mlflow.pytorch.load_model("models:/gnp-boxes-observation/1")
    best = next((tmp_path / "runs").glob("tiny-train-*/boxes-observation/checkpoints/best-*.ckpt"))
    original = ObservationPredictor(ObservationModule.load_from_checkpoint(best).model.eval())
    batch = val_batch(dataset[0])
    args = [batch[k] for k in ObservationPredictor.input_names]
    with torch.no_grad():
        assert torch.equal(reloaded(*args), original(*args))


def test_summary_lists_every_model(trained: TrainResult) -> None:
    text = summary([trained])
    assert "context grasps" in text and trained.run_id in text and "z = 0" in text


def test_bench_train_reports_throughput_and_latency() -> None:
    from gnp.bench import train as bench

    config = ModelConfig(**SMALL_MODEL)
    result = bench.run(config=config, objects=2, context=4, targets=2, points=16, local_points=8,
                       samples=100, candidates=20, repeats=2)
    cpu = result["cpu"]
    assert cpu["train_step"]["grasps_per_s"] > 0
    assert cpu["encoder_pass"]["wall_ms_mean"] > 0 and cpu["decoder_scoring"]["n"] == 2


def test_train_key_and_the_standardise_field() -> None:
    """`train.dynamics_standardise` is part of a GNP's training identity only where it changes
    the weights (a dynamics term) and its value is not the one models were trained with before
    the field existed; the observation model never depends on it."""

    base = Config.model_validate({"name": "k", "families": [
        {"name": "boxes", "train_geometries": 1, "test_geometries": 0}]})

    def key(kind: str, **train: object) -> str:
        return train_key(base.model_copy(update={"train": base.train.model_copy(update=train)}),
                         "d", kind)

    assert key("gnp") != key("gnp", dynamics_standardise=False)
    assert key("gnp", dynamics_weight=0.0) == key("gnp", dynamics_weight=0.0,
                                                   dynamics_standardise=False)
    assert key("observation") == key("observation", dynamics_standardise=False)
    assert key("observation") == key("observation", dynamics_weight=1.0, kl_weight=0.5)


def test_encoder_pool_keys_the_gnp_alone_and_old_checkpoints_read_as_max(tmp_path: Path) -> None:
    """`model.encoder_pool` at "max" (what every model had before it existed) leaves keys and
    hashes as they were; another pool keys a new GNP training, never the observation model; a
    checkpoint without the field resumes a max-pool training only."""
    from gnp.training.trainer import resume_point

    base = Config.model_validate({"name": "k", "families": [
        {"name": "boxes", "train_geometries": 1, "test_geometries": 0}]})
    mean = base.model_copy(update={"model": base.model.model_copy(update={"encoder_pool": "mean"})})
    assert base.hash() == Config.model_validate(base.model_dump(exclude={"model"})).hash()
    assert base.hash() != mean.hash()
    assert train_key(base, "d") != train_key(mean, "d")
    assert train_key(base, "d", "observation") == train_key(mean, "d", "observation")
    wider = base.model_copy(update={"model": base.model.model_copy(update={
        "encoder_widths": (64, 64), "encoder_head_widths": (128, 128), "latent_dim": 7})})
    assert train_key(base, "d") != train_key(wider, "d")
    assert train_key(base, "d", "observation") == train_key(wider, "d", "observation"), \
        "the observation model has no encoder: GNPs of other encoders share it"
    decoder = base.model_copy(update={"model": base.model.model_copy(update={"decoder_widths": (32,)})})
    assert train_key(base, "d", "observation") != train_key(decoder, "d", "observation")
    stats = ([0.0] * DYNAMICS_DIM, [1.0] * DYNAMICS_DIM)
    old = GNPModule(ModelConfig(), TrainConfig(), stats)
    hparams = {**old.hparams, "model_config": dict(old.hparams["model_config"])}
    hparams["model_config"].pop("encoder_pool")
    path = tmp_path / "last.ckpt"
    torch.save({"hyper_parameters": hparams}, path)
    assert resume_point(old, tmp_path) == path
    with pytest.raises(ConfigError, match="encoder_pool: max -> mean"):
        resume_point(GNPModule(ModelConfig(encoder_pool="mean"), TrainConfig(), stats), tmp_path)


def test_posterior_objective_trains_the_encoder_alone_on_synthetic_histories(
        dataset: tuple[Path, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`train.objective: posterior` (neural posterior estimation on the frozen observation
    model, docs/design.md §5) keeps the observation model's embedder and decoder, changes the
    encoder, logs its NLL per epoch, and is refused without a frozen decoder, naming the field."""
    from gnp.training.histories import HistoriesDataModule

    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with pytest.raises(ValueError, match="objective: 'posterior' .*from_observation: frozen"):
        tiny(objective="posterior")
    with pytest.raises(ValueError, match="synthetic_fraction: applies to the 'elbo' objective"):
        tiny(objective="posterior", from_observation="frozen", synthetic_fraction=0.5)
    cfg = tiny(epochs=2, from_observation="frozen", objective="posterior", histories_per_epoch=32,
               history_grasps=12, history_batch_size=8)
    observation = ObservationModule.load_from_checkpoint(
        train(cfg, dataset[0], "observation", tracking_uri=uri).checkpoint).model
    result = train(cfg, dataset[0], "gnp", tracking_uri=uri)
    gnp = GNPModule.load_from_checkpoint(result.checkpoint).model
    assert result.epochs == 2
    assert all(torch.equal(v, observation.embedder.state_dict()[k])
               for k, v in gnp.embedder.state_dict().items())
    L.seed_everything(cfg.seed, verbose=False)
    untrained = GNPModule(cfg.model, cfg.train).model.encoder.state_dict()
    assert any(not torch.equal(v, untrained[k]) for k, v in gnp.encoder.state_dict().items())
    history = mlflow.MlflowClient(uri).get_metric_history(result.run_id, "train/dynamics_nll")
    assert len(history) == 2 and all(torch.isfinite(torch.tensor(m.value)) for m in history)
    data = HistoriesDataModule(dataset[0], cfg.train, "boxes", seed=cfg.seed)
    data.attach(gnp, None)
    batch = next(iter(data.train_dataloader()))
    assert batch["grasps"].shape[:2] == (8, 12) and len(data.geometries) == 4
    low, high = data.geometries.low, data.geometries.high
    assert bool((low < high).all())


@pytest.mark.parametrize("pool", ["max", "mean", "max_mean", "max_mean_sites"])
def test_prefix_states_are_each_prefix_pooled(pool: str) -> None:
    """The running max / sum / count of `prefix_states` is, at every t, the encoder's own pooled
    state of the first t grasps, so the posterior loss scores exactly q(z | D_t)."""
    from gnp.models.components.encoder import Encoder
    from gnp.models.histories import prefix_states

    torch.manual_seed(0)
    encoder = Encoder(7, (16, 8), (8,), 5, pool, "full" if pool == "max_mean_sites" else "diagonal")
    features = torch.randn(3, 6, encoder.feature_dim)
    states = prefix_states(encoder, features)
    for t in range(1, 7):
        torch.testing.assert_close(states[:, t - 1], encoder.pool(features[:, :t]))


def test_synthetic_history_labels_follow_the_decoder() -> None:
    """Labels of a synthetic history are Bernoulli draws of the decoder at θ: their mean over
    many draws is p(y | grasp, θ)."""
    from gnp.models.gnp import GNP
    from gnp.models.histories import synthetic_labels

    torch.manual_seed(0)
    gnp = GNP(ModelConfig(**SMALL_MODEL)).eval()
    grasps, theta = torch.randn(1, 4, gnp.embedder.embedding_dim), torch.randn(1, DYNAMICS_DIM)
    p = gnp.logits(grasps, theta.unsqueeze(1)).squeeze(1).sigmoid()
    with torch.no_grad():
        draws = torch.stack([synthetic_labels(gnp, grasps, theta) for _ in range(4000)])
    torch.testing.assert_close(draws.mean(0), p, atol=0.03, rtol=0)


def test_distilled_filter_targets_are_the_filters_posteriors_on_real_histories(
        dataset: tuple[Path, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`train.distil_weight` (docs/design.md §5, "distilled filter"): the first epoch runs IBIS
    on real histories of the training objects and keeps its posterior moments in the training's
    folder; each is the filter's own (standardised) after that prefix of the object's labelled
    grasps; the term is logged per epoch, and the field is refused outside the posterior objective.
    The targets keep the filter's covariance, which a full-covariance q trains on."""
    from gnp.data.dataset import GraspDataset
    from gnp.data.prior import prior_box
    from gnp.inference.models import ObservationLikelihood
    from gnp.inference.particle_filter import ParticleFilter
    from gnp.inference.moves import weighted_moments
    from gnp.models.components.support import BoxLogit
    from gnp.models.distil import FilterTargets
    from gnp.training.histories import TARGETS_FILE

    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with pytest.raises(ValueError, match="distil_weight: .*'posterior' objective"):
        tiny(distil_weight=1.0)
    cfg = tiny(epochs=1, from_observation="frozen", objective="posterior", histories_per_epoch=16,
               history_grasps=6, history_batch_size=8, distil_weight=1.0, distil_particles=64,
               distil_histories=2)
    observation = ObservationModule.load_from_checkpoint(
        train(cfg, dataset[0], "observation", tracking_uri=uri).checkpoint).model
    result = train(cfg, dataset[0], "gnp", tracking_uri=uri)
    history = mlflow.MlflowClient(uri).get_metric_history(result.run_id, "train/distil")
    assert len(history) == 1 and torch.isfinite(torch.tensor(history[0].value))
    fit = mlflow.MlflowClient(uri).get_run(result.run_id).data.metrics
    assert fit["probe/fit_z2_t5"] >= 0 and fit["probe/fit_sd_ratio_t5"] > 0  # held-out fit to the filter
    assert fit["probe/own_ig_fit_z2_t5"] >= 0 and fit["probe/own_ig_fit_sd_ratio_t5"] > 0  # on its IG picks
    targets = FilterTargets(**torch.load(Path(result.checkpoint).parents[1] / TARGETS_FILE))
    objects = GraspDataset(dataset[0], "train", ("train",), ("boxes",))
    assert len(targets) == 2 * len(objects) and targets.mean.shape == (len(targets), 6, DYNAMICS_DIM)
    assert bool((targets.var > 0).all())
    torch.testing.assert_close(targets.var, targets.cov.diagonal(dim1=-2, dim2=-1))
    mean, std = GNPModule.load_from_checkpoint(result.checkpoint).dynamics_stats
    item = objects[0]
    order = np.random.default_rng([cfg.seed, 0]).permutation(len(item["labels"]))[:6]
    seed = int(np.random.SeedSequence([cfg.seed, 0]).generate_state(2)[0])
    likelihood = ObservationLikelihood(observation)
    h = likelihood.features(item["object_cloud"], item["grasps"], item["local"])
    pf = ParticleFilter(likelihood, *prior_box(item["object_cloud"]), 64, "ibis", seed=seed)
    for t, i in enumerate(order):
        pf.update(h[i : i + 1], item["labels"][i : i + 1])
        torch.testing.assert_close(targets.mean[0, t], ((pf.mean().double() - mean) / std).float())
        torch.testing.assert_close(targets.cov[0, t], (pf.covariance() / (std[:, None] * std)).float())
    assert torch.equal(targets.labels[0], item["labels"][order])
    support = BoxLogit(*prior_box(item["object_cloud"]))
    for t, i in enumerate(order):  # the particles' logit coordinates in the box, as kept
        pf_t = ParticleFilter(likelihood, *prior_box(item["object_cloud"]), 64, "ibis", seed=seed)
        for j in order[: t + 1]:
            pf_t.update(h[j : j + 1], item["labels"][j : j + 1])
        u_mean, u_cov = weighted_moments(support.logit(pf_t.particles), pf_t.weights())
        torch.testing.assert_close(targets.logit_mean[0, t], u_mean.float())
        torch.testing.assert_close(targets.logit_cov[0, t], u_cov.float())
        if t == 2:
            break
    boxed = Config.model_validate({**cfg.model_dump(), "model": {
        **cfg.model.model_dump(), "encoder_covariance": "full", "encoder_support": "prior_box"}})
    boxed_result = train(boxed, dataset[0], "gnp", tracking_uri=uri)  # its own key: a new training
    assert Path(boxed_result.checkpoint).parents[1] != Path(result.checkpoint).parents[1]
    trained = GNPModule.load_from_checkpoint(boxed_result.checkpoint).model
    torch.testing.assert_close(trained.dynamics_std, std.float())  # it maps a cloud to its box
    with torch.no_grad():
        mu, scale = trained.posterior(targets.grasps[:2], targets.labels[:2])
    assert scale.shape == (2, DYNAMICS_DIM, DYNAMICS_DIM) and torch.equal(scale, scale.tril())
    mlflow.set_tracking_uri(uri)
    registered = mlflow.pytorch.load_model(boxed_result.model_uri)
    batch = val_batch(dataset[0])
    with torch.no_grad():  # the registered predictor reads q's mean through each object's box
        ctx = trained.embed(batch["object_cloud"], batch["context_grasps"], batch["context_local"])
        z = trained.support(batch["object_cloud"]).latent(trained.posterior(ctx, batch["context_labels"])[0])
        tgt = trained.embed(batch["object_cloud"], batch["target_grasps"], batch["target_local"])
        expected = trained.logits(tgt, z.unsqueeze(-2)).squeeze(-2).sigmoid()
        torch.testing.assert_close(registered(*[batch[k] for k in GNPPredictor.input_names]), expected)
    belief = registered_belief(boxed_result.model_uri, uri, object_cloud=item["object_cloud"])
    for got, want in zip(belief.support, trained.support(item["object_cloud"]), strict=True):
        torch.testing.assert_close(got, want)  # a robot's belief on the object's own box
    with pytest.raises(ConfigError, match="object_cloud"):
        registered_belief(boxed_result.model_uri, uri)


def test_distil_loss_is_the_cross_entropy_from_the_filters_gaussian() -> None:
    """With zero variance the distilled filter's term is −log q(θ = mean | D_t); the variance
    adds var / 2σ² per dimension (the Gaussian cross-entropy in closed form)."""
    from torch.distributions import Normal

    from gnp.models.gnp import GNP
    from gnp.models.histories import distil_loss, prefix_states

    torch.manual_seed(0)
    gnp = GNP(ModelConfig(**SMALL_MODEL, encoder_pool="max_mean")).eval()
    grasps, labels = torch.randn(2, 4, gnp.embedder.embedding_dim), (torch.rand(2, 4) > 0.5).float()
    mean, var = torch.randn(2, 4, DYNAMICS_DIM), torch.rand(2, 4, DYNAMICS_DIM)
    enc = gnp.encoder
    with torch.no_grad():
        mu, sigma = enc.head(prefix_states(enc, enc.point_features(grasps, labels)))
        exact = -Normal(mu, sigma).log_prob(mean).sum(-1).mean()
        torch.testing.assert_close(distil_loss(gnp, grasps, labels, mean, torch.zeros_like(var)), exact)
        spread = (var / (2 * sigma**2)).sum(-1).mean()
        torch.testing.assert_close(distil_loss(gnp, grasps, labels, mean, var), exact + spread)


def test_posterior_fit_is_zero_error_and_unit_spread_against_q_itself() -> None:
    """`posterior_fit` against targets that are q's own moments: z² 0 and σ ratio 1 at every
    step; against a filter with twice q's σ and mean one filter-σ away: z² 1, ratio ½."""
    from gnp.evaluation.posterior_fit import posterior_fit
    from gnp.models.distil import FilterTargets
    from gnp.models.gnp import GNP
    from gnp.models.histories import prefix_states

    torch.manual_seed(0)
    gnp = GNP(ModelConfig(**SMALL_MODEL, encoder_pool="max_mean")).eval()
    grasps, labels = torch.randn(3, 6, gnp.embedder.embedding_dim), (torch.rand(3, 6) > 0.5).float()
    enc = gnp.encoder
    with torch.no_grad():
        mu, sigma = enc.head(prefix_states(enc, enc.point_features(grasps, labels)))
    d = DYNAMICS_DIM
    exact = posterior_fit(gnp, FilterTargets(grasps, labels, mu[..., :d], sigma[..., :d] ** 2), (1, 5))
    assert exact == pytest.approx({"fit_z2_t1": 0, "fit_sd_ratio_t1": 1, "fit_z2_t5": 0, "fit_sd_ratio_t5": 1})
    wide = 2 * sigma[..., :d]
    off = posterior_fit(gnp, FilterTargets(grasps, labels, mu[..., :d] + wide, wide**2), (5, 25))
    assert off == pytest.approx({"fit_z2_t5": 1, "fit_sd_ratio_t5": 0.5})


def test_distilled_filter_histories_picked_by_information_gain_are_the_filters_own_choices(
        dataset: tuple[Path, str]) -> None:
    """`train.distil_ig_fraction`: the last histories of each object are the grasps the filter
    picks one by one by BALD among those not yet taken (all distinct), with their own labels
    and embeddings; the random orderings before them are those of a random-only run."""
    from gnp.acquisition import bald
    from gnp.data.dataset import GraspDataset
    from gnp.data.prior import prior_box
    from gnp.inference.models import ObservationLikelihood
    from gnp.inference.particle_filter import ParticleFilter
    from gnp.models.gnp import GNP, ObservationModel
    from gnp.training.distil import filter_targets

    torch.manual_seed(0)
    config = ModelConfig(**SMALL_MODEL)
    gnp, observation = GNP(config).eval(), ObservationModel(config).eval()
    objects = GraspDataset(dataset[0], "train", ("train",), ("boxes",))
    args = (gnp, observation, objects, None, 5, 2, 32, 7)
    picked = filter_targets(*args, workers=1, ig_fraction=0.5)
    random = filter_targets(*args, workers=1)
    assert len(picked) == 2 * len(objects)
    torch.testing.assert_close(picked.mean[0::2], random.mean[0::2])  # history 0 of each object
    item = objects[0]
    likelihood = ObservationLikelihood(observation)
    h = likelihood.features(item["object_cloud"], item["grasps"], item["local"])
    seed = int(np.random.SeedSequence([7, 0]).generate_state(2)[1])
    pf = ParticleFilter(likelihood, *prior_box(item["object_cloud"]), 32, "ibis", seed=seed)
    left, chosen = list(range(h.shape[0])), []
    for t in range(5):
        gain = bald.score(pf, h[left])
        i = left.pop(int(gain.argmax()))
        chosen.append(i)
        pf.update(h[i : i + 1], item["labels"][i : i + 1])
        torch.testing.assert_close(picked.mean[1, t], pf.mean().float())
    assert len(set(chosen)) == 5
    assert torch.equal(picked.labels[1], item["labels"][chosen])
    with torch.no_grad():
        emb = gnp.embed(item["object_cloud"][None], item["grasps"][None], item["local"][None])[0]
    torch.testing.assert_close(picked.grasps[1], emb[chosen])


def test_gnp_configs_of_one_dataset_share_one_registered_observation_model(
        dataset: tuple[Path, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A config that changes only the GNP (here its encoder and its name) finds the observation
    model another config trained and registered, instead of registering the same weights again."""
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    first = train(tiny(epochs=1), dataset[0], "observation", tracking_uri=uri)
    other = Config.model_validate({**TINY, "name": "tiny-train-wide",
                                   "model": {**SMALL_MODEL, "encoder_widths": [64, 64]},
                                   "train": {**TINY["train"], "epochs": 1}})
    second = train(other, dataset[0], "observation", tracking_uri=uri)
    assert second.reused and (second.run_id, second.version) == (first.run_id, first.version)
    assert second.experiment == "tiny-train"
    client = mlflow.MlflowClient(uri)
    assert len(client.search_model_versions("name = 'gnp-boxes-observation'")) == 1
    alias = client.get_model_version_by_alias("gnp-boxes-observation", "tiny-train-wide-latest")
    assert str(alias.version) == first.version
    assert [r.info.run_name for r in client.search_runs(
        [e.experiment_id for e in client.search_experiments()])] == ["train-boxes-observation"]


def test_own_information_gain_histories_are_the_gnps_choices(dataset: tuple[Path, str]) -> None:
    """`own_ig_orders`: after a random first grasp, each history takes the grasp of highest
    linearised information gain under the GNP's own posterior among those not yet taken, and
    the filter's targets follow exactly those histories, with their labels and embeddings."""
    from gnp.acquisition import info_gain
    from gnp.data.dataset import GraspDataset
    from gnp.inference.amortized import AmortizedBelief
    from gnp.inference.models import GNPModel
    from gnp.models.gnp import GNP, ObservationModel
    from gnp.training.distil import filter_targets, own_ig_orders

    torch.manual_seed(0)
    config = ModelConfig(**SMALL_MODEL)
    gnp, observation = GNP(config).eval(), ObservationModel(config).eval()
    objects = GraspDataset(dataset[0], "train", ("train",), ("boxes",))
    orders = own_ig_orders(gnp, objects, None, 5, 2, seed=7)
    assert len(orders) == len(objects) and all(o.shape == (2, 5) for o in orders)
    assert all(len(set(h.tolist())) == 5 for o in orders for h in o)
    assert all(torch.equal(a, b) for a, b in zip(orders, own_ig_orders(gnp, objects, None, 5, 2, seed=7)))
    item = objects[0]
    with torch.no_grad():
        emb = gnp.embed(item["object_cloud"][None], item["grasps"][None], item["local"][None])[0]
    belief = AmortizedBelief(GNPModel(gnp), method="mean", information_gain="linearised")
    history = orders[0][1].tolist()
    for t, i in enumerate(history):
        if t:
            left = [j for j in range(len(emb)) if j not in history[:t]]
            assert left[int(info_gain.score(belief, emb[left]).argmax())] == i
        belief.update(emb[i][None], item["labels"][i][None])
    targets = filter_targets(gnp, observation, objects, None, 5, 2, 16, 7, workers=1, orders=orders)
    assert len(targets) == 2 * len(objects)
    assert torch.equal(targets.labels[1], item["labels"][orders[0][1]])
    torch.testing.assert_close(targets.grasps[1], emb[orders[0][1]])


def test_own_information_gain_rounds_join_the_distilled_targets(
        dataset: tuple[Path, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`train.distil_own_ig_epochs`: at each listed epoch the GNP's own choices add
    `distil_own_ig_histories` histories per training object, kept in the training's folder; a
    rerun finds the finished training; the fields are refused without the distilled term or out
    of order, naming the field."""
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    posterior = {"from_observation": "frozen", "objective": "posterior", "histories_per_epoch": 16,
                 "history_grasps": 5, "history_batch_size": 8}
    with pytest.raises(ValueError, match="distil_own_ig_epochs: .*needs distil_weight > 0"):
        tiny(distil_own_ig_epochs=[1], **posterior)
    with pytest.raises(ValueError, match=r"distil_own_ig_epochs: need increasing epochs of at least 1"):
        tiny(distil_own_ig_epochs=[2, 1], distil_weight=1.0, **posterior)
    cfg = tiny(epochs=3, distil_weight=1.0, distil_particles=16, distil_histories=1,
               distil_own_ig_epochs=[1, 2], distil_own_ig_histories=1, **posterior)
    assert cfg.hash() != tiny(epochs=3, distil_weight=1.0, distil_particles=16, distil_histories=1,
                              **posterior).hash()
    train(cfg, dataset[0], "observation", tracking_uri=uri)
    result = train(cfg, dataset[0], "gnp", tracking_uri=uri)
    assert result.epochs == 3
    folder = Path(result.checkpoint).parents[1]
    n_objects = len(pd.read_parquet(dataset[0] / "objects.parquet").query("split == 'train'"))
    for epoch in (1, 2):
        kept = torch.load(folder / f"filter_targets_own_ig_{epoch}.pt", weights_only=False)
        assert kept["labels"].shape == (n_objects, 5)
    assert not (folder / "filter_targets_own_ig_0.pt").exists()
    again = train(cfg, dataset[0], "gnp", tracking_uri=uri)
    assert again.reused and again.version == result.version
