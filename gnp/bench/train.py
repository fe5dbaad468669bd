"""`gnp bench train`: training throughput and inference latency of a GNP of the configured sizes.

On random inputs of the dataset's shapes (default: the docs/design.md §4 clouds, the paper's 16
objects × 50 grasps a batch): grasps/s of one Eq. 1 training step (forward, backward, Adam), the
latency of one encoder pass (embed an object's context and compute q(z | D)) and of decoder scoring
of 10,000 latent samples × 200 grasps (grasp features computed once, as in belief updates). On the
CPU and, when present, on the GPU; mean ± std over repeats after warm-up.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch
from torch import Tensor

from gnp.model_config import ModelConfig, TrainConfig
from gnp.models.datamodule import random_batch
from gnp.models.gnp import GNP
from gnp.models.loss import gnp_loss

WARMUP = 2


def _timed(fn: Callable[[], object], repeats: int, device: torch.device) -> dict[str, float]:
    def sync() -> None:
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    for _ in range(WARMUP):
        fn()
    sync()
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        sync()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return {"wall_ms_mean": 1e3 * statistics.fmean(wall),
            "wall_ms_std": 1e3 * statistics.pstdev(wall),
            "cpu_ms_mean": 1e3 * statistics.fmean(cpu), "n": repeats}


def _batch(objects: int, context: int, targets: int, points: int, local_points: int,
           device: torch.device, g: torch.Generator) -> dict[str, Tensor]:
    batch = random_batch(objects, context, targets, points, local_points, g)
    return {k: v.to(device) for k, v in batch.items()}


def _bench_device(device: torch.device, config: ModelConfig, objects: int, context: int,
                  targets: int, points: int, local_points: int, samples: int, candidates: int,
                  repeats: int, seed: int) -> dict[str, dict[str, float]]:
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    model = GNP(config).to(device)
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    batch = _batch(objects, context, targets, points, local_points, device, g)

    def step() -> None:
        optimiser.zero_grad(set_to_none=True)
        gnp_loss(model, batch, context // 2,
                 dynamics_weight=TrainConfig().dynamics_weight).loss.backward()
        optimiser.step()

    train = _timed(step, repeats, device)
    train["grasps_per_s"] = objects * (context + targets) / (train["wall_ms_mean"] / 1e3)

    one = _batch(1, context, candidates, points, local_points, device, g)
    z = torch.randn(samples, config.latent_dim, generator=g).to(device)
    with torch.no_grad():
        h = model.decoder.grasp_features(
            model.embed(one["object_cloud"], one["target_grasps"], one["target_local"])[0])

        def encode() -> None:
            emb = model.embed(one["object_cloud"], one["context_grasps"], one["context_local"])
            model.posterior(emb[0], one["context_labels"][0])

        encoder = _timed(encode, repeats, device)
        decoder = _timed(lambda: model.decoder.logits(h, z), repeats, device)
    return {"train_step": train, "encoder_pass": encoder, "decoder_scoring": decoder}


def run(seed: int = 0, config: ModelConfig | None = None, objects: int = 16, context: int = 40,
        targets: int = 10, points: int = 256, local_points: int = 64, samples: int = 10_000,
        candidates: int = 200, repeats: int = 10) -> dict:
    """The benchmark on the CPU (and on CUDA when available), as a JSON-ready dict."""
    config = config or ModelConfig()
    shapes = {"objects": objects, "context": context, "targets": targets, "points": points,
              "local_points": local_points, "samples": samples, "candidates": candidates}
    devices = [torch.device("cpu")] + ([torch.device("cuda")] if torch.cuda.is_available() else [])
    out: dict = {"threads": torch.get_num_threads(), "shapes": shapes,
                 "model": config.model_dump(mode="json")}
    for device in devices:
        out[device.type] = _bench_device(device, config, repeats=repeats, seed=seed, **shapes)
        if device.type == "cuda":
            out["cuda"]["name"] = torch.cuda.get_device_name(device)
    return out
