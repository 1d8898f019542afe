"""Multi-task self-supervised pre-training of the context encoder (paper §III-B, docs/method.md §6).

``mode="sample"`` (the paper): each step draws one task uniformly from ``tasks`` and back-propagates only its loss.
``mode="joint"`` (the authors' release): each step sums the losses of all ``tasks``.

Everything random in a step (task, batch indices, flips/rotations, input noise, masks) comes from
``numpy.random.default_rng([seed, step])``, so a resumed run replays exactly the steps an uninterrupted one would;
the learning rate is a pure function of the step (linear warm-up, then cosine), so the schedule continues too.

Speed (2 CPU cores): the next step's batch (int8 gather from memory-mapped shards, flips, noise, masks, all
batched numpy) is assembled in a background thread while the current step computes, and AdamW runs fused.

Run folder: ``last.pt`` (atomic checkpoint), ``encoder.pt`` (encoder alone), ``train.csv`` and ``val.csv`` (logs),
``tb/`` (TensorBoard), ``.lock`` (held while a process trains there: a second one stops with an error),
``metrics.json`` (``{"fov", "spm", "mae"}`` validation MSE, beside ``"trivial"``: the MSE
of predicting "all unknown" (0) on the same masks and maps, and ``"ratio"`` = MSE / trivial), ``summary.json``,
``figures/``.
"""

from __future__ import annotations

import csv
import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from macronav._atomic import atomic_write_text
from macronav._runlock import RunLock
from macronav.models.checkpoint import atomic_torch_save, read_checkpoint
from macronav.models.encoder import ContextEncoder, PRESETS, encoder_from_payload, encoder_payload, save_encoder
from macronav.ssl import augment
from macronav.ssl import data as D
from macronav.ssl.tasks import TASKS, SSLModel, make_masks, task_config_for

CHECKPOINT_FORMAT = "macronav-ssl-pretrain"
MODES = ("sample", "joint")
# Settings that define the optimisation trajectory: a resume must not change them.
SCHEDULE_FIELDS = ("preset", "tasks", "mode", "steps", "batch_size", "lr", "min_lr", "warmup_steps", "weight_decay",
                   "grad_clip", "seed", "augment", "noise", "encoder_overrides", "task_overrides")
TRAIN_COLUMNS = ["step", "task", "loss", "loss_fov", "loss_spm", "loss_mae", "lr", "grad_norm", "samples_per_s", "elapsed_s"]


@dataclass
class PretrainConfig:
    """Settings of one pre-training run (``macronav pretrain``).

    Attributes:
        preset: encoder preset, ``"small"`` or ``"paper"``.
        tasks: tasks to train, a subset of ``("fov", "spm", "mae")``.
        mode: ``"sample"`` (one uniformly drawn task per step) or ``"joint"`` (sum of all task losses).
        data: folder written by ``macronav ssl-data`` (``train`` and ``val`` splits).
        out: run folder.
        steps: total optimiser steps; the cosine schedule spans exactly these.
        batch_size: samples per step.
        lr: peak AdamW learning rate (paper: 1e-4).
        min_lr: learning rate at the end of the cosine.
        warmup_steps: linear warm-up steps from 0 to ``lr``.
        weight_decay: AdamW decoupled weight decay (not applied to biases, norms, positions, mask tokens).
        grad_clip: gradient-norm clip (0 = off).
        seed: seeds the initial weights and every step's randomness.
        threads: ``torch.set_num_threads`` (0 = leave PyTorch's default).
        device: ``"auto"`` (CUDA when present), ``"cpu"`` or ``"cuda"``.
        amp: ``"auto"`` (bfloat16 autocast on CUDA only), ``"on"`` or ``"off"``.
        augment: random flips / 90-degree rotations of each sample.
        noise: sensor-like input noise (targets stay clean), see :mod:`macronav.ssl.augment`.
        log_every: steps between TensorBoard points and progress-bar updates (CSV gets every step).
        val_every: steps between validations (0 = only at the end).
        ckpt_every: steps between checkpoints.
        val_samples: held-out samples used per validation (0 = all).
        val_batch: batch size of validation.
        max_minutes: stop (with a checkpoint) after this many minutes of this invocation; resume continues.
        resume: continue from ``out/last.pt`` when it exists.
        prefetch: assemble the next batch in a background thread during the current step.
        figures: write reconstruction, attention and curve figures at the end.
        encoder_overrides: EncoderConfig fields changed from the preset.
        task_overrides: TaskConfig fields changed from the preset's.
    """

    preset: str = "small"
    tasks: tuple[str, ...] = TASKS
    mode: str = "sample"
    data: str = ""
    out: str = "runs/ssl"
    steps: int = 3000
    batch_size: int = 64
    lr: float = 1e-4
    min_lr: float = 1e-6
    warmup_steps: int = 100
    weight_decay: float = 0.05
    grad_clip: float = 1.0
    seed: int = 0
    threads: int = 0
    device: str = "auto"
    amp: str = "auto"
    augment: bool = True
    noise: bool = True
    log_every: int = 10
    val_every: int = 500
    ckpt_every: int = 100
    val_samples: int = 512
    val_batch: int = 64
    max_minutes: float | None = None
    resume: bool = True
    figures: bool = True
    prefetch: bool = True
    encoder_overrides: dict = field(default_factory=dict)
    task_overrides: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.tasks = tuple(self.tasks)
        if not self.tasks or any(t not in TASKS for t in self.tasks) or len(set(self.tasks)) != len(self.tasks):
            raise ValueError(f"tasks must be distinct names from {TASKS}, got {self.tasks!r}")
        if self.preset not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        for name in ("steps", "batch_size", "val_batch", "log_every", "ckpt_every"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.warmup_steps < 0 or self.val_every < 0 or self.val_samples < 0:
            raise ValueError("warmup_steps, val_every and val_samples must be >= 0")
        if not (self.lr > 0 and 0 <= self.min_lr <= self.lr):
            raise ValueError(f"need lr > 0 and 0 <= min_lr <= lr, got lr={self.lr}, min_lr={self.min_lr}")
        if self.amp not in ("auto", "on", "off") or self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"amp must be auto|on|off and device auto|cpu|cuda, got {self.amp!r}, {self.device!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tasks"] = list(self.tasks)
        return d


def lr_at(step: int, config: PretrainConfig) -> float:
    """Learning rate of (0-based) ``step``: linear warm-up to ``lr``, then cosine down to ``min_lr`` at ``steps``."""
    if step < config.warmup_steps:
        return config.lr * (step + 1) / config.warmup_steps
    span = max(1, config.steps - config.warmup_steps)
    progress = min(1.0, (step - config.warmup_steps) / span)
    return config.min_lr + 0.5 * (config.lr - config.min_lr) * (1.0 + math.cos(math.pi * progress))


def step_task(step: int, config: PretrainConfig) -> str:
    """The task of ``step`` in ``"sample"`` mode: uniform over ``config.tasks``, from the step's own generator."""
    return config.tasks[int(np.random.default_rng([config.seed, step]).integers(len(config.tasks)))]


def _param_groups(model: torch.nn.Module, weight_decay: float) -> list[dict]:
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        plain = p.ndim < 2 or name.endswith(".pos") or name.endswith("_token") or "mask_token" in name
        (no_decay if plain else decay).append(p)
    return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]


class Pretrainer:
    """Owns the model, optimiser, data and run folder of one pre-training run."""

    def __init__(self, config: PretrainConfig, train_maps: np.ndarray | None = None, val_maps: np.ndarray | None = None):
        """``train_maps``/``val_maps`` (int8 ``(n, S, S)``, ``round(127 v)``) override ``config.data`` (tests)."""
        self.config = config
        if config.threads:
            torch.set_num_threads(int(config.threads))
        want_cuda = config.device == "cuda" or (config.device == "auto" and torch.cuda.is_available())
        self.device = torch.device("cuda" if want_cuda else "cpu")
        self.amp = config.amp == "on" or (config.amp == "auto" and self.device.type == "cuda")
        torch.manual_seed(config.seed)
        encoder = ContextEncoder(PRESETS[config.preset](**config.encoder_overrides))
        self.model = SSLModel(encoder, task_config_for(config.preset, **config.task_overrides)).to(self.device)
        groups = _param_groups(self.model, config.weight_decay)
        try:  # one fused kernel per step instead of a Python loop over tensors (same update)
            self.optimizer = torch.optim.AdamW(groups, lr=config.lr, betas=(0.9, 0.95), fused=True)
        except (RuntimeError, TypeError, ValueError):
            self.optimizer = torch.optim.AdamW(groups, lr=config.lr, betas=(0.9, 0.95))
        if train_maps is None:
            train_maps = D.load_split(config.data, "train", mmap=True)
        if val_maps is None:
            val_maps = D.load_split(config.data, "val") if config.data else train_maps[:0]
        s = encoder.input_size
        for name, arr in (("train", train_maps), ("val", val_maps)):
            if arr.ndim != 3 or (len(arr) and arr.shape[1:] != (s, s)) or arr.dtype != np.int8:
                raise ValueError(f"{name} maps must be int8 (n, {s}, {s}) for preset {config.preset!r}, got {arr.dtype} {arr.shape}")
        if len(train_maps) == 0:
            raise ValueError("no training maps")
        self.train_maps, self.val_maps = train_maps, val_maps
        self.step = 0
        self.elapsed_s = 0.0
        self.val_history: list[dict] = []
        self.trivial: dict[str, float] | None = None
        self.out = Path(config.out)

    # ------------------------------------------------------------ batches

    def _maps(self, maps: np.ndarray) -> np.ndarray:
        return maps.astype(np.float32) / D.SCALE

    def batch(self, step: int) -> tuple[list[str], torch.Tensor, torch.Tensor, dict]:
        """``(tasks, inputs (B,1,S,S), targets (B,1,S,S), masks per task)`` of ``step``, reproducible from the seed."""
        c = self.config
        rng = np.random.default_rng([c.seed, step])
        tasks = [c.tasks[int(rng.integers(len(c.tasks)))]] if c.mode == "sample" else list(c.tasks)
        idx = rng.integers(0, len(self.train_maps), size=c.batch_size)
        clean = self._maps(self.train_maps[idx])
        if c.augment:
            clean = augment.dihedral(clean, rng.integers(0, 8, size=c.batch_size))
        noisy = augment.sensor_noise(clean, augment.NoiseConfig(), rng) if c.noise else clean
        grid = self.model.encoder.grid_size
        masks = {t: make_masks(t, c.batch_size, grid, self.model.config, rng) for t in tasks}
        to = lambda a: torch.from_numpy(np.ascontiguousarray(a))[:, None].to(self.device)  # noqa: E731
        return tasks, to(noisy), to(clean), masks

    # ------------------------------------------------------------ training

    def _autocast(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.amp)

    def batches(self, prefetch: bool = True):
        """Yield ``batch(step)`` for ``step = self.step, self.step + 1, ...``; with ``prefetch`` the next one is
        assembled in a background thread while the caller trains on the current one."""
        if not prefetch:
            while True:
                yield self.batch(self.step)
        with ThreadPoolExecutor(1, thread_name_prefix="ssl-batch") as pool:
            step = self.step
            future = pool.submit(self.batch, step)
            while True:
                current = future.result()
                future = pool.submit(self.batch, step + 1)
                yield current
                step += 1

    def run_steps(self, n: int) -> None:
        """``n`` training steps through the prefetching loop (no logging; benchmarks)."""
        source = self.batches(self.config.prefetch)
        for _ in range(n):
            self.train_step(next(source))
        source.close()

    def train_step(self, batch: tuple | None = None) -> dict:
        """One optimiser step (on ``batch``, else ``self.batch(self.step)``); returns its losses and learning rate."""
        c = self.config
        lr = lr_at(self.step, c)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        tasks, inputs, targets, masks = self.batch(self.step) if batch is None else batch
        self.model.train()
        with self._autocast():
            losses = {t: self.model.task_loss(t, inputs, masks[t], targets)[0] for t in tasks}
            total = sum(losses.values())
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        params = [p for p in self.model.parameters() if p.grad is not None]
        grad_norm = torch.nn.utils.clip_grad_norm_(params, c.grad_clip if c.grad_clip > 0 else float("inf"))
        self.optimizer.step()
        self.step += 1
        return {"task": tasks[0] if len(tasks) == 1 else "joint", "loss": float(total.detach()),
                **{f"loss_{t}": float(v.detach()) for t, v in losses.items()}, "lr": lr, "grad_norm": float(grad_norm)}

    @torch.no_grad()
    def validate(self, tasks: tuple[str, ...] = TASKS) -> dict[str, float]:
        """Per-task MSE over the masked patches of the held-out maps (fixed masks; no augmentation or noise).

        Also sets :attr:`trivial`: the same MSE for predicting "all unknown" (0) everywhere, on the same masks."""
        c = self.config
        maps = self.val_maps if len(self.val_maps) else self.train_maps
        if c.val_samples:
            maps = maps[: c.val_samples]
        self.model.eval()
        grid = self.model.encoder.grid_size
        result, trivial = {}, {}
        for ti, task in enumerate(tasks):
            rng = np.random.default_rng([c.seed, 10_000_019, ti])
            sq_sum, zero_sum, count = 0.0, 0.0, 0
            for lo in range(0, len(maps), c.val_batch):
                x = torch.from_numpy(self._maps(maps[lo: lo + c.val_batch]))[:, None].to(self.device)
                m = make_masks(task, x.shape[0], grid, self.model.config, rng)
                with self._autocast():
                    loss, _ = self.model.task_loss(task, x, m)
                n = int(m.predict.sum())
                sq_sum += float(loss) * n
                predict = torch.as_tensor(m.predict, device=x.device)
                zero_sum += float(self.model.encoder.patchify(x)[predict].square().mean(dim=-1).sum())
                count += n
            result[task] = sq_sum / max(count, 1)
            trivial[task] = zero_sum / max(count, 1)
        self.trivial = trivial
        return result

    def metrics_record(self, metrics: dict[str, float]) -> dict:
        """``metrics.json``: per-task validation MSE, the "all unknown" reference and their ratio."""
        trivial = self.trivial or {}
        return {**{t: metrics[t] for t in TASKS if t in metrics},
                "trivial": {t: trivial[t] for t in TASKS if t in trivial},
                "ratio": {t: metrics[t] / trivial[t] for t in TASKS if t in metrics and trivial.get(t)},
                "step": self.step}

    # ------------------------------------------------------------ checkpoints

    def state(self) -> dict:
        return {
            "format": CHECKPOINT_FORMAT,
            "version": 1,
            "encoder": encoder_payload(self.model.encoder),
            "task_config": self.model.config.to_dict(),
            "heads": {k: v.detach().cpu() for k, v in self.model.head_state().items()},
            "optimizer": self.optimizer.state_dict(),
            "step": self.step,
            "elapsed_s": self.elapsed_s,
            "config": self.config.to_dict(),
            "val_history": self.val_history,
        }

    def save(self, path: str | Path) -> None:
        """Atomic checkpoint (temporary file, then ``os.replace``)."""
        atomic_torch_save(self.state(), path)

    def load(self, path: str | Path) -> None:
        """Restore weights, optimiser, step and history from ``path``; ValueError on a mismatched run or file."""
        data = read_checkpoint(path, self.device)
        if data.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path}: not a pre-training checkpoint (format {data.get('format')!r})")
        saved = data.get("config", {})
        mine = self.config.to_dict()
        diff = [k for k in SCHEDULE_FIELDS if saved.get(k) != mine.get(k)]
        if diff:
            raise ValueError(f"{path}: cannot resume with different settings: " +
                             ", ".join(f"{k} {saved.get(k)!r} -> {mine.get(k)!r}" for k in diff))
        encoder = encoder_from_payload(data.get("encoder"), str(path))
        if encoder.config != self.model.encoder.config:
            raise ValueError(f"{path}: encoder config {encoder.config} differs from this run's {self.model.encoder.config}")
        self.model.encoder.load_state_dict(encoder.state_dict())
        heads = data.get("heads", {})
        try:
            missing, unexpected = self.model.load_state_dict(heads, strict=False)
        except RuntimeError as err:
            raise ValueError(f"{path}: task heads do not fit this model ({err})") from err
        missing = [k for k in missing if not k.startswith("encoder.")]
        if missing or unexpected:
            raise ValueError(f"{path}: task heads do not fit this model (missing {missing[:5]}, unexpected {unexpected[:5]})")
        self.optimizer.load_state_dict(data["optimizer"])
        self.step = int(data["step"])
        self.elapsed_s = float(data.get("elapsed_s", 0.0))
        self.val_history = list(data.get("val_history", []))

    # ------------------------------------------------------------ run

    def _csv(self, name: str, columns: list[str], keep_until: int) -> tuple[object, csv.DictWriter]:
        """Open ``out/name`` for appending, first dropping rows past ``keep_until`` (steps a crash lost)."""
        path = self.out / name
        rows = []
        if path.exists():
            with open(path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= keep_until]
        f = open(path, "w", newline="")
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
        return f, writer

    def run(self) -> dict[str, float]:
        """Train to ``config.steps`` (or ``max_minutes``), checkpointing and logging; returns the final validation."""
        self.out.mkdir(parents=True, exist_ok=True)
        with RunLock(self.out):  # one process per folder: two would interleave checkpoints and logs
            return self._run_locked()

    def _run_locked(self) -> dict[str, float]:
        from torch.utils.tensorboard import SummaryWriter  # noqa: PLC0415
        from tqdm import tqdm  # noqa: PLC0415

        c = self.config
        last = self.out / "last.pt"
        if c.resume and last.exists():
            self.load(last)
            print(f"resumed from {last} at step {self.step}/{c.steps}")
        atomic_write_text(self.out / "config.json", json.dumps(c.to_dict(), indent=2))
        train_f, train_csv = self._csv("train.csv", TRAIN_COLUMNS, self.step)
        val_f, val_csv = self._csv("val.csv", ["step", *TASKS, *(f"trivial_{t}" for t in TASKS)], self.step)
        tb = SummaryWriter(str(self.out / "tb"), purge_step=self.step)
        enc = self.model.encoder
        trainable, fixed = enc.count_parameters()
        print(f"encoder {c.preset}: {enc.num_tokens} tokens x {enc.out_dim}, {trainable:,} trainable parameters"
              f" (+{fixed:,} fixed); tasks {','.join(c.tasks)} mode {c.mode}; {len(self.train_maps)} train /"
              f" {len(self.val_maps)} val maps; device {self.device}{' (bf16 autocast)' if self.amp else ''}")
        started = time.perf_counter()
        bar = tqdm(total=c.steps, initial=self.step, desc="pretrain", unit="step", mininterval=5.0)
        window_t, window_n = time.perf_counter(), 0
        stopped_early = False
        source = self.batches(c.prefetch)
        try:
            while self.step < c.steps:
                if c.max_minutes is not None and time.perf_counter() - started > 60 * c.max_minutes:
                    stopped_early = True
                    break
                t0 = time.perf_counter()
                info = self.train_step(next(source))
                self.elapsed_s += time.perf_counter() - t0
                window_n += 1
                rate = c.batch_size * window_n / max(time.perf_counter() - window_t, 1e-9)
                train_csv.writerow({"step": self.step, **info, "samples_per_s": round(rate, 2), "elapsed_s": round(self.elapsed_s, 2)})
                if self.step % c.log_every == 0:
                    for k, v in info.items():
                        if k.startswith("loss"):
                            tb.add_scalar(f"train/{k}", v, self.step)
                    tb.add_scalar("train/lr", info["lr"], self.step)
                    tb.add_scalar("train/samples_per_s", rate, self.step)
                    bar.set_postfix(task=info["task"], loss=f"{info['loss']:.4f}", sps=f"{rate:.1f}", refresh=False)
                    train_f.flush()
                    window_t, window_n = time.perf_counter(), 0
                bar.update(1)
                if c.val_every and self.step % c.val_every == 0 and self.step < c.steps:
                    self._record_val(val_csv, val_f, tb)
                if self.step % c.ckpt_every == 0:
                    self.save(last)
        finally:
            source.close()
            bar.close()
            train_f.flush()
        self.save(last)
        metrics = self._record_val(val_csv, val_f, tb)
        train_f.close()
        val_f.close()
        tb.close()
        save_encoder(self.model.encoder, self.out / "encoder.pt")
        atomic_write_text(self.out / "metrics.json", json.dumps(self.metrics_record(metrics), indent=2))
        summary = {"step": self.step, "steps": c.steps, "finished": self.step >= c.steps and not stopped_early,
                   "train_seconds": round(self.elapsed_s, 1), "tasks": list(c.tasks), "mode": c.mode,
                   "preset": c.preset, "encoder_parameters": trainable, "val_samples": int(min(len(self.val_maps), c.val_samples or len(self.val_maps))),
                   "validation_mse": metrics, "trivial_mse": self.trivial}
        atomic_write_text(self.out / "summary.json", json.dumps(summary, indent=2))
        if c.figures:
            from macronav.ssl import figures  # noqa: PLC0415

            figures.write_all(self, self.out / "figures")
        print("validation MSE over masked patches: " + "  ".join(
            f"{t.upper()} {metrics[t]:.4f} (trivial {self.trivial[t]:.4f})" for t in ("fov", "spm", "mae")))
        return metrics

    def _record_val(self, val_csv: csv.DictWriter, val_f, tb) -> dict[str, float]:
        metrics = self.validate()
        val_csv.writerow({"step": self.step, **{t: round(v, 6) for t, v in metrics.items()},
                          **{f"trivial_{t}": round(v, 6) for t, v in (self.trivial or {}).items()}})
        val_f.flush()
        for t, v in metrics.items():
            tb.add_scalar(f"val/{t}", v, self.step)
            if self.trivial and self.trivial.get(t):
                tb.add_scalar(f"val/ratio_{t}", v / self.trivial[t], self.step)
        self.val_history.append({"step": self.step, **metrics})
        atomic_write_text(self.out / "metrics.json", json.dumps(self.metrics_record(metrics), indent=2))
        return metrics


def evaluate_run(run_dir: str | Path, data: str | None = None, figures: bool = True,
                 figures_dir: str | Path | None = None) -> dict[str, float]:
    """Validate ``run_dir/last.pt`` on its held-out maps again (or those of ``data``); rewrites metrics.json and the
    figures (in ``figures_dir``, default ``run_dir/figures``). Safe while the run trains (``last.pt`` is atomic)."""
    run_dir = Path(run_dir)
    saved = read_checkpoint(run_dir / "last.pt")
    if saved.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{run_dir / 'last.pt'}: not a pre-training checkpoint")
    cfg = dict(saved["config"])
    cfg.update(out=str(run_dir), data=data or cfg["data"], figures=figures, resume=True)
    trainer = Pretrainer(PretrainConfig(**cfg))
    trainer.load(run_dir / "last.pt")
    metrics = trainer.validate()
    atomic_write_text(run_dir / "metrics.json", json.dumps(trainer.metrics_record(metrics), indent=2))
    if figures:
        from macronav.ssl import figures as F  # noqa: PLC0415

        F.write_all(trainer, Path(figures_dir) if figures_dir else run_dir / "figures", run_dir=run_dir)
    return metrics


def table(run_dirs: list[str | Path]) -> str:
    """Markdown table in the form of the paper's Table III: trained tasks, then validation MSE FOV / SPM / MAE."""
    lines = ["| run | FOV | SPM | MAE | steps | val FOV MSE | val SPM MSE | val MAE MSE |", "|---|:-:|:-:|:-:|---:|---:|---:|---:|"]
    for d in run_dirs:
        d = Path(d)
        metrics = json.loads((d / "metrics.json").read_text())
        summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {}
        tasks = summary.get("tasks", [])
        marks = ["x" if t in tasks else "" for t in ("fov", "spm", "mae")]
        steps = f"{summary.get('step', '?')}/{summary.get('steps', '?')}"
        lines.append(f"| {d.name} | " + " | ".join(marks) + f" | {steps} | " +
                     " | ".join(f"{metrics[t]:.4f}" for t in ("fov", "spm", "mae")) + " |")
    return "\n".join(lines)
