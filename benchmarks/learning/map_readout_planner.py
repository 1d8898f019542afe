"""What an encoder's tokens know about the true cost-to-go is worth to a planner, outside RL: the `optimistic` planner
with each candidate's belief cost corrected by a readout of the map: linear on an encoder's tokens, or a CNN.

`optimistic` ranks a candidate node by ``d + h``: the straight line to it and its belief cost-to-go (unknown as
free). `oracle` ranks it by ``d + h_true``, and the gap between the two (about 7 SPL points at hard) is all that
knowing the map can buy in this action space. Here a node's cost becomes ``r · (d + h)``, where ``r`` is an estimate
of the ratio ``(d + h_true) / (d + h)``; everything else (field, tie-break, loop penalty) is `optimistic`'s.
Planners, by where ``r`` comes from:

- ``ratio-known``: the true ratio (the ground truth): `oracle`'s ranking, the ceiling, and a check of this script;
- ``ratio-ssl`` / ``ratio-scratch`` / ``ratio-pixels``: a ridge regression of ``log r`` on the frozen SSL tokens /
  the tokens of a random-init encoder of the same preset / the raw pixels, sampled at the node and at 4, 12 and
  24 m from it toward the goal (the dead-end probe's points, `macronav probe`), plus the no-map inputs below;
- ``ratio-nomap``: the same regression on the goal token and the node's position and direction to the goal only,
  the control: what the map adds is the difference to it;
- ``ratio-cnn``: a CNN trained, supervised, to predict ``log r`` from two crops of the context in the node's goal
  frame (51.2 m and 102.4 m wide, the node a quarter along, facing the goal) and the no-map inputs: the strongest
  readout of the map itself here, limited by neither a frozen encoder nor a linear head;
- ``ratio-cnn-nomap``: the same network and training with the crops blanked, its control;
- ``dead-end-known``: the probe's binary label (true cost through the node > 1.25 x the belief's), known exactly,
  as ``r = 1 + m`` for dead ends and 1 otherwise (``m``: the dead ends' mean excess): what perfect knowledge of
  that label alone is worth.

Regressions are fitted on the probe data's 70 % training maps (held-out maps, never test maps; `macronav probe`'s
split), with the ridge weight (the CNN's epoch) chosen on a fifth of those maps, and scored (R²) on the other 30 %.
They are fitted once and then used on every list of ``--episodes``. Each planner writes an evaluation folder
(``episodes.csv``, ``summary.*``) under ``--out``, so that ``python -m macronav.evaluation.report
runs/optimistic-full-LIST OUT/PLANNER-LIST --paired`` pairs it with the planner on the same episodes.

    python benchmarks/learning/map_readout_planner.py --data runs/probe/probe-data.npz \\
        --encoder checkpoints/encoder-small.pt --episodes benchmarks/episodes/dungeon_test.json \\
        benchmarks/episodes/procedural_test.json --spread 90 --out runs/map-readout
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

READOUTS = {"ratio-ssl": "ssl", "ratio-scratch": "vit-scratch", "ratio-pixels": "none", "ratio-nomap": None}
CNN_READOUTS = {"ratio-cnn": True, "ratio-cnn-nomap": False}  # kind -> whether the CNN sees the map
PLANNERS = ("ratio-known", *READOUTS, *CNN_READOUTS, "dead-end-known")
RATIO_RANGE = (0.5, 10.0)  # log r is fitted on ratios clipped to this range (a node at the goal has ratio 0 / 0)
RIDGE = (1e0, 1e1, 1e2, 1e3, 1e4, 1e5)


def excess_ratio(data: dict, train: np.ndarray) -> float:
    """Mean ``true / belief − 1`` over the dead ends of the training nodes."""
    ratio = data["node_ratio"][train & data["node_dead_end"]]
    return float(np.mean(ratio - 1.0))


def log_ratio(ratio: np.ndarray) -> np.ndarray:
    return np.log(np.clip(np.nan_to_num(ratio, nan=1.0), *RATIO_RANGE))


def position(data: dict, size: int) -> np.ndarray:
    """Per node: its context-pixel position (scaled to [-1, 1]) and its unit direction to the goal."""
    return np.concatenate([data["node_pix"] / (size / 2) - 1.0, data["node_dir"]], axis=1)


def fit_ridge(x: np.ndarray, y: np.ndarray, weight: float) -> tuple[np.ndarray, ...]:
    mean, std = x.mean(0), x.std(0) + 1e-6
    z = (x - mean) / std
    w = np.linalg.solve(z.T @ z + weight * np.eye(z.shape[1]), z.T @ (y - y.mean()))
    return mean, std, w, y.mean()


def predict(model: tuple[np.ndarray, ...], x: np.ndarray) -> np.ndarray:
    mean, std, w, bias = model
    return ((x - mean) / std) @ w + bias


def r_squared(y: np.ndarray, pred: np.ndarray) -> float:
    return float(1.0 - np.sum((y - pred) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-12))


def centred_within(v: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """``v`` (rows, or rows x columns) less the mean of its group, row by row."""
    _, inverse, counts = np.unique(groups, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts),) + v.shape[1:])
    np.add.at(sums, inverse, v)
    return v - (sums / counts.reshape((-1,) + (1,) * (v.ndim - 1)))[inverse]


def within_share(y: np.ndarray, groups: np.ndarray) -> float | None:
    """The share of ``y``'s variance that lies within groups (None when ``y`` does not vary)."""
    total = float(np.sum((y - y.mean()) ** 2))
    return float(np.sum(centred_within(y, groups) ** 2)) / total if total > 1e-12 else None


def r_squared_within(y: np.ndarray, pred: np.ndarray, groups: np.ndarray) -> float | None:
    """R² within groups: each group's mean removed from ``y`` and from ``pred`` first. With a snapshot (one decision's
    candidates) as the group, it scores how well ``pred`` ranks one decision's candidates against each other, which
    is all a planner's choice depends on; what varies only between decisions counts for nothing. None when no group
    has two different values of ``y``."""
    y_c, pred_c = centred_within(y, groups), centred_within(pred, groups)
    total = float(np.sum(y_c ** 2))
    if total <= 1e-12:
        return None
    return float(1.0 - np.sum((y_c - pred_c) ** 2) / total)


def probe_split(data: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per node: ``(test, inner)``, the probe's test maps (`macronav probe`'s split) and a fifth of its training
    maps, on which a readout's ridge weight or stopping point is chosen; it is fitted on the rest."""
    from macronav.ssl.probe import split_groups  # noqa: PLC0415

    groups = data["group"][data["node_sample"]]
    test = split_groups(data["group"], seed=0)[data["node_sample"]]
    return test, np.isin(groups, np.unique(groups[~test])[::5]) & ~test


def fit_ridge_readout(x: np.ndarray, y: np.ndarray, test: np.ndarray, inner: np.ndarray,
                      fit: np.ndarray | None = None, weights: tuple[float, ...] = RIDGE):
    """A ridge readout of ``y`` from ``x`` (rows: nodes): the weight that scores best (R²) on the ``inner`` rows
    when fitted on the ``fit`` rows (default: every row in neither ``test`` nor ``inner``), then refitted on
    ``fit | inner``. Returns ``(weight, model, R² on the test rows)``."""
    fit = ~test & ~inner if fit is None else fit & ~test & ~inner
    scores = {w: r_squared(y[inner], predict(fit_ridge(x[fit], y[fit], w), x[inner])) for w in weights}
    weight = max(scores, key=scores.get)
    model = fit_ridge(x[fit | inner], y[fit | inner], weight)
    return weight, model, r_squared(y[test], predict(model, x[test]))


class FittedReadout:
    """What both readouts share: ``r`` of candidate nodes at decision time from the fitted ``log r``
    (:meth:`log_ratios`, implemented by each)."""

    size: int
    px_per_m: float

    def log_ratios(self, rows: dict, contexts: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @torch.no_grad()
    def ratios(self, context: np.ndarray, goal: np.ndarray, pix: np.ndarray, unit: np.ndarray) -> np.ndarray:
        """Estimated ``r`` of nodes at context pixels ``pix`` (col, row), with unit vectors ``unit`` to the goal,
        for one context image ``(S, S)`` in [-1, 1] and its goal token."""
        from macronav.ssl import data as D  # noqa: PLC0415

        if context.shape[-1] != self.size:
            raise ValueError(f"the probe data has {self.size} px contexts, the environment {context.shape[-1]} px")
        rows = {"node_sample": np.zeros(len(pix), np.int64), "node_pix": pix.astype(np.float32),
                "node_dir": unit.astype(np.float32), "px_per_m": np.array(self.px_per_m),
                "node_goal": np.repeat(goal[None].astype(np.float32), len(pix), axis=0)}
        return np.exp(np.clip(self.log_ratios(rows, D.quantize(context)[None]), *np.log(RATIO_RANGE)))


class Readout(FittedReadout):
    """``log r`` from an encoder's tokens (``spec``: ``ssl:PATH``, ``vit-scratch``, ``none`` = raw pixels) or, with
    ``spec=None``, from the no-map inputs alone; fitted on the probe data's training maps."""

    def __init__(self, spec: str | None, data: dict, seed: int = 0, fit: bool = True, within: bool = False) -> None:
        """``fit=False``: load the encoder only (for :meth:`features`), fit nothing. ``within``: fit on
        snapshot-centred features and ``log r`` (trained to rank one decision's candidates; the ratios it gives
        then carry an arbitrary per-decision factor, which no ranking depends on); ``r2`` is then within
        snapshots."""
        from macronav.ssl import probe as P  # noqa: PLC0415

        self.P = P
        self.spec = spec
        self.size = data["context"].shape[-1]
        self.px_per_m = float(data["px_per_m"])
        self.encoder = None if spec is None else P.load_probe_encoder(spec, seed=seed)
        self.patch = 8 if self.encoder is None else self.encoder.patch_size
        self.within = within
        if fit:
            x, y = self.features(data, data["context"]), log_ratio(data["node_ratio"])
            if within:
                x, y = centred_within(x, data["node_sample"]), centred_within(y, data["node_sample"])
            self.weight, self.model, self.r2 = fit_ridge_readout(x, y, *probe_split(data))

    def features(self, data: dict, contexts: np.ndarray) -> np.ndarray:
        """The probe's node features (map samples and goal token; the goal token alone without a map), then
        :func:`position`."""
        if self.spec is None:
            probe = data["node_goal"]
        else:
            probe = self.P.node_features(self.P.feature_map(self.encoder, contexts, self.patch), data, self.patch).numpy()
        return np.concatenate([probe, position(data, self.size)], axis=1).astype(np.float64)

    def log_ratios(self, rows: dict, contexts: np.ndarray) -> np.ndarray:
        x = self.features(rows, contexts)
        return predict(self.model, centred_within(x, rows["node_sample"]) if self.within else x)


CROP_PX = 64  # side of each crop of the CNN readout
CROP_SCALES = (1.0, 2.0)  # context px per crop px: 51.2 m and 102.4 m at the 128 px / 102.4 m context
CROP_BEHIND = 0.25  # the node sits this far along the crop's width, facing the goal


def goal_frame_crops(contexts: np.ndarray, sample: np.ndarray, pix: np.ndarray, unit: np.ndarray,
                     batch: int = 4096) -> torch.Tensor:
    """``(n, 2 * len(CROP_SCALES), CROP_PX, CROP_PX)`` float32: per node, square crops of its context in the node's
    goal frame, one per scale: the node at ``CROP_BEHIND`` of the width and mid-height, the goal direction along
    +col. Channels per scale: the value (free +1, unknown 0, occupied -1) and its magnitude (known or not); outside
    the context is unknown. ``contexts`` int8 ``(m, S, S)`` (:func:`macronav.ssl.data.quantize`), ``sample`` the
    context of each node, ``pix`` its (col, row) in context px, ``unit`` its unit vector to the goal."""
    from macronav.ssl import data as D  # noqa: PLC0415

    size = contexts.shape[-1]
    centres = np.arange(CROP_PX) + 0.5
    along = (centres - CROP_PX * CROP_BEHIND)[None, None, :, None]  # crop column j, ahead of the node
    across = (centres - CROP_PX * 0.5)[None, :, None, None]  # crop row i, beside it
    out = []
    for lo in range(0, len(sample), batch):
        u = unit[lo: lo + batch].astype(np.float64)[:, None, None, :]
        perp = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        ctx = torch.from_numpy(contexts[sample[lo: lo + batch]].astype(np.float32) / D.SCALE)[:, None]
        channels = []
        for scale in CROP_SCALES:
            # context px of crop pixel (row i, col j): pix + scale * (along_j * u + across_i * perp)
            pts = pix[lo: lo + batch, None, None, :] + scale * (along * u + across * perp)
            grid = torch.from_numpy(pts / size * 2.0 - 1.0).float()  # (b, C, C, 2) as (x=col, y=row)
            value = F.grid_sample(ctx, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
            channels += [value, value.abs()]
        out.append(torch.cat(channels, dim=1))
    return torch.cat(out) if out else torch.zeros(0, 2 * len(CROP_SCALES), CROP_PX, CROP_PX)


def goal_frame_scalars(data: dict, size: int) -> np.ndarray:
    """``(n, 4)`` float32: the no-map inputs of the CNN readout, all in the node's goal frame so that nothing ties a
    node to its snapshot (a network memorises the snapshots of the few training maps from their goal token or
    absolute positions, and then fails on new maps): the robot's distance to the goal (clipped, as in the goal
    token), whether the goal is inside the window, and the robot's offset from the node along and across the
    node's direction to the goal, in half-windows."""
    unit = data["node_dir"].astype(np.float64)
    offset = (size / 2 - data["node_pix"]) / (size / 2)
    along = (offset * unit).sum(1)
    across = offset[:, 1] * unit[:, 0] - offset[:, 0] * unit[:, 1]
    return np.stack([data["node_goal"][:, 4], data["node_goal"][:, 5], along, across], axis=1).astype(np.float32)


class RatioNet(nn.Module):
    """``log r`` of a node from its goal-frame crops (:func:`goal_frame_crops`) and scalars
    (:func:`goal_frame_scalars`)."""

    def __init__(self, scalars: int = 4, channels: int = 2 * len(CROP_SCALES), dropout: float = 0.5) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(channels, 32, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(64, 128, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(128 * (CROP_PX // 16) ** 2 + scalars, 256), nn.ReLU(),
                                  nn.Linear(256, 1))

    def forward(self, crops: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """crops (n, 4, C, C), scalars (n, 4) -> (n,)."""
        return self.head(torch.cat([self.conv(crops), scalars], dim=1))[:, 0]


def mirrored(crops: torch.Tensor, scalars: torch.Tensor, flip: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The nodes where ``flip`` holds, mirrored across their goal axis (the crops' rows reversed, the across offset
    negated): an equally valid node, the augmentation of the CNN readout."""
    crops = torch.where(flip[:, None, None, None], crops.flip(2), crops)
    scalars = scalars.clone()
    scalars[flip, 3] = -scalars[flip, 3]
    return crops, scalars


class CnnReadout(FittedReadout):
    """``log r`` from a CNN trained, supervised, on the probe data's training maps: the strongest readout of the map
    itself here, not limited by an encoder or a linear head. ``use_map=False`` zeroes the crops (the control: the
    same network on the no-map inputs). Trained with mirror augmentation, dropout and weight decay, and stopped
    early: the network is scored on a fifth of the training maps four times per epoch and the best state kept
    (it overfits the ~360 fitting maps within one or two epochs); R² on the test maps."""

    def __init__(self, data: dict, use_map: bool = True, epochs: int = 3, batch_size: int = 256, lr: float = 1e-4,
                 seed: int = 0, log=print, fit: np.ndarray | None = None, crops: torch.Tensor | None = None) -> None:
        """``fit``: the nodes to train on (default: every training map outside the inner fifth); ``crops``: this
        readout's :meth:`crops` of ``data``, when the caller has them already."""
        torch.manual_seed(seed)
        self.use_map = use_map
        self.size = data["context"].shape[-1]
        self.px_per_m = float(data["px_per_m"])
        crops = self.crops(data, data["context"]) if crops is None else crops
        scalars = torch.from_numpy(goal_frame_scalars(data, self.size))
        y = torch.from_numpy(log_ratio(data["node_ratio"])).float()
        test, inner = probe_split(data)
        fit = np.flatnonzero(~test & ~inner & (True if fit is None else fit))
        self.net = RatioNet()
        opt = torch.optim.AdamW(self.net.parameters(), lr=lr, weight_decay=1e-2)
        rng = np.random.default_rng(seed)
        steps = max(1, -(-len(fit) // batch_size))
        checks = {int(round(steps * q / 4)) for q in (1, 2, 3, 4)}
        best, best_state, self.epoch = -np.inf, None, 0.0
        for epoch in range(epochs):
            order = torch.from_numpy(rng.permutation(fit))
            for step in range(steps):
                self.net.train()
                idx = order[step * batch_size: (step + 1) * batch_size]
                c, s = mirrored(crops[idx], scalars[idx], torch.from_numpy(rng.random(len(idx)) < 0.5))
                loss = F.mse_loss(self.net(c, s), y[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                if step + 1 in checks:
                    score = r_squared(y[inner].numpy(), self._predict(crops[inner], scalars[inner]))
                    at = epoch + (step + 1) / steps
                    log(f"  cnn{'' if use_map else '-nomap'} epoch {at:.2f}: R² on the inner validation maps {score:.3f}")
                    if score > best:
                        best, self.epoch = score, at
                        best_state = {k: v.clone() for k, v in self.net.state_dict().items()}
        self.net.load_state_dict(best_state)
        pred = self._predict(crops[test], scalars[test])
        self.r2 = r_squared(y[test].numpy(), pred)
        self.r2_within = r_squared_within(y[test].numpy(), pred, data["node_sample"][test])

    def crops(self, data: dict, contexts: np.ndarray) -> torch.Tensor:
        crops = goal_frame_crops(contexts, data["node_sample"], data["node_pix"], data["node_dir"])
        return crops if self.use_map else torch.zeros_like(crops)

    @torch.no_grad()
    def _predict(self, crops: torch.Tensor, scalars: torch.Tensor) -> np.ndarray:
        self.net.eval()
        return torch.cat([self.net(crops[lo: lo + 1024], scalars[lo: lo + 1024])
                          for lo in range(0, len(crops), 1024)]).numpy()

    def log_ratios(self, rows: dict, contexts: np.ndarray) -> np.ndarray:
        return self._predict(self.crops(rows, contexts), torch.from_numpy(goal_frame_scalars(rows, self.size)))


def make_planner(kind: str, readout: FittedReadout | None = None, excess: float = 0.0):
    """The `optimistic` planner with ``kind``'s ratio on each candidate's belief cost (``readout`` for the fitted
    kinds, ``excess`` for ``dead-end-known``). A ``readout`` with ``needs_truth`` gets the true ratio instead of the
    map (``readout.ratios_given_truth(true_ratio, through, points, env)``, ``through`` being ``d + h``: a synthetic
    readout of known quality), and one with a ``reset(env)`` method is reset at each episode's start."""
    from macronav.baselines.policies import OptimisticPolicy, _step_lengths  # noqa: PLC0415
    from macronav.envs.observation import field_at  # noqa: PLC0415
    from macronav.ssl.probe import DEAD_END_FACTOR, node_geometry  # noqa: PLC0415

    class ReadoutPlanner(OptimisticPolicy):
        name = kind

        def reset(self, env) -> None:
            super().reset(env)
            if hasattr(readout, "reset"):
                readout.reset(env)

        def act(self, obs: dict, env) -> int:
            self._obs = obs
            return super().act(obs, env)

        def cost_to_go(self, env, points: np.ndarray) -> np.ndarray:
            h = super().cost_to_go(env, points)
            d = _step_lengths(env)
            ok = np.isfinite(h) & np.isfinite(d)
            ok[0] = False  # the robot's own node: never scored
            if not ok.any():
                return h
            through = d[ok] + h[ok]
            needs_truth = getattr(readout, "needs_truth", False)
            if kind in ("ratio-known", "dead-end-known") or needs_truth:
                truth = d[ok] + field_at(env.goal_field, points[ok])
                true_ratio = np.where(through > 0, truth / np.maximum(through, 1e-9), 1.0)
                if needs_truth:
                    r = readout.ratios_given_truth(true_ratio, through, points[ok], env)
                elif kind == "ratio-known":
                    r = true_ratio
                else:
                    r = np.where(truth > DEAD_END_FACTOR * through, 1.0 + excess, 1.0)
            else:
                context = self._obs["context"][0]
                pix, unit = node_geometry(env, points[ok], context.shape[-1])
                r = readout.ratios(context, np.asarray(self._obs["goal"]), pix, unit)
            out = h.copy()
            out[ok] = r * through - d[ok]  # so that d + h' = r (d + h)
            return out

    return ReadoutPlanner()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="probe data (`macronav probe --make-data N`)")
    parser.add_argument("--encoder", required=True, help="the SSL encoder (encoder.pt of `macronav pretrain`)")
    parser.add_argument("--episodes", required=True, nargs="+",
                        help="one or more episode lists, as for `macronav eval` (the readouts are fitted once)")
    parser.add_argument("--spread", type=int, default=90, help="episodes spread over each list (as `eval --spread`)")
    parser.add_argument("--planners", default=",".join(PLANNERS), help=f"comma-separated, from {PLANNERS}")
    parser.add_argument("--cnn-epochs", type=int, default=3,
                        help="most training epochs of the CNN readouts (they stop early, on held-out training maps)")
    parser.add_argument("--within", action="store_true",
                        help="fit the ridge readouts within snapshots (to rank one decision's candidates); their "
                             "planners are named PLANNER-within")
    parser.add_argument("--out", required=True, help="one evaluation folder per planner: OUT/PLANNER-LIST/")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = sorted(set(planners) - set(PLANNERS))
    if bad or not planners:
        parser.error(f"--planners: unknown {bad or 'empty'}; choose from {PLANNERS}")
    if args.spread < 1:
        parser.error(f"--spread must be >= 1, got {args.spread}")
    if args.cnn_epochs < 1:
        parser.error(f"--cnn-epochs must be >= 1, got {args.cnn_epochs}")

    from macronav.envs import NavEnv  # noqa: PLC0415
    from macronav.evaluation.cli import _episode_source  # noqa: PLC0415
    from macronav.evaluation.metrics import markdown_table, spread_indices, summarize  # noqa: PLC0415
    from macronav.evaluation.runner import EvalOptions, run_episode, write_outputs  # noqa: PLC0415
    from macronav.ssl.probe import load_probe_data  # noqa: PLC0415

    torch.set_num_threads(1)
    try:
        data = load_probe_data(args.data)
        sources = [_episode_source(argparse.Namespace(episodes=path), {}) for path in args.episodes]
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    for path, (nav, _, _) in zip(args.episodes, sources):
        if data["context"].shape[-1] != nav.context_size:
            parser.error(f"--data: {args.data} has {data['context'].shape[-1]} px contexts, {path}'s environment "
                         f"{nav.context_size} px: make the probe data with the same context")
    excess = excess_ratio(data, ~probe_split(data)[0])
    print(f"probe data: {len(data['node_ratio'])} nodes, {data['node_dead_end'].mean():.1%} dead ends, their mean "
          f"excess m = {excess:.3f}", flush=True)
    readouts, fitted = {}, {}
    for kind in planners:  # fitted once, for every list
        t0 = time.perf_counter()
        if kind in READOUTS:
            spec = READOUTS[kind]
            readouts[kind] = Readout(f"ssl:{args.encoder}" if spec == "ssl" else spec, data, seed=args.seed,
                                     within=args.within)
            chosen = f"ridge {readouts[kind].weight:g}" + (", fitted within snapshots" if args.within else "")
        elif kind in CNN_READOUTS:
            readouts[kind] = CnnReadout(data, use_map=CNN_READOUTS[kind], epochs=args.cnn_epochs, seed=args.seed,
                                        log=lambda line: print(line, flush=True))
            chosen = f"epoch {readouts[kind].epoch:.2f}"
        else:
            continue
        fitted[kind] = {"r2": readouts[kind].r2, "chosen": chosen, "fit_seconds": round(time.perf_counter() - t0, 1)}
        print(f"{kind}: R² of log r on the held-out probe maps {readouts[kind].r2:.3f} ({chosen})", flush=True)
    for path, (nav, n, list_name) in zip(args.episodes, sources):
        indices = spread_indices(n, args.spread)
        summary = {"episodes": path, "indices": indices, "excess": excess, "planners": {}}
        env = NavEnv(nav)
        for kind in planners:
            t0 = time.perf_counter()
            policy = make_planner(kind, readouts.get(kind), excess)
            results = [run_episode(env, policy, i, args.seed + i)[0] for i in indices]
            name = f"{kind}-within" if args.within and kind in READOUTS else kind
            out = Path(args.out) / f"{name}-{list_name}"
            options = EvalOptions(policy=name, nav_config=nav, episode_indices=indices, out_dir=out,
                                  title=f"{name} on {list_name}")
            write_outputs(results, indices, out, options)
            print(markdown_table(summarize(results), options.title), flush=True)
            summary["planners"][name] = {"seconds": round(time.perf_counter() - t0, 1), **fitted.get(kind, {})}
        (Path(args.out) / f"summary-{list_name}.json").write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
