"""``python -m macronav.bench ssl``: pre-training throughput of both encoder presets, and our encoder against timm.

1. Training samples/s (forward, backward, AdamW step) per SSL task and for the uniform task mix, small and
   paper presets, on synthetic room maps (the compute does not depend on map content).
2. Steps/s of the whole pre-training loop (``Pretrainer.run``'s step: batch assembly from int8 shards, flips,
   noise, masks, forward, backward, AdamW), small preset, uniform task mix, on synthetic int8 maps.
3. Forward + backward time of our ``ContextEncoder`` against ``timm``'s ``VisionTransformer`` of the same size
   (input, patch, width, depth, heads, MLP ratio; no class token), timed alternately in the same run.
   Target: ours is not slower (ratio timm / ours >= 1).
"""

from __future__ import annotations

import argparse
import importlib
import os
import importlib.abc
import importlib.machinery
import sys
import time
import types

import numpy as np
import torch

from macronav.bench.common import Row, format_table
from macronav.models import build_encoder
from macronav.ssl.tasks import TASKS, SSLModel, make_masks, task_config_for


def synthetic_maps(batch: int, size: int, seed: int = 0) -> torch.Tensor:
    """Room-like maps ``(B, 1, S, S)``: unknown outside, occupied walls, free inside."""
    rng = np.random.default_rng(seed)
    out = np.zeros((batch, 1, size, size), np.float32)
    for i in range(batch):
        r0, c0 = rng.integers(0, size // 3, size=2)
        r1, c1 = r0 + rng.integers(size // 3, size // 2), c0 + rng.integers(size // 3, size // 2)
        out[i, 0, r0:r1, c0:c1] = -1
        out[i, 0, r0 + 1 : r1 - 1, c0 + 1 : c1 - 1] = 1
    return torch.from_numpy(out)


def _timed(fn, repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def training_rates(preset: str, batch: int, repeats: int, device: torch.device) -> dict[str, float]:
    """Samples/s of one training step per task, and of the uniform mix (harmonic mean of the three)."""
    torch.manual_seed(0)
    enc = build_encoder(preset)
    model = SSLModel(enc, task_config_for(preset)).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    x = synthetic_maps(batch, enc.input_size).to(device)
    rng = np.random.default_rng(0)
    amp = device.type == "cuda"
    rates = {}
    for task in TASKS:
        masks = make_masks(task, batch, enc.grid_size, model.config, rng)

        def step():
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=amp):
                loss, _ = model.task_loss(task, x, masks)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if device.type == "cuda":
                torch.cuda.synchronize()

        rates[task] = batch / _timed(step, repeats)
    rates["mix"] = len(TASKS) / sum(1.0 / rates[t] for t in TASKS)
    return rates


class _StubTorchvision(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Stands in for a torchvision whose compiled ops do not load; timm imports it but its ViT never uses it."""

    class _AnyMeta(type):
        def __getattr__(cls, name):
            if name.startswith("__"):
                raise AttributeError(name)
            return _StubTorchvision._AnyMeta(name, (torch.nn.Module,), {})

    class _Module(types.ModuleType):
        def __getattr__(self, name):
            if name.startswith("__"):
                raise AttributeError(name)
            value = _StubTorchvision._AnyMeta(name, (torch.nn.Module,), {})
            setattr(self, name, value)
            return value

    def find_spec(self, fullname, path, target=None):
        if fullname == "torchvision" or fullname.startswith("torchvision."):
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        return self._Module(spec.name)

    def exec_module(self, module):
        module.__path__ = []


def import_timm_vit() -> tuple[type, str]:
    """timm's ``VisionTransformer`` and a note; works around a broken torchvision install when needed."""
    try:
        from timm.models.vision_transformer import VisionTransformer  # noqa: PLC0415

        return VisionTransformer, ""
    except (RuntimeError, ImportError, AttributeError) as err:
        for name in [m for m in sys.modules if m == "timm" or m.startswith(("timm.", "torchvision"))]:
            del sys.modules[name]
        sys.meta_path.insert(0, _StubTorchvision())
        module = importlib.import_module("timm.models.vision_transformer")
        return module.VisionTransformer, f"torchvision stubbed ({type(err).__name__}: {str(err)[:60]})"


def pipeline_rate(preset: str, batch: int, steps: int, threads: int) -> dict[str, float]:
    """Steps/s and samples/s of ``Pretrainer``'s full training step (data, masks, model, optimiser), task mix."""
    import tempfile  # noqa: PLC0415

    from macronav.ssl.train import PretrainConfig, Pretrainer  # noqa: PLC0415

    size = build_encoder(preset).input_size
    maps = (synthetic_maps(256, size).numpy()[:, 0] * 127).astype(np.int8)
    with tempfile.TemporaryDirectory() as tmp:
        config = PretrainConfig(preset=preset, out=tmp, steps=steps + 3, batch_size=batch, threads=threads,
                                device="cpu", figures=False)
        trainer = Pretrainer(config, train_maps=maps, val_maps=maps[:32])
        run_steps = getattr(trainer, "run_steps", None)
        for _ in range(3):  # warm-up
            trainer.train_step()
        t0, c0 = time.perf_counter(), time.process_time()
        if run_steps is not None:  # the prefetching loop, when the trainer has one
            run_steps(steps)
        else:
            for _ in range(steps):
                trainer.train_step()
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        close = getattr(trainer, "close", None)
        if close is not None:
            close()
    return {"steps_per_s": steps / dt, "samples_per_s": steps * batch / dt, "cpu_s_per_step": cpu / steps}


def ours_vs_timm(preset: str, batch: int, repeats: int, device: torch.device) -> Row:
    """Forward + backward of the full token sequence, ours against timm's ViT of the same size, alternated."""
    VisionTransformer, note = import_timm_vit()
    torch.manual_seed(0)
    ours = build_encoder(preset).to(device)
    c = ours.config
    peer = VisionTransformer(img_size=c.input_size, patch_size=c.patch_size, in_chans=c.in_chans, embed_dim=c.dim,
                             depth=c.depth, num_heads=c.heads, mlp_ratio=c.mlp_ratio, class_token=False,
                             global_pool="", num_classes=0, qkv_bias=True).to(device)
    x = synthetic_maps(batch, c.input_size).to(device)
    n_ours = sum(p.numel() for p in ours.parameters())
    n_peer = sum(p.numel() for p in peer.parameters())

    def run(model, features):
        def go():
            out = features(x)
            out.square().mean().backward()
            model.zero_grad(set_to_none=True)
            if device.type == "cuda":
                torch.cuda.synchronize()
        return go

    fa, fb = run(ours, ours), run(peer, peer.forward_features)
    fa(), fb()
    ta, tb = [], []
    for _ in range(repeats):  # alternate so that machine load hits both alike
        ta.append(_timed(fa, 1, warmup=0))
        tb.append(_timed(fb, 1, warmup=0))
    ours_ms, peer_ms = 1e3 * float(np.median(ta)), 1e3 * float(np.median(tb))
    extra = f"params ours {n_ours / 1e6:.2f} M, timm {n_peer / 1e6:.2f} M; batch {batch}"
    return Row(f"encoder fwd+bwd, {preset} ({c.num_tokens} tokens x {c.dim}, L={c.depth})", ours_ms,
               "timm VisionTransformer", peer_ms, target=1.0, note="; ".join(filter(None, [extra, note])))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m macronav.bench ssl", description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="timed steps per measurement (median)")
    parser.add_argument("--small-batch", type=int, default=64)
    parser.add_argument("--paper-batch", type=int, default=8)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--presets", default="small,paper")
    parser.add_argument("--pipeline-steps", type=int, default=30, help="timed steps of the full loop (0 = skip)")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    print(f"device {device}, torch {torch.__version__}, {torch.get_num_threads()} threads")
    rows = []
    print("| preset | batch | " + " | ".join(f"{t.upper()} samples/s" for t in TASKS) + " | uniform mix samples/s |")
    print("|---|---:|" + "---:|" * (len(TASKS) + 1))
    for preset in args.presets.split(","):
        batch = args.small_batch if preset == "small" else args.paper_batch
        rates = training_rates(preset, batch, args.repeats, device)
        print(f"| {preset} | {batch} | " + " | ".join(f"{rates[t]:.3g}" for t in TASKS) + f" | {rates['mix']:.3g} |", flush=True)
        try:
            rows.append(ours_vs_timm(preset, batch, args.repeats, device))
        except ImportError as err:  # timm is optional
            print(f"(no timm comparison: {err})")
    if args.pipeline_steps and "small" in args.presets.split(","):
        r = pipeline_rate("small", args.small_batch, args.pipeline_steps, args.threads)
        print(f"\nfull pre-training loop, small preset, batch {args.small_batch}, task mix: "
              f"{r['steps_per_s']:.3f} steps/s ({r['samples_per_s']:.1f} samples/s), {r['cpu_s_per_step']:.3f} CPU s/step "
              f"(load average {os.getloadavg()[0]:.1f})", flush=True)
    print()
    print(format_table(rows))
    return 0
