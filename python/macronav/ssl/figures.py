"""Figures of a pre-training run (matplotlib, Agg): reconstructions per task, last-block attention, curves."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from macronav.ssl.tasks import TASKS, make_masks  # noqa: E402

GREY = dict(cmap="gray", vmin=-1.0, vmax=1.0)


def _grey(img: np.ndarray) -> np.ndarray:
    """[-1, 1] map -> RGB in [0, 1] (occupied black, unknown grey, free white)."""
    return np.repeat(((img + 1.0) / 2.0)[..., None], 3, axis=-1)


def _patch_image(mask: np.ndarray, grid: int, patch: int) -> np.ndarray:
    """Per-patch bool ``(N,)`` -> pixel bool ``(S, S)``."""
    return np.kron(mask.reshape(grid, grid), np.ones((patch, patch), dtype=bool)).astype(bool)


@torch.no_grad()
def reconstructions(trainer, maps: np.ndarray, path: Path, seed: int = 0) -> None:
    """For each task and map: input (what the encoder is given), masked set, prediction pasted in, target."""
    model = trainer.model
    enc = model.encoder
    g, p = enc.grid_size, enc.patch_size
    x = torch.from_numpy(maps.astype(np.float32))[:, None].to(trainer.device)
    rows = [(t, i) for t in TASKS for i in range(len(maps))]
    fig, axes = plt.subplots(len(rows), 4, figsize=(8, 2.1 * len(rows)), squeeze=False)
    model.eval()
    for ti, task in enumerate(TASKS):
        m = make_masks(task, len(maps), g, model.config, np.random.default_rng([seed, ti]))
        pred = enc.unpatchify(model.predict(task, x, m).float()).cpu().numpy()[:, 0]
        for i in range(len(maps)):
            r = ti * len(maps) + i
            target = maps[i]
            shown = _patch_image(m.visible[i], g, p)
            masked = _patch_image(m.predict[i], g, p)
            hidden_rgb = np.array([0.93, 0.80, 0.80])  # pixels the encoder never sees
            inp = np.where(shown[..., None], _grey(target), hidden_rgb)
            marked = _grey(target) * 0.5 + np.where(masked[..., None], [0.5, 0.1, 0.1], np.where(shown[..., None], 0.25, [0.05, 0.1, 0.35]))
            pasted = np.where(masked[..., None], _grey(np.clip(pred[i], -1, 1)), inp)
            err = float(np.mean((pred[i][masked] - target[masked]) ** 2)) if masked.any() else float("nan")
            panels = [(inp, "input (visible)"), (marked, "masked (red) / dropped (blue)"),
                      (pasted, f"prediction, mse {err:.3f}"), (_grey(target), "target")]
            for c, (img, title) in enumerate(panels):
                ax = axes[r, c]
                ax.imshow(np.clip(img, 0, 1), interpolation="nearest")
                ax.set_xticks([]), ax.set_yticks([])
                ax.set_title(f"{task.upper()}: {title}" if c == 0 else title, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


@torch.no_grad()
def attention(trainer, maps: np.ndarray, path: Path) -> None:
    """Last-block attention on full maps: mean attention each patch receives, and each head's map for the centre query."""
    enc = trainer.model.encoder
    g, s = enc.grid_size, enc.input_size
    x = torch.from_numpy(maps.astype(np.float32))[:, None].to(trainer.device)
    enc.eval()
    att = enc.last_attention(x).float().cpu().numpy()  # (B, H, N, N)
    heads = att.shape[1]
    centre = (g // 2) * g + g // 2
    fig, axes = plt.subplots(len(maps), heads + 2, figsize=(2.0 * (heads + 2), 2.1 * len(maps)), squeeze=False)
    for i in range(len(maps)):
        received = att[i].mean(axis=(0, 1)).reshape(g, g)
        panels = [(maps[i], "context map", None), (received, "mean attention received", received)]
        panels += [(att[i, h, centre].reshape(g, g), f"head {h}: from centre", None) for h in range(heads)]
        for c, (img, title, _) in enumerate(panels):
            ax = axes[i, c]
            if c == 0:
                ax.imshow(img, **GREY)
            else:
                ax.imshow(maps[i], **GREY, extent=(0, s, s, 0))
                ax.imshow(img, cmap="inferno", alpha=0.65, extent=(0, s, s, 0), interpolation="nearest")
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(title, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def curves(run_dir: Path, path: Path, smooth: int = 50) -> None:
    """Training loss per task (running mean over ``smooth`` of its steps), validation MSE per task, learning rate."""
    train_rows = list(csv.DictReader(open(run_dir / "train.csv")))
    val_rows = list(csv.DictReader(open(run_dir / "val.csv"))) if (run_dir / "val.csv").exists() else []
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    for task in TASKS:
        pts = [(int(r["step"]), float(r[f"loss_{task}"])) for r in train_rows if r.get(f"loss_{task}")]
        if pts:
            steps, losses = np.array(pts).T
            k = max(1, min(smooth, len(losses)))
            axes[0].plot(steps[k - 1:], np.convolve(losses, np.ones(k) / k, mode="valid"), label=task.upper())
        if val_rows:
            line, = axes[1].plot([int(r["step"]) for r in val_rows], [float(r[task]) for r in val_rows], "o-", label=task.upper())
            if val_rows[0].get(f"trivial_{task}"):  # the "all unknown" reference on the same masks, dashed
                axes[1].plot([int(r["step"]) for r in val_rows], [float(r[f"trivial_{task}"]) for r in val_rows], "--",
                             color=line.get_color(), label=f"{task.upper()} all-unknown")
    axes[0].set(title="training loss (masked-patch MSE)", xlabel="step", yscale="log")
    axes[1].set(title="validation MSE (held-out maps; dashed: all unknown)", xlabel="step", yscale="log")
    axes[2].plot([int(r["step"]) for r in train_rows], [float(r["lr"]) for r in train_rows])
    axes[2].set(title="learning rate", xlabel="step")
    for ax in axes[:2]:
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_all(trainer, folder: Path, n_maps: int = 3, run_dir: Path | None = None) -> None:
    """Reconstructions, attention and curves (from ``run_dir``'s logs, default ``trainer.out``) into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    pool = trainer.val_maps if len(trainer.val_maps) else trainer.train_maps
    # The maps with the most known pixels make the most readable panels.
    known = (pool[: min(len(pool), 512)] != 0).reshape(min(len(pool), 512), -1).mean(axis=1)
    pick = np.argsort(-known)[: n_maps * 4: 4]
    maps = pool[pick].astype(np.float32) / 127.0  # int8 shards store round(127 v)
    reconstructions(trainer, maps, folder / "reconstructions.png")
    attention(trainer, maps[:2], folder / "attention.png")
    curves(Path(run_dir) if run_dir is not None else trainer.out, folder / "curves.png")
