"""``macronav probe``: linear probes on frozen context tokens, a cheap check, independent of RL, of what an encoder
learnt about navigation structure.

Probe data (``--data FILE.npz``, made once by ``--make-data N`` and shared by every encoder): NavEnv episodes on the
held-out maps of :mod:`macronav.ssl.data` (the last dungeon-nav *train* maps and the validation procedural seeds;
never the test maps) under the same behaviour mix as the pre-training data. At snapshot steps it keeps the policy's
context map, the ground truth rendered in the same window and scale, and for every candidate node whether it is a
dead end.

Features, the same for every encoder so that only the representation differs: a feature map on the 16 x 16 patch
grid (the frozen encoder's tokens; for ``none`` the raw pixels of each patch, 64 values), and at a patch the
concatenation of the 3 x 3 neighbourhood of that map (9 x 64 = 576 values for the small preset and for raw pixels).

1. **Map completion**: from the features at a patch, a linear head gives one logit per pixel of the patch: is the
   ground truth free there? Scored on the pixels the belief does not know (context 0) that lie on the map, in the
   patches next to the explored area (a known pixel in the 3 x 3 patch neighbourhood; ``completion``) and in the
   whole window (``completion_all``).
2. **Dead ends**: for each candidate node, is the belief geodesic through it an underestimate by more than 25 %:
   ``d(robot, node) + h_true(node) > 1.25 (d(robot, node) + h_belief(node))``, with ``h_belief`` the
   :class:`~macronav.envs.observation.OptimisticCostToGo` (unknown as free) and ``h_true`` ``NavEnv.goal_field``.
   Features: the feature map sampled (bilinearly) at the node and at 4, 12 and 24 m from it toward the goal, plus
   the goal token (4 x 64 + 6 inputs: the probe data has a few hundred maps, and a wider head overfits them).

Heads are logistic regressions (standardised inputs, AdamW, light L2) trained on 70 % of the maps and scored on the
other 30 %: AUC and accuracy, with 95 % intervals from a bootstrap over test maps.

Encoders: ``ssl:PATH`` (a ``macronav pretrain`` run's ``encoder.pt`` or ``last.pt``), ``vit-scratch`` (the same
preset, random init), ``none`` (raw pixels). Every later encoder is compared with every earlier one by the AUC
difference on the same test maps, with a paired bootstrap interval. ``--reuse OUT.json`` takes the encoders of an
earlier run on the same data file, seed, preset and epochs (an ``ssl:PATH`` only if the file is unchanged), so a new
encoder is probed against stored baselines without probing them again.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from macronav._atomic import atomic_write_text
from macronav.maps.files import read_npy_header
from macronav.models.checkpoint import sha256_file
from macronav.ssl import data as D

PROBE_FORMAT = "macronav-probe-data-2"  # 2: ``group`` is the map
FIRST_PROBE_FORMAT = "macronav-probe-data"  # ``group`` was the episode: refused
DEAD_END_FACTOR = 1.25
LOOKAHEAD_M = (4.0, 12.0, 24.0)
PROBES = ("completion", "completion_all", "dead_end")


# ---------------------------------------------------------------- data


def context_window_cells(env) -> int:
    """Side of ``env``'s context window in cells, as its ObservationBuilder renders it."""
    return max(int(round(env.config.context_window_m / env.resolution)), 1)


def node_geometry(env, points: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The dead-end probe's node inputs besides the map: each of ``points`` (cells, float64 (n, 2)) as (col, row) in
    ``env``'s ``size`` px context image, and the unit vector from it to the goal."""
    pix = size / 2 + (points - env.robot_xy[None, :]) * size / context_window_cells(env)
    to_goal = env.goal_xy[None, :] - points
    return pix, to_goal / np.maximum(np.hypot(*to_goal.T), 1e-9)[:, None]


def make_probe_data(sources: list[str], n_samples: int, config: D.DataConfig, seed: int = 0,
                    progress: bool = False, max_per_map: int = 8) -> dict[str, np.ndarray]:
    """Simulate ``n_samples`` probe snapshots on the held-out (``val``) maps of ``sources``, at most
    ``max_per_map`` per episode (so that many maps contribute and the map bootstrap has groups to resample)."""
    from macronav import core  # noqa: PLC0415
    from macronav.envs.observation import OptimisticCostToGo, field_at  # noqa: PLC0415

    jobs = D.plan_jobs(sources, -(-n_samples * config.samples_per_map // max(1, min(max_per_map, config.samples_per_map))),
                       "val", config, seed)
    s = config.size
    # A snapshot's group is its map (dungeon file or procedural seed), not its episode: the plan reuses each of the
    # ~100 held-out dungeon maps for several episodes, and a split by episode would put one map on both sides.
    map_ids = {ref: i for i, ref in enumerate(sorted({(job.kind, job.ref) for job in jobs}))}
    ctx, truth, group = [], [], []
    node_rows: list[tuple] = []
    for gi, job in enumerate(jobs):
        if len(ctx) >= n_samples:
            break
        rng = np.random.default_rng([job.seed, 2])
        cost = OptimisticCostToGo(coarsen=2)
        last = [None]
        first = len(ctx)

        def visit(env, obs, step, job=job, rng=rng, cost=cost, last=last, first=first):
            if len(ctx) >= n_samples or len(ctx) - first >= max_per_map:
                return
            robot = env.robot_xy
            if last[0] is not None and np.hypot(*(robot - last[0])) < config.min_move_cells:
                return
            if rng.random() >= config.snapshot_p:
                return
            last[0] = robot
            k = len(ctx)
            ctx.append(D.quantize(obs["context"][0]))
            truth.append(D.quantize(core.render_context(env.truth, robot, context_window_cells(env), s)))
            group.append(map_ids[job.kind, job.ref])
            mask = np.asarray(obs["action_mask"], dtype=bool).copy()
            mask[0] = False
            slots = np.flatnonzero(mask)
            if not len(slots):
                return
            pts = env.node_xy[slots]
            goal = env.goal_xy
            d = np.hypot(*(pts - robot[None, :]).T)
            h_b = cost(env.belief, goal, robot, env.clearance_cells, pts)
            h_t = field_at(env.goal_field, pts)
            ok = np.isfinite(h_b) & np.isfinite(h_t)
            pix, unit = node_geometry(env, pts, s)
            for j in np.flatnonzero(ok):
                node_rows.append((k, pix[j, 0], pix[j, 1], unit[j, 0], unit[j, 1], *obs["goal"].tolist(),
                                  float(d[j] + h_t[j] > DEAD_END_FACTOR * (d[j] + h_b[j])),
                                  float((d[j] + h_t[j]) / max(d[j] + h_b[j], 1e-9))))

        try:
            D.explore_episode(job, config, job.seed, visit)
        except RuntimeError:
            continue
        if progress and gi % 20 == 0:
            print(f"probe data: {len(ctx)}/{n_samples} snapshots, {len(node_rows)} nodes", flush=True)
    rows = np.asarray(node_rows, dtype=np.float64).reshape(-1, 13)
    px_per_m = s / (config.window_cells * 0.2)
    return {
        "format": np.array(PROBE_FORMAT), "context": np.stack(ctx), "truth": np.stack(truth),
        "group": np.asarray(group, dtype=np.int64), "node_sample": rows[:, 0].astype(np.int64),
        "node_pix": rows[:, 1:3].astype(np.float32), "node_dir": rows[:, 3:5].astype(np.float32),
        "node_goal": rows[:, 5:11].astype(np.float32), "node_dead_end": rows[:, 11].astype(bool),
        "node_ratio": rows[:, 12].astype(np.float32), "px_per_m": np.array(px_per_m),
    }


# Largest probe data file read, and largest total of its arrays once loaded (bytes): 4,000 snapshots at 128 px are
# ~130 MB of arrays, so a hundred times that still loads, and a member whose header declares more is refused before
# numpy allocates it.
MAX_PROBE_FILE_BYTES = 8 << 30
MAX_PROBE_ARRAY_BYTES = 16 << 30
# name -> (dtype kind, rank, the dimension it shares: "n" snapshots, "m" nodes, None for a scalar)
PROBE_ARRAYS = {
    "format": ("U", 0, None), "context": ("i", 3, "n"), "truth": ("i", 3, "n"), "group": ("i", 1, "n"),
    "node_sample": ("i", 1, "m"), "node_pix": ("f", 2, "m"), "node_dir": ("f", 2, "m"), "node_goal": ("f", 2, "m"),
    "node_dead_end": ("b", 1, "m"), "node_ratio": ("f", 1, "m"), "px_per_m": ("f", 0, None),
}


def _npz_member_headers(archive) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """(shape, dtype) of every ``.npy`` member, read from its header alone; ValueError for a member that declares
    more bytes than it holds, or all of them together more than MAX_PROBE_ARRAY_BYTES."""
    headers, total = {}, 0
    for info in archive.infolist():
        if not info.filename.endswith(".npy"):
            continue
        with archive.open(info) as member:
            shape, dtype, nbytes = read_npy_header(member, f"array {info.filename[:-4]!r}")
        if nbytes > info.file_size:
            raise ValueError(f"array {info.filename[:-4]!r} declares shape {shape} ({nbytes} bytes) but holds "
                             f"{info.file_size}: truncated or corrupt")
        total += nbytes
        if total > MAX_PROBE_ARRAY_BYTES:
            raise ValueError(f"its arrays hold more than the limit of {MAX_PROBE_ARRAY_BYTES} bytes")
        headers[info.filename[:-4]] = (tuple(shape), dtype)
    return headers


def load_probe_data(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a file written by ``macronav probe --make-data N``, every one checked against
    :data:`PROBE_ARRAYS` (dtype kind, rank, shared lengths) from its header before anything is allocated, and every
    ``node_sample`` index inside the snapshots. ValueError naming ``path`` for anything else: a directory, device or
    FIFO, a file over MAX_PROBE_FILE_BYTES, a corrupt archive, object arrays, a missing or malformed array, or probe
    data of the first format (grouped by episode)."""
    import zipfile  # noqa: PLC0415

    path = Path(path)
    hint = "write probe data with `macronav probe --make-data N`"
    if not path.is_file():
        raise ValueError(f"{path}: not a regular file ({hint})")
    if path.stat().st_size > MAX_PROBE_FILE_BYTES:
        raise ValueError(f"{path}: {path.stat().st_size} bytes, over the probe data limit of {MAX_PROBE_FILE_BYTES}")
    try:
        with zipfile.ZipFile(path) as archive:
            headers = _npz_member_headers(archive)
        found = headers.get("format")
        if found is None or found[1].kind != "U" or found[0] != ():
            raise ValueError(f"no 'format' entry naming a {PROBE_FORMAT} file")
        with np.load(path, allow_pickle=False) as f:
            fmt_name = str(f["format"])
            if fmt_name == FIRST_PROBE_FORMAT:
                raise ValueError("probe data of the first format, whose groups are episodes, not maps (a held-out "
                                 "dungeon map can then be on both sides of the train/test split): remake it")
            if fmt_name != PROBE_FORMAT:
                raise ValueError(f"format {fmt_name[:80]!r}, not {PROBE_FORMAT!r}")
            lengths: dict[str, int] = {}
            for name, (kind, rank, dim) in PROBE_ARRAYS.items():
                if name not in headers:
                    raise ValueError(f"missing array {name!r}")
                shape, dtype = headers[name]
                kind_ok = dtype.kind == kind or (kind == "f" and dtype.kind == "i")  # integer positions are fine
                if not kind_ok or len(shape) != rank:
                    raise ValueError(f"array {name!r} has dtype {dtype} and shape {shape}; expected rank {rank}, "
                                     f"kind {kind!r}")
                if dim is not None and lengths.setdefault(dim, shape[0]) != shape[0]:
                    raise ValueError(f"array {name!r} has {shape[0]} rows, the others {lengths[dim]}")
            c, t = headers["context"][0], headers["truth"][0]
            if c != t or c[1] != c[2] or c[1] < 8 or c[0] < 1:
                raise ValueError(f"context {c} and truth {t} must be equal (n, S, S) stacks of S >= 8")
            widths = {"node_pix": 2, "node_dir": 2, "node_goal": 6}
            for name, width in widths.items():
                if headers[name][0][1] != width:
                    raise ValueError(f"array {name!r} has shape {headers[name][0]}, expected (m, {width})")
            data = {name: f[name] for name in PROBE_ARRAYS}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, TypeError, SyntaxError) as err:
        text = str(err).splitlines()[0][:300] if str(err) else type(err).__name__
        raise ValueError(f"{path}: not usable probe data ({text}; {hint})") from None
    k = data["node_sample"]
    if len(k) and (k.min() < 0 or k.max() >= len(data["context"])):
        raise ValueError(f"{path}: not usable probe data (node_sample indices outside the {len(data['context'])} "
                         f"snapshots; {hint})")
    if not np.isfinite(float(data["px_per_m"])) or float(data["px_per_m"]) <= 0:
        raise ValueError(f"{path}: not usable probe data (px_per_m must be a positive number; {hint})")
    return data


# ---------------------------------------------------------------- features


def load_probe_encoder(spec: str, preset: str = "small", seed: int = 0):
    """The frozen encoder of ``spec`` (``ssl:PATH`` | ``vit-scratch`` | ``none`` -> None)."""
    from macronav import models  # noqa: PLC0415
    from macronav.models.registry import parse_encoder_spec  # noqa: PLC0415

    parsed = parse_encoder_spec(spec)
    if parsed.kind == "none":
        return None
    if parsed.kind == "ssl":
        encoder = models.load_encoder(parsed.path)
    elif parsed.kind == "vit-scratch":
        torch.manual_seed(seed)
        encoder = models.build_encoder(preset)
    else:
        raise ValueError(f"macronav probe: encoder must be ssl:PATH, vit-scratch or none, got {spec!r}")
    encoder.eval()
    for p in encoder.parameters():
        p.requires_grad_(False)
    return encoder


@torch.no_grad()
def feature_map(encoder, contexts: np.ndarray, patch: int = 8, batch: int = 64) -> torch.Tensor:
    """``(n, C, g, g)``: tokens on the patch grid, or (``encoder=None``) each patch's raw pixels."""
    out = []
    for lo in range(0, len(contexts), batch):
        x = torch.from_numpy(contexts[lo: lo + batch].astype(np.float32) / D.SCALE)[:, None]
        if encoder is None:
            g = x.shape[-1] // patch
            tok = F.unfold(x, patch, stride=patch).transpose(1, 2)  # (b, g*g, P*P), patches row-major
        else:
            g = encoder.grid_size
            tok = encoder(x)
        out.append(tok.transpose(1, 2).reshape(len(x), -1, g, g))
    return torch.cat(out)


OFFSETS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]


def patch_rows(fmap: torch.Tensor, sample: np.ndarray, patch_index: np.ndarray) -> torch.Tensor:
    """``(m, 9C)``: the 3 x 3 patch neighbourhood (zero outside the grid) of patch ``patch_index`` (row-major) of
    sample ``sample``, for each of the ``m`` rows."""
    g = fmap.shape[-1]
    padded = F.pad(fmap, (1, 1, 1, 1))
    i = torch.as_tensor(sample, dtype=torch.long)
    r = torch.as_tensor(patch_index // g, dtype=torch.long) + 1
    c = torch.as_tensor(patch_index % g, dtype=torch.long) + 1
    parts = [padded[i, :, r + dr, c + dc] for dr, dc in OFFSETS]  # each (m, C)
    return torch.cat(parts, dim=1)


def point_rows(fmap: torch.Tensor, sample: np.ndarray, pix: torch.Tensor, patch: int) -> torch.Tensor:
    """``(m, 9C)``: the feature map sampled bilinearly at ``pix`` ((col, row) in context pixels) and at the 8 points
    one patch away, i.e. a 3 x 3 neighbourhood at a continuous position (zero outside the grid)."""
    size = fmap.shape[-1] * patch
    i = torch.as_tensor(sample, dtype=torch.long)
    parts = []
    for dr, dc in OFFSETS:
        p = pix + torch.tensor([dc * patch, dr * patch], dtype=pix.dtype)
        grid = (p / size * 2 - 1).float()[:, None, None, :]
        out = []
        for lo in range(0, len(i), 4096):
            out.append(F.grid_sample(fmap[i[lo: lo + 4096]], grid[lo: lo + 4096], align_corners=False)[:, :, 0, 0])
        parts.append(torch.cat(out) if out else torch.zeros(0, fmap.shape[1]))
    return torch.cat(parts, dim=1)


# ---------------------------------------------------------------- heads and scores


def fit_logistic(x: torch.Tensor, y: torch.Tensor, w: torch.Tensor | None = None, out_dim: int = 1,
                 epochs: int = 30, batch: int = 4096, lr: float = 3e-3, l2: float = 1e-4, seed: int = 0):
    """Logistic regression ``x (n, f) -> out_dim`` logits with per-entry targets ``y (n, out_dim)`` and weights
    ``w`` (0 = not scored); returns a scoring function on new rows (standardised with the training statistics)."""
    g = torch.Generator().manual_seed(seed)
    mean, std = x.mean(0), x.std(0).clamp_min(1e-4)
    head = torch.nn.Linear(x.shape[1], out_dim)
    torch.nn.init.zeros_(head.weight)
    torch.nn.init.zeros_(head.bias)
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=0.0)
    y = y.reshape(len(x), out_dim).float()
    w = torch.ones_like(y) if w is None else w.reshape(len(x), out_dim).float()
    for _ in range(epochs):
        order = torch.randperm(len(x), generator=g)
        for lo in range(0, len(x), batch):
            idx = order[lo: lo + batch]
            logits = head((x[idx] - mean) / std)
            wi = w[idx]
            loss = (F.binary_cross_entropy_with_logits(logits, y[idx], reduction="none") * wi).sum() / wi.sum().clamp_min(1)
            loss = loss + l2 * head.weight.square().sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()

    @torch.no_grad()
    def score(z: torch.Tensor) -> torch.Tensor:
        return head((z - mean) / std)

    return score


BINS = 512


def _histograms(scores: np.ndarray, labels: np.ndarray, groups: np.ndarray, n_groups: int) -> np.ndarray:
    """``(n_groups, 2, BINS)`` counts of negatives / positives per score bin (probabilities in [0, 1])."""
    prob = 1.0 / (1.0 + np.exp(-np.clip(scores, -50, 50)))
    b = np.clip((prob * BINS).astype(np.int64), 0, BINS - 1)
    flat = (groups * 2 + labels.astype(np.int64)) * BINS + b
    return np.bincount(flat, minlength=n_groups * 2 * BINS).reshape(n_groups, 2, BINS).astype(np.float64)


def _auc_acc(hist: np.ndarray) -> tuple[float, float]:
    neg, pos = hist[0], hist[1]
    n_neg, n_pos = neg.sum(), pos.sum()
    if n_neg + n_pos == 0:
        return float("nan"), float("nan")
    half = BINS // 2
    acc = float((neg[:half].sum() + pos[half:].sum()) / (n_neg + n_pos))
    if n_neg == 0 or n_pos == 0:
        return float("nan"), acc
    below = np.cumsum(neg) - neg  # negatives in lower bins
    auc = float((pos * (below + 0.5 * neg)).sum() / (n_pos * n_neg))
    return auc, acc


def summarise(scores: np.ndarray, labels: np.ndarray, groups: np.ndarray, boots: int = 200, seed: int = 0) -> dict:
    """AUC and accuracy (logit > 0) with 95 % intervals from a bootstrap over ``groups`` (maps).

    ``auc_draws`` holds the AUC of every bootstrap draw. The draws depend only on the seed and the number of groups,
    so two encoders scored on the same test maps share them, and their difference per draw is a paired bootstrap
    (:func:`paired_difference`)."""
    uniq, inv = np.unique(groups, return_inverse=True)
    hist = _histograms(scores, labels, inv, len(uniq))
    auc, acc = _auc_acc(hist.sum(0))
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(boots):
        pick = rng.integers(0, len(uniq), size=len(uniq))
        draws.append(_auc_acc(hist[pick].sum(0)))
    draws = np.asarray(draws)
    with np.errstate(all="ignore"):
        import warnings  # noqa: PLC0415

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lo, hi = np.nanpercentile(draws, [2.5, 97.5], axis=0)
    positive = float(labels.mean()) if len(labels) else float("nan")
    return {"auc": auc, "auc_ci": [float(lo[0]), float(hi[0])], "accuracy": acc, "accuracy_ci": [float(lo[1]), float(hi[1])],
            "majority_accuracy": max(positive, 1 - positive), "positive_rate": positive, "n": int(len(labels)),
            "maps": int(len(uniq)), "auc_draws": draws[:, 0].tolist()}


def paired_difference(a: dict, b: dict) -> dict:
    """AUC of ``a`` minus AUC of ``b`` (two :func:`summarise` results on the same test maps and seed) with a 95 %
    interval from their shared bootstrap draws."""
    if a["maps"] != b["maps"] or a["n"] != b["n"] or len(a["auc_draws"]) != len(b["auc_draws"]):
        raise ValueError("paired_difference: the two results were not scored on the same test set")
    diff = np.asarray(a["auc_draws"], dtype=np.float64) - np.asarray(b["auc_draws"], dtype=np.float64)
    diff = diff[np.isfinite(diff)]
    lo, hi = (np.percentile(diff, [2.5, 97.5]) if len(diff) else (float("nan"), float("nan")))
    return {"auc_diff": float(a["auc"] - b["auc"]), "auc_diff_ci": [float(lo), float(hi)]}


def split_groups(groups: np.ndarray, test_share: float = 0.3, seed: int = 0) -> np.ndarray:
    """bool per sample: True for the test maps (a fixed random ``test_share`` of the map groups)."""
    uniq = np.unique(groups)
    rng = np.random.default_rng([seed, 77])
    test = set(rng.choice(uniq, size=max(1, int(round(test_share * len(uniq)))), replace=False).tolist())
    return np.array([g in test for g in groups])


def completion_probe(fmap: torch.Tensor, data: dict, is_test: np.ndarray, patch: int, seed: int,
                     max_train_patches: int = 120_000, epochs: int = 30, near: bool = True) -> dict:
    """Map completion: per patch, free / occupied of the unknown on-map pixels from the neighbourhood features.

    ``near``: only patches with a known pixel in their 3 x 3 patch neighbourhood (the edge of the explored area,
    where the map can be completed at all); else every patch of the window."""
    ctx = torch.from_numpy(data["context"].astype(np.float32) / D.SCALE)[:, None]
    tru = torch.from_numpy(data["truth"].astype(np.float32) / D.SCALE)[:, None]
    label = F.unfold((tru > 0).float(), patch, stride=patch).transpose(1, 2)  # (n, N, P*P)
    unknown = ctx.abs() < 0.5 / D.SCALE
    scored = F.unfold((unknown & (tru.abs() > 0.1)).float(), patch, stride=patch).transpose(1, 2)
    n, n_patches = label.shape[0], label.shape[1]
    label, scored = label.reshape(-1, patch * patch), scored.reshape(-1, patch * patch)
    sample = np.repeat(np.arange(n), n_patches)
    patch_index = np.tile(np.arange(n_patches), n)
    useful = (scored.sum(1) > 0).numpy()
    if near:
        known_patch = F.max_pool2d((~unknown).float(), patch)  # (n, 1, g, g)
        useful &= (F.max_pool2d(known_patch, 3, stride=1, padding=1) > 0).reshape(-1).numpy()
    test_rows = is_test[sample]
    train_idx = np.flatnonzero(useful & ~test_rows)
    rng = np.random.default_rng([seed, 5])
    if len(train_idx) > max_train_patches:
        train_idx = np.sort(rng.choice(train_idx, size=max_train_patches, replace=False))
    test_idx = np.flatnonzero(useful & test_rows)
    x_train = patch_rows(fmap, sample[train_idx], patch_index[train_idx])
    score = fit_logistic(x_train, label[train_idx], scored[train_idx], out_dim=patch * patch, seed=seed, epochs=epochs)
    del x_train
    logits = torch.cat([score(patch_rows(fmap, sample[test_idx[lo: lo + 8192]], patch_index[test_idx[lo: lo + 8192]]))
                        for lo in range(0, len(test_idx), 8192)]).numpy()
    keep = scored[test_idx].numpy() > 0
    pix_groups = np.repeat(data["group"][sample[test_idx]], patch * patch).reshape(-1, patch * patch)
    return summarise(logits[keep], label[test_idx].numpy()[keep] > 0.5, pix_groups[keep], seed=seed)


def point_features(fmap: torch.Tensor, sample: np.ndarray, pix: torch.Tensor) -> torch.Tensor:
    """``(m, C)``: the feature map sampled bilinearly at ``pix`` ((col, row) in patch units)."""
    size = fmap.shape[-1]
    i = torch.as_tensor(sample, dtype=torch.long)
    out = []
    for lo in range(0, len(i), 4096):
        grid = (pix[lo: lo + 4096] / size * 2 - 1).float()[:, None, None, :]
        out.append(F.grid_sample(fmap[i[lo: lo + 4096]], grid, align_corners=False)[:, :, 0, 0])
    return torch.cat(out) if out else torch.zeros(0, fmap.shape[1])


def node_features(fmap: torch.Tensor, data: dict, patch: int) -> torch.Tensor:
    """Per node: the features sampled at the node and at ``LOOKAHEAD_M`` toward the goal (one point each, so that
    the head has few inputs for the few maps of the probe data), plus the goal token."""
    size = fmap.shape[-1] * patch
    k = data["node_sample"]
    pix = torch.from_numpy(data["node_pix"]).double()
    unit = torch.from_numpy(data["node_dir"]).double()
    ppm = float(data["px_per_m"])
    parts = [point_features(fmap, k, (pix + unit * dist * ppm).clamp(0, size - 1e-3) / patch)
             for dist in (0.0, *LOOKAHEAD_M)]
    parts.append(torch.from_numpy(data["node_goal"]))
    return torch.cat(parts, dim=1)


def dead_end_probe(fmap: torch.Tensor, data: dict, is_test: np.ndarray, patch: int, seed: int, epochs: int = 60) -> dict:
    x = node_features(fmap, data, patch)
    y = torch.from_numpy(data["node_dead_end"].astype(np.float32))
    test = is_test[data["node_sample"]]
    groups = data["group"][data["node_sample"]]
    score = fit_logistic(x[~test], y[~test], seed=seed, epochs=epochs, batch=1024, l2=1e-2)
    logits = score(x[test])[:, 0].numpy()
    return summarise(logits, y[test].numpy() > 0.5, groups[test], seed=seed)


def run_probes(spec: str, data: dict, seed: int = 0, preset: str = "small", epochs: int = 30) -> dict:
    """Both probes for one encoder spec."""
    t0 = time.perf_counter()
    encoder = load_probe_encoder(spec, preset, seed)
    patch = 8 if encoder is None else encoder.patch_size
    size = data["context"].shape[-1]
    if encoder is not None and encoder.input_size != size:
        raise ValueError(f"encoder {spec} expects {encoder.input_size} px maps, the probe data has {size} px")
    fmap = feature_map(encoder, data["context"], patch)
    is_test = split_groups(data["group"], seed=0)
    result = {"encoder": spec, "features": 9 * int(fmap.shape[1]),
              "completion": completion_probe(fmap, data, is_test, patch, seed, epochs=epochs, near=True),
              "completion_all": completion_probe(fmap, data, is_test, patch, seed, epochs=epochs, near=False),
              "dead_end": dead_end_probe(fmap, data, is_test, patch, seed, epochs=2 * epochs)}
    result["seconds"] = round(time.perf_counter() - t0, 1)
    return result


# ---------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--encoder", nargs="+", default=["none"], metavar="ssl:PATH|vit-scratch|none",
                        help="encoders to probe (frozen); none = raw pixels")
    parser.add_argument("--data", type=Path, required=True, help="probe data .npz (made by --make-data when missing)")
    parser.add_argument("--make-data", type=int, default=0, metavar="N", help="simulate N snapshots into --data first")
    parser.add_argument("--maps", nargs="+", default=None, metavar="DIR|procedural",
                        help="map sources for --make-data (their held-out val maps; default dungeon-nav + procedural)")
    parser.add_argument("--preset", default="small", help="ViT preset of vit-scratch")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epochs", type=int, default=30, help="passes of the completion head (dead-end head: 2x)")
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--reuse", type=Path, default=None, metavar="JSON",
                        help="an earlier --out of the same data, seed, preset and epochs: encoders found there "
                             "(same spec; for ssl:PATH the same file contents) are not probed again")


MAX_REUSE_BYTES = 16 << 20


def encoder_fingerprint(spec: str) -> str | None:
    """sha256 of the encoder file behind ``ssl:PATH`` (None for ``none`` and ``vit-scratch``)."""
    return sha256_file(spec.split(":", 1)[1]) if spec.startswith("ssl:") else None


def reusable_results(path: Path, data_sha256: str, seed: int, preset: str, epochs: int) -> dict[str, dict]:
    """spec -> result of an earlier ``--out`` file that was probed under the same settings (ValueError otherwise)."""
    if not path.is_file():
        raise ValueError(f"--reuse {path}: not a regular file")
    if path.stat().st_size > MAX_REUSE_BYTES:
        raise ValueError(f"--reuse {path}: larger than {MAX_REUSE_BYTES >> 20} MiB, not a probe result")
    try:
        stored = json.loads(path.read_text())
        same = (stored["data_sha256"], stored["seed"], stored["preset"], stored["epochs"]) == (
            data_sha256, seed, preset, epochs)
        results = {r["encoder"]: r for r in stored["results"]}
        for r in results.values():
            for task in PROBES:
                if not isinstance(r[task]["auc_draws"], list):
                    raise TypeError("auc_draws")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"--reuse {path}: not a `macronav probe --out` file of this version ({exc})") from None
    if not same:
        raise ValueError(f"--reuse {path}: probed with other data, seed, preset or epochs")
    return results


def _row(r: dict, task: str) -> str:
    m = r[task]
    return (f"| {r['encoder']} | {task} | {m['auc']:.3f} [{m['auc_ci'][0]:.3f}, {m['auc_ci'][1]:.3f}] | "
            f"{m['accuracy']:.3f} [{m['accuracy_ci'][0]:.3f}, {m['accuracy_ci'][1]:.3f}] | {m['majority_accuracy']:.3f} | "
            f"{m['n']} | {m['maps']} |")


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(max(1, args.threads))
    if args.make_data:
        from macronav.maps import dungeon_root  # noqa: PLC0415

        sources = args.maps
        if sources is None:
            root = dungeon_root()
            sources = ([str(root)] if root is not None else []) + ["procedural"]
        data = make_probe_data(sources, args.make_data, D.DataConfig(), args.seed, progress=True)
        args.data.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.data, **data)
        print(f"wrote {args.data}: {len(data['context'])} snapshots from {len(np.unique(data['group']))} maps, "
              f"{len(data['node_sample'])} nodes ({data['node_dead_end'].mean():.1%} dead ends)")
    data = load_probe_data(args.data)
    data_sha256 = sha256_file(args.data)
    stored = reusable_results(args.reuse, data_sha256, args.seed, args.preset, args.epochs) if args.reuse else {}
    results = []
    for spec in args.encoder:
        fingerprint = encoder_fingerprint(spec)
        old = stored.get(spec)
        if old is not None and old.get("encoder_sha256") == fingerprint:
            print(f"{spec}: reused from {args.reuse}")
            results.append(old)
            continue
        results.append({**run_probes(spec, data, args.seed, args.preset, args.epochs), "encoder_sha256": fingerprint})
    print("| encoder | probe | AUC [95% CI] | accuracy [95% CI] | majority | n | test maps |")
    print("|---|---|---|---|---:|---:|---:|")
    for r in results:
        for task in PROBES:
            print(_row(r, task))
    # Every later encoder against every earlier one (list the baselines first), paired over the same test maps.
    comparisons = []
    for i, a in enumerate(results):
        for b in results[:i]:
            for task in PROBES:
                comparisons.append({"encoder": a["encoder"], "versus": b["encoder"], "probe": task,
                                    **paired_difference(a[task], b[task])})
    if comparisons:
        print("\n| encoder | versus | probe | AUC difference [95% CI, paired bootstrap over test maps] |")
        print("|---|---|---|---|")
        for c in comparisons:
            print(f"| {c['encoder']} | {c['versus']} | {c['probe']} | {c['auc_diff']:+.3f} "
                  f"[{c['auc_diff_ci'][0]:+.3f}, {c['auc_diff_ci'][1]:+.3f}] |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out, json.dumps({"data": str(args.data), "data_sha256": data_sha256, "seed": args.seed,
                                        "preset": args.preset, "epochs": args.epochs, "results": results,
                                        "comparisons": comparisons}, indent=2))
    return 0
