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

from gnp.models.config import DYNAMICS_DIM, GRASP_DIM, ModelConfig, TrainConfig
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
    def rand(*shape: int) -> Tensor:
        return torch.randn(*shape, generator=g).to(device)

    def labels(n: int) -> Tensor:
        return torch.randint(0, 2, (objects, n), generator=g).float().to(device)

    return {
        "object_cloud": rand(objects, points, 3),
        "context_grasps": rand(objects, context, GRASP_DIM),
        "context_local": rand(objects, context, local_points, 3),
        "context_labels": labels(context),
        "target_grasps": rand(objects, targets, GRASP_DIM),
        "target_local": rand(objects, targets, local_points, 3),
        "target_labels": labels(targets),
        "dynamics": rand(objects, DYNAMICS_DIM).clamp(-1, 1),
    }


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
        obj = model.embedder.embed_object(one["object_cloud"][0])
        h = model.decoder.grasp_features(
            model.embedder.embed_grasps(obj, one["target_grasps"][0], one["target_local"][0]))

        def encode() -> None:
            o = model.embedder.embed_object(one["object_cloud"][0])
            emb = model.embedder.embed_grasps(o, one["context_grasps"][0], one["context_local"][0])
            model.posterior(emb, one["context_labels"][0])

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
