"""The training loop: rounds of parallel collection and gradient steps, periodic greedy validation, logs and
atomic checkpoints with resume. ``TrainConfig.algo`` picks the learner: SAC (``rl/sac.py``) and TD3 (``rl/td3.py``)
share the off-policy loop (collection overlapping the updates owed, replay windows); PPO (``rl/ppo.py``) runs its own
branch of it: collect a rollout, several epochs of minibatch updates, discard. All three train the same
:class:`PolicyModel` and write the same checkpoints, so ``macronav eval --policy checkpoint:PATH`` reads any of them.

Run folder layout (``--out RUN``):

- ``last.pt``: full training state (networks, optimisers, temperature, counters, configs, the rollout workers'
  random streams and unfinished episodes), written atomically; a resume continues exactly where it stopped.
- ``replay.npz``: the replay buffer at the same moment (so a resumed run continues with its data); SAC and TD3
  only, PPO keeps no data between rounds.
- ``best.pt``: policy-only checkpoint with the best greedy *validation* result so far (SR, then SPL); this is the
  file to evaluate (``macronav eval --policy checkpoint:RUN/best.pt``). Never chosen by replay reward.
- ``final.pt``: policy-only checkpoint of the last weights.
- ``train.csv`` (one row per round), ``validation.csv`` (one row per validation), ``tb/`` (TensorBoard:
  ``losses/*``, ``charts/*``, ``validation/*``), ``config.json``, ``commands.txt``.
- ``.lock``: held by the process training in the folder (``macronav._runlock``); a second ``macronav train`` on the
  same folder stops with an error instead of interleaving its files with the first's.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from macronav._atomic import atomic_write, atomic_write_text
from macronav._runlock import RunLock
from macronav.envs.config import PRIVILEGED_FEATURES
from macronav.envs.episode import run_episode, spl_term
from macronav.models.checkpoint import atomic_torch_save, read_checkpoint
from macronav.models.policy import PRIOR_KINDS, policy_config
from macronav.models.registry import build_context_branch
from macronav.rl.ppo import PPOConfig, PPOLearner
from macronav.rl.replay import SequenceReplay
from macronav.rl.rollout import EnvSpec, RoundResult, make_backend
from macronav.rl.sac import PolicyModel, SACConfig, SACLearner, obs_to_tensors, require_at_least
from macronav.rl.td3 import TD3Config, TD3Learner

ALGOS = ("sac", "ppo", "td3")

CHECKPOINT_FORMAT = "macronav-sac-v1"

# Per-preset schedule: TrainConfig fields left at None, SACConfig fields, and the policy's token pooling. The one
# place these defaults live (the CLI reads them from here).
SCHEDULES: dict[str, dict[str, Any]] = {
    # Sized for 2 shared CPU cores: one update (five trunk passes over 8 windows of 15 observations) takes
    # ~0.1-0.15 s there (`python -m macronav.bench train`).
    "small": {
        "train": {"learning_starts": 2_000, "updates_per_step": 0.125, "replay_capacity": 50_000},
        "sac": {"batch_size": 8, "seq_len": 8, "burn_in": 2, "actor_lr": 3e-4, "critic_lr": 3e-4, "alpha_lr": 3e-4,
                "encoder_lr": 1e-4},
        "token_pool": 2,
        "context_size": 128,
    },
    # The paper's: batch 48, lr 1e-5, 2,000 transitions before learning (GPU).
    "paper": {
        "train": {"learning_starts": 2_000, "updates_per_step": 0.5, "replay_capacity": 10_000},
        "sac": {"batch_size": 48, "seq_len": 8, "burn_in": 8, "actor_lr": 1e-5, "critic_lr": 1e-5, "alpha_lr": 1e-5,
                "encoder_lr": 1e-5},
        "token_pool": 1,
        "context_size": 224,
    },
}


@dataclass
class TrainConfig:
    """Everything ``macronav train`` needs (stored in ``config.json`` and the checkpoints). ``macronav train``
    derives one option per field from this docstring (``--field-name``); ``None`` defaults come from the preset's
    schedule (:data:`SCHEDULES`).

    Attributes:
        algo: ``sac`` (discrete SAC), ``ppo`` (recurrent PPO; ignores ``learning_starts``, ``updates_per_step``,
            ``replay_capacity`` and ``steps_per_round``, see ``PPOConfig``) or ``td3`` (TD3 on the simplex of
            candidates, see ``rl/td3.py``).
        preset: network sizes and schedule, ``"small"`` (2 CPU cores) or ``"paper"`` (the paper's sizes).
        encoder: context encoder spec: ``none``, ``ssl:PATH``, ``vit-scratch``, ``resnet18[:PATH]``,
            ``resnet34[:PATH]`` or ``file:PATH`` (``macronav.models.registry``).
        freeze_encoder: keep the encoder's weights fixed (no fine-tuning).
        cache_tokens: with a frozen encoder, rollout workers store its (pooled) tokens in the replay buffer instead
            of context maps, so the learner never runs the encoder; ``None`` = on exactly when frozen.
        arch: policy trunk: ``nodemap`` (goal token, node-to-map attention) or ``paper`` (the paper's trunk).
        node_features: node feature set, ``paper`` or ``extended`` (adds the belief cost-to-go prior).
        prior_weight: initial weight of the classical prior in the actor's logits, ``β · belief_progress`` (needs
            ``extended`` features; ``PolicyConfig.prior_weight``); 0 = off, the paper's pointer.
        prior_kind: what the prior scores, ``progress`` (belief progress) or ``optimistic`` (the ``optimistic``
            planner's detour criterion; ``PolicyConfig.prior_kind``).
        token_pool: pool the encoder's token grid by this factor before the policy (``None`` = the preset's; the
            ``paper`` arch defaults to 1).
        total_steps: stop after this many environment steps.
        backend: rollout backend: ``local`` (worker processes), ``inline`` (in the learner) or ``ray``.
        workers: rollout workers (``0`` = collect in the learner process).
        envs_per_worker: environments per worker, stepped in lockstep with one batched policy call.
        steps_per_round: env steps per worker between weight broadcasts.
        learning_starts: uniform-random actions and no updates until this many transitions are stored.
        updates_per_step: gradient steps per collected env step (update-to-data ratio).
        replay_capacity: entries (observations) in the replay ring.
        eval_every: env steps between greedy validations.
        checkpoint_every: env steps between atomic checkpoints (``last.pt`` + ``replay.npz``).
        save_replay: write ``replay.npz`` with each checkpoint, so a resumed run keeps its data.
        learner_threads: torch threads of the learner process.
        device: torch device of the learner (``cpu`` or ``cuda``); rollout workers always run on the CPU.
        seed: every random stream derives from it.
        val_episodes: episodes per validation.
        env: how to build the training environment (set from ``--maps``).
        val_env: the validation environment (an episode list iterated by ``episode_index``) or ``None``.
        val_seeds: reset seeds for procedural validation without an episode list.
        policy_overrides: fields of ``PolicyConfig`` replacing the preset's.
        sac: SAC hyper-parameters (``SACConfig``); its discount, reward scale, gradient clip and encoder rate serve
            all three algorithms, its targets, rates and window shape TD3 as well.
        ppo: PPO hyper-parameters (``PPOConfig``).
        td3: TD3's own hyper-parameters (``TD3Config``).
    """

    algo: str = "sac"
    preset: str = "small"
    encoder: str = "none"
    freeze_encoder: bool = False
    cache_tokens: bool | None = None
    arch: str = "nodemap"
    node_features: str = "paper"
    prior_weight: float = 0.0
    prior_kind: str = "progress"
    token_pool: int | None = None
    total_steps: int = 100_000
    backend: str = "local"
    workers: int = 1
    envs_per_worker: int = 4
    steps_per_round: int = 64
    learning_starts: int | None = None
    updates_per_step: float | None = None
    replay_capacity: int | None = None
    eval_every: int = 5_000
    checkpoint_every: int = 2_000
    save_replay: bool = True
    learner_threads: int = 1
    device: str = "cpu"
    seed: int = 0
    val_episodes: int = 20
    env: EnvSpec = field(default_factory=lambda: EnvSpec("nav", {}))
    val_env: EnvSpec | None = None
    val_seeds: list[int] | None = None
    policy_overrides: dict[str, Any] = field(default_factory=dict)
    sac: SACConfig = field(default_factory=SACConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    td3: TD3Config = field(default_factory=TD3Config)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        schedule = SCHEDULES.get(self.preset)
        if schedule is None:
            raise ValueError(f"preset must be one of {sorted(SCHEDULES)}, got {self.preset!r}")
        for name, value in schedule["train"].items():
            if getattr(self, name) is None:
                setattr(self, name, value)
        if self.cache_tokens is None:
            self.cache_tokens = bool(self.freeze_encoder and self.encoder != "none")
        if self.token_pool is None:
            self.token_pool = 1 if self.arch == "paper" else schedule["token_pool"]
        require_at_least(self, ("total_steps", "envs_per_worker", "steps_per_round", "replay_capacity",
                                "learner_threads", "token_pool"), 1)
        require_at_least(self, ("workers", "learning_starts", "eval_every", "checkpoint_every", "val_episodes",
                                "updates_per_step"), 0)
        if self.backend not in ("local", "inline", "ray"):
            raise ValueError(f"backend must be 'local', 'inline' or 'ray', got {self.backend!r}")
        if self.prior_weight and self.node_features != "extended":
            raise ValueError(f"prior_weight {self.prior_weight} needs node_features 'extended' (the prior is the "
                             f"belief_progress feature), got {self.node_features!r}")
        if self.prior_kind not in PRIOR_KINDS:
            raise ValueError(f"prior_kind must be one of {PRIOR_KINDS}, got {self.prior_kind!r}")
        if self.sac.prior_kl and not self.prior_weight:
            raise ValueError(f"prior_kl {self.sac.prior_kl} needs prior_weight > 0 (it is the KL to the prior)")
        if self.sac.oracle_imitation and (self.algo != "sac" or self.env.kind != "nav"):
            raise ValueError(f"oracle_imitation is a SAC actor term on NavEnv's ground truth (algo 'sac' and env "
                             f"kind 'nav'), got algo {self.algo!r} and env kind {self.env.kind!r}")
        if self.sac.oracle_imitation and not (self.prior_weight and self.prior_kind == "optimistic"):
            raise ValueError("oracle_imitation needs prior_weight > 0 and prior_kind 'optimistic' (its teacher is the "
                             f"optimistic prior on the ground truth), got prior_weight {self.prior_weight} and "
                             f"prior_kind {self.prior_kind!r}")
        if self.sac.privileged_critic and (self.algo == "ppo" or self.env.kind != "nav"):
            raise ValueError(f"privileged_critic needs a Q critic (algo sac or td3, got {self.algo!r}) and NavEnv's "
                             f"ground truth (env kind 'nav', got {self.env.kind!r})")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        data = dict(data)
        for old in ("arch", "token_pool", "envs_per_worker"):  # runs from before these fields: the old behaviour
            data.setdefault(old, {"arch": "paper", "token_pool": 1, "envs_per_worker": 1}[old])
        data["env"] = EnvSpec(**data["env"])
        data["val_env"] = EnvSpec(**data["val_env"]) if data.get("val_env") else None
        data["sac"] = SACConfig.from_dict(data["sac"])
        data["ppo"] = PPOConfig(**data.get("ppo", {}))  # runs from before PPO and TD3: their defaults
        data["td3"] = TD3Config(**data.get("td3", {}))
        return cls(**data)


def policy_checkpoint(policy: PolicyModel, config: TrainConfig, extra: dict[str, Any],
                      learner: SACLearner | None = None) -> dict[str, Any]:
    """The policy-only checkpoint dict that :func:`macronav.rl.agent.load_policy` reads. With ``learner``, the
    first critic rides along (``critic``: its Q head on the policy's trunk, or its own network) so that diagnostics
    can compare Q values with returns; acting never reads it."""
    label = policy.branch.label if policy.branch is not None else "none (no context encoder)"
    critic = None
    if learner is not None and hasattr(learner, "critic1"):  # PPO has no Q critic
        critic = {"shared_trunk": learner.shared, "state": learner.critic1.state_dict(),
                  "privileged": learner.config.privileged_critic}
    return {
        "critic": critic,
        "gamma": config.sac.gamma,
        "reward_scale": config.sac.reward_scale,
        "format": CHECKPOINT_FORMAT,
        "kind": "policy",
        "model": policy.metadata(),
        "policy_state": policy.state_dict(),
        "env": {"kind": config.env.kind, "config": config.env.config},
        "encoder_label": label,
        "train_config": config.to_dict(),
        **extra,
    }


def make_learner(policy: PolicyModel, config: TrainConfig) -> SACLearner | TD3Learner | PPOLearner:
    """The learner of ``config.algo`` for ``policy``."""
    if config.algo == "ppo":
        return PPOLearner(policy, config.sac, config.ppo, device=config.device, seed=config.seed)
    if config.algo == "td3":
        return TD3Learner(policy, config.sac, config.td3, device=config.device, seed=config.seed)
    return SACLearner(policy, config.sac, device=config.device)


def probe_env(spec: EnvSpec) -> dict[str, Any]:
    """Observation sizes of an environment: node feature count, K_max, context side."""
    env = spec.make()
    obs, _ = env.reset(seed=0)
    close = getattr(env, "close", None)
    if close:
        close()
    return {
        "node_features": int(np.shape(obs["nodes"])[1]),
        "max_nodes": int(np.shape(obs["nodes"])[0]),
        "context_size": int(np.shape(obs["context"])[-1]),
        "goal_features": int(np.shape(obs["goal"])[0]) if "goal" in obs else 0,
    }


def prior_step_scale(spec: EnvSpec) -> float:
    """``PolicyConfig.prior_step_scale`` of a NavEnv: context-frame units over ``belief_progress`` units, i.e.
    ``(context_window_m / 2) / (2 local_radius_m)``; 0 for other environments."""
    if spec.kind != "nav":
        return 0.0
    from macronav.envs import NavConfig  # noqa: PLC0415

    nav = NavConfig.from_dict(spec.config)
    return (nav.context_window_m / 2.0) / (2.0 * nav.local_radius_m)


def build_policy(config: TrainConfig, sizes: dict[str, Any]) -> PolicyModel:
    overrides = {"arch": config.arch, "token_pool": config.token_pool, "prior_weight": config.prior_weight,
                 "prior_kind": config.prior_kind, "prior_step_scale": prior_step_scale(config.env),
                 **config.policy_overrides}
    pc = policy_config(config.preset, **overrides)
    branch = build_context_branch(
        config.encoder, preset=config.preset, context_size=sizes["context_size"], freeze=config.freeze_encoder
    )
    return PolicyModel(pc, sizes["node_features"], sizes["max_nodes"], sizes["context_size"], branch)


def greedy_validation(
    policy: PolicyModel, spec: EnvSpec, episodes: int, seeds: list[int] | None = None
) -> dict[str, float]:
    """Greedy (argmax) rollouts on ``episodes`` episodes of the validation list, spread evenly over it (lists are
    ordered by level), or on ``reset(seed=seeds[i])``: SR, SPL, mean return and steps."""
    from macronav.rl.agent import ModelPolicy  # noqa: PLC0415  (agent reads this module's checkpoint format)

    env = spec.make()
    indices = list(range(episodes))
    list_path = spec.config.get("episodes") if spec.kind == "nav" else None
    if seeds is None and list_path:
        from macronav.maps.episodes import load_episodes

        total = len(load_episodes(list_path))
        indices = sorted({int(round(x)) for x in np.linspace(0, total - 1, min(episodes, total))})
    actor = ModelPolicy(policy, name="validation", greedy=True)
    policy.eval()
    successes, spls, returns, lengths = [], [], [], []
    for i in indices:
        if seeds is not None:
            seed, options = int(seeds[i % len(seeds)]), None
        else:
            seed, options = i, {"episode_index": i}  # seeded: the same candidates every time
        result, total = run_episode(env, actor, seed=seed, options=options)
        successes.append(result.success)
        spls.append(result.spl)
        returns.append(total)
        lengths.append(result.steps)
    policy.train()
    return {
        "sr": float(np.mean(successes)),
        "spl": float(np.mean(spls)),
        "return": float(np.mean(returns)),
        "steps": float(np.mean(lengths)),
        "episodes": len(indices),
    }


ROUND_FIELDS = (
    "env_steps", "updates", "episodes", "wall_s", "round_s", "env_steps_per_s", "updates_per_s", "avg_env_steps_per_s",
    "avg_updates_per_s", "worker_env_s", "worker_policy_s", "update_s", "train_sr", "train_spl", "train_return",
    "train_length", "critic_loss", "actor_loss", "alpha_loss", "alpha", "entropy", "target_entropy", "q_mean",
    "replay_transitions", "worker_restarts", "load_avg_1m", "critic_grad_norm", "critic_clip_fraction", "q_return_corr",
    "approx_kl", "clip_fraction", "prior_kl", "prior_weight", "oracle_ce", "oracle_agreement",
)
QR_EPISODES = 8  # successful episodes the Q-return correlation is measured on
QR_EVERY_ROUNDS = 10


def discounted_returns(rewards: np.ndarray, gamma: float, scale: float = 1.0) -> np.ndarray:
    """``G_t = Σ_k γ^k c r_{t+k}`` to the end of a complete episode: float64 (T,) for rewards (T,)."""
    out = np.zeros(len(rewards))
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = scale * float(rewards[t]) + gamma * g
        out[t] = g
    return out


def correlation(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation of two equally long samples; NaN with fewer than 3 points or a constant sample."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if len(x) < 3 or x.std() == 0 or y.std() == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


@torch.no_grad()
def q_return_correlation(learner: SACLearner, episodes: list[Any]) -> float:
    """Pearson correlation of ``Q1(s_t, a_t)`` with the scaled discounted return ``Σ_k γ^k c r_{t+k}`` over every
    step of the given complete (successful, so the return is exact) episodes; NaN when undefined. Each episode is
    unrolled from a zero LSTM state, as in acting."""
    cfg = learner.config
    qs, returns = [], []
    for ep in episodes:
        obs = obs_to_tensors({k: np.asarray(v)[None] for k, v in ep.observations.items()}, learner.device)
        q = learner.q1(obs)
        actions = torch.as_tensor(ep.actions, device=learner.device)
        qs.append(q[0, :-1].gather(-1, actions[:, None])[:, 0].cpu().numpy())
        returns.append(discounted_returns(ep.rewards, cfg.gamma, cfg.reward_scale))
    return correlation(np.concatenate(qs), np.concatenate(returns))


VAL_FIELDS = ("env_steps", "updates", "wall_s", "sr", "spl", "return", "steps", "episodes", "best")


def truncate_csv(path: Path, max_env_steps: int) -> None:
    """Drop the rows of a run log whose ``env_steps`` exceed ``max_env_steps`` (atomic rewrite)."""
    if not path.is_file():
        return
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or "env_steps" not in rows[0]:
        return
    col = rows[0].index("env_steps")
    kept = [rows[0]] + [r for r in rows[1:] if r and float(r[col]) <= max_env_steps]
    if len(kept) == len(rows):
        return
    with atomic_write(path, "w", newline="") as fh:
        csv.writer(fh).writerows(kept)


class CsvLog:
    """Append-only CSV with a fixed header (kept across resumes)."""

    def __init__(self, path: Path, fields: tuple[str, ...]) -> None:
        new = not path.exists() or path.stat().st_size == 0
        if not new:  # a resumed run keeps the header it started with (columns may differ between versions)
            with open(path, newline="") as fh:
                fields = tuple(next(csv.reader(fh)))
        self.fields = fields
        self.fh = open(path, "a", newline="")
        self.writer = csv.DictWriter(self.fh, fieldnames=fields, extrasaction="ignore")
        if new:
            self.writer.writeheader()

    def write(self, row: dict[str, Any]) -> None:
        self.writer.writerow({k: row.get(k, "") for k in self.fields})
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


class Trainer:
    """Owns learner, replay, backend and logs for one run folder."""

    def __init__(
        self, config: TrainConfig, out: str | Path, *, resume: bool = False, progress: bool = True,
        new_validation: tuple[EnvSpec | None, list[int] | None] | None = None,
        resume_overrides: set[str] | None = None,
    ) -> None:
        """``new_validation``: on resume, replace the stored validation environment and seeds (the best result so
        far is forgotten, since it was measured on other episodes). ``resume_overrides``: the run-time fields of
        ``config`` that replace the stored run's on resume (default: the budget and the rollout/learner knobs)."""
        self.out = Path(out)
        self.progress = progress
        last = self.out / "last.pt"
        if last.exists() and not resume:
            raise FileExistsError(f"{self.out} already holds a run (last.pt); pass --resume or choose another --out")
        state = None
        if resume:
            if not last.exists():
                raise FileNotFoundError(f"--resume: no {last}")
            try:  # weights-only, a regular file, bounded in size: never unpickle code
                state = read_checkpoint(last)
            except ValueError as exc:
                raise ValueError(f"--resume: {exc}") from None
            if state.get("format") != CHECKPOINT_FORMAT or state.get("kind") != "train-state":  # a dict already
                raise ValueError(f"{last}: not a {CHECKPOINT_FORMAT} training state")
            stored = TrainConfig.from_dict(state["train_config"])
            # The stored run defines the model and environment; only the step budget and run-time knobs may change.
            names = resume_overrides if resume_overrides is not None else (
                "total_steps", "backend", "workers", "learner_threads", "eval_every", "checkpoint_every")
            for name in names:
                setattr(stored, name, getattr(config, name))
            config = stored
            if new_validation is not None:
                config.val_env, config.val_seeds = new_validation
        self.config = config
        self.out.mkdir(parents=True, exist_ok=True)
        # one process per folder from here on: a second run would interleave checkpoints, logs and replay files
        self._lock = RunLock(self.out)
        torch.set_num_threads(max(1, config.learner_threads))
        torch.manual_seed(config.seed)
        sizes = probe_env(config.env)
        if state is not None:
            from macronav.rl.agent import check_architecture  # noqa: PLC0415 (agent reads this module's format)

            learner_state = state.get("learner")
            if not isinstance(learner_state, dict):
                raise ValueError(f"--resume: {last} has no learner state")
            # the metadata must describe exactly the stored weights before anything is built from it
            check_architecture(state["model"], learner_state.get("policy"), last)
            policy = PolicyModel.from_metadata(state["model"])
        else:
            policy = build_policy(config, sizes)
        self.learner = make_learner(policy, config)
        obs_shapes = {
            "nodes": (sizes["max_nodes"], sizes["node_features"]),
            "node_mask": (sizes["max_nodes"],),
            "action_mask": (sizes["max_nodes"],),
            "adjacency": (sizes["max_nodes"], sizes["max_nodes"]),
            "robot_index": (),
        }
        if "goal" in policy.observation_fields:
            obs_shapes["goal"] = (sizes["goal_features"],)
        if config.sac.needs_privileged:
            obs_shapes["privileged"] = (sizes["max_nodes"], len(PRIVILEGED_FEATURES))
        if config.cache_tokens:
            if not (policy.branch is not None and policy.branch.frozen):
                raise ValueError("cache_tokens needs a frozen context encoder (--freeze-encoder)")
            probe = policy.single_tokens(np.zeros((1, sizes["context_size"], sizes["context_size"]), np.float32))
            obs_shapes["context_tokens"] = tuple(probe.shape)
        elif policy.uses_context:
            obs_shapes["context"] = (1, sizes["context_size"], sizes["context_size"])
        # PPO is on-policy: its rollouts are used once and never stored
        self.replay = SequenceReplay(config.replay_capacity, obs_shapes, seed=config.seed) if config.algo != "ppo" else None
        self.backend = None
        self._worker_states = None  # rollout workers' state from the resumed checkpoint
        self.env_steps = 0
        self.episodes = 0
        self.best = (-1.0, -1.0)
        self.last_eval_step = 0
        self.last_ckpt_step = 0
        self.session = 0
        if state is not None:
            self.learner.load_state_dict(state["learner"])
            self.env_steps = int(state["env_steps"])
            self.episodes = int(state["episodes"])
            self.best = tuple(state["best"]) if new_validation is None else (-1.0, -1.0)
            self.last_eval_step = int(state["last_eval_step"])
            self.last_ckpt_step = self.env_steps
            self.session = int(state.get("session", 0)) + 1
            replay_path = self.out / "replay.npz"
            if replay_path.exists() and self.replay is not None:
                self.replay.load(replay_path, expect_token=state.get("replay_token"))
                if state.get("replay_rng"):  # the sampling stream continues where it stopped
                    self.replay.rng.bit_generator.state = json.loads(state["replay_rng"])
                else:
                    self.replay.rng = np.random.default_rng([config.seed, self.session])
            self._worker_states = state.get("workers")
            torch.set_rng_state(state["torch_rng"])
            for name in ("train.csv", "validation.csv"):  # rows written after the checkpoint are redone now
                truncate_csv(self.out / name, self.env_steps)
        atomic_write_text(self.out / "config.json", json.dumps(config.to_dict(), indent=2, default=str))
        with open(self.out / "commands.txt", "a") as fh:
            fh.write(f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} session {self.session}: "
                     f"macronav {' '.join(sys.argv[1:])}\n")

    # ------------------------------------------------------------------ checkpoints
    def save(self) -> None:
        cfg = self.config
        state = {
            "format": CHECKPOINT_FORMAT,
            "kind": "train-state",
            "model": self.learner.policy.metadata(),
            "learner": self.learner.state_dict(),
            "train_config": cfg.to_dict(),
            "env": {"kind": cfg.env.kind, "config": cfg.env.config},
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "best": list(self.best),
            "last_eval_step": self.last_eval_step,
            "session": self.session,
            "torch_rng": torch.get_rng_state(),
        }
        if self.backend is not None and hasattr(self.backend, "worker_states"):
            workers = self.backend.worker_states()
            if workers is not None:
                state["workers"] = workers
        if cfg.save_replay and self.replay is not None:
            state["replay_rng"] = json.dumps(self.replay.rng.bit_generator.state)
            # last.pt names the replay file written with it, so a resume never pairs a state with other data
            state["replay_token"] = f"{self.env_steps}-{os.getpid()}-{time.time_ns()}"
            self.replay.save(self.out / "replay.npz", token=state["replay_token"])
        atomic_torch_save(state, self.out / "last.pt")
        self.last_ckpt_step = self.env_steps

    def save_policy(self, name: str, extra: dict[str, Any]) -> None:
        extra = {"env_steps": self.env_steps, "updates": self.learner.updates, **extra}
        atomic_torch_save(policy_checkpoint(self.learner.policy, self.config, extra, self.learner), self.out / name)

    # ------------------------------------------------------------------ loop
    def validate(self, writer, val_log: CsvLog, wall: float) -> dict[str, float] | None:
        cfg = self.config
        if cfg.val_env is None or cfg.val_episodes <= 0:
            return None
        result = greedy_validation(self.learner.policy, cfg.val_env, cfg.val_episodes, cfg.val_seeds)
        key = (result["sr"], result["spl"])
        improved = key > self.best
        if improved:
            self.best = key
            self.save_policy("best.pt", {"validation": result})
        for name in ("sr", "spl", "return", "steps"):
            writer.add_scalar(f"validation/{name.upper() if name in ('sr', 'spl') else name}", result[name], self.env_steps)
        val_log.write({**result, "env_steps": self.env_steps, "updates": self.learner.updates, "wall_s": wall,
                       "best": int(improved)})
        self.last_eval_step = self.env_steps
        return result

    def run(self) -> dict[str, Any]:
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        cfg, sac = self.config, self.config.sac
        self._lock.acquire()  # held since __init__; again if an earlier run() released it
        writer = SummaryWriter(str(self.out / "tb"))
        round_log = CsvLog(self.out / "train.csv", ROUND_FIELDS)
        val_log = CsvLog(self.out / "validation.csv", VAL_FIELDS)
        rollout_env = cfg.env  # the ground truth (asymmetric critic, oracle teacher) is computed in the rollouts only
        if sac.needs_privileged:
            rollout_env = EnvSpec(cfg.env.kind, {**cfg.env.config, "privileged_features": True})
        backend = make_backend(cfg.backend, rollout_env, self.learner.policy.metadata(), cfg.seed * 1000 + self.session,
                               cfg.workers, cfg.cache_tokens, cfg.envs_per_worker)
        self.backend = backend
        if self._worker_states is not None:  # continue the stored run's episodes and random streams
            backend.load_worker_states(self._worker_states, self.learner.policy.numpy_weights())
            self._worker_states = None
        on_policy = cfg.algo == "ppo"
        action_noise = cfg.td3.action_noise if cfg.algo == "td3" else 0.0
        bar = tqdm(total=cfg.total_steps, initial=min(self.env_steps, cfg.total_steps), unit="step",
                   disable=not self.progress, dynamic_ncols=True)
        start_wall = time.perf_counter()
        start_steps, start_updates = self.env_steps, self.learner.updates
        recent: list[Any] = []
        successes: list[Any] = []  # the last successful episodes, whole, for the Q-return correlation
        grad_norms: list[float] = []
        clipped: list[float] = []
        rounds = 0
        last_stats: dict[str, float] = {}
        summary: dict[str, Any] = {}
        try:
            while self.env_steps < cfg.total_steps:
                round_start = time.perf_counter()
                warmup = self.env_steps < cfg.learning_starts and not on_policy
                if on_policy:  # collect a rollout, update on it for several epochs, discard it
                    results, update_s, n_updates, last_stats = self._ppo_round(backend)
                    grad_norms.append(last_stats.get("grad_norm", float("nan")))
                else:
                    backend.start_round(self.learner.policy.numpy_weights(), cfg.steps_per_round, warmup,
                                        action_noise=action_noise)
                    # Gradient steps owed for the data collected so far, done while the workers collect.
                    update_s, n_updates = 0.0, 0
                    if not warmup and len(self.replay) > 0:
                        owed = cfg.updates_per_step * (self.env_steps - cfg.learning_starts)
                        n_updates = max(0, int(owed) - self.learner.updates)
                        t0 = time.perf_counter()
                        for _ in range(n_updates):
                            batch = self.replay.sample(sac.batch_size, sac.seq_len, sac.burn_in, sac.n_step)
                            last_stats = self.learner.update(batch)
                            grad_norms.append(last_stats["grad_norm_critic"])
                            clipped.append(last_stats["critic_clipped"])
                        update_s = time.perf_counter() - t0
                    results = backend.finish_round()
                for r in results:
                    for ep in r.episodes:
                        if self.replay is not None:
                            self.replay.add_episode(ep.observations, ep.actions, ep.rewards, ep.terminated)
                        recent.append(self._episode_summary(ep))
                        if ep.success:
                            successes = (successes + [ep])[-QR_EPISODES:]
                    self.env_steps += r.steps
                self.episodes += sum(len(r.episodes) for r in results)
                recent = recent[-100:]
                round_s = time.perf_counter() - round_start
                wall = time.perf_counter() - start_wall
                steps_now = sum(r.steps for r in results)
                row = {
                    "env_steps": self.env_steps,
                    "updates": self.learner.updates,
                    "episodes": self.episodes,
                    "wall_s": round(wall, 3),
                    "round_s": round(round_s, 4),
                    "env_steps_per_s": steps_now / round_s,
                    "updates_per_s": n_updates / round_s,
                    "avg_env_steps_per_s": (self.env_steps - start_steps) / wall,
                    "avg_updates_per_s": (self.learner.updates - start_updates) / wall,
                    "worker_env_s": sum(r.env_seconds for r in results),
                    "worker_policy_s": sum(r.policy_seconds for r in results),
                    "update_s": update_s,
                    "replay_transitions": len(self.replay) if self.replay is not None else 0,
                    "worker_restarts": backend.restarts,
                    "load_avg_1m": os.getloadavg()[0],  # machine load: the 2 cores are shared
                }
                if recent:
                    row.update(self._train_metrics(recent))
                if last_stats:  # PPO: critic = value loss, q_mean = mean value; TD3 has no temperature
                    row.update(critic_loss=last_stats["critic"], actor_loss=last_stats["actor"],
                               alpha_loss=last_stats.get("alpha_loss"), alpha=last_stats.get("alpha"),
                               entropy=last_stats.get("entropy"), target_entropy=last_stats.get("target_entropy"),
                               q_mean=last_stats.get("q_mean", last_stats.get("value_mean")),
                               approx_kl=last_stats.get("approx_kl"), clip_fraction=last_stats.get("clip_fraction"),
                               prior_kl=last_stats.get("prior_kl"), prior_weight=last_stats.get("prior_weight"),
                               oracle_ce=last_stats.get("oracle_ce"),
                               oracle_agreement=last_stats.get("oracle_agreement"))
                if grad_norms:
                    row.update(critic_grad_norm=float(np.mean(grad_norms)),
                               critic_clip_fraction=float(np.mean(clipped)) if clipped else None)
                    grad_norms, clipped = [], []
                rounds += 1
                if last_stats and successes and rounds % QR_EVERY_ROUNDS == 0 and not on_policy:
                    row["q_return_corr"] = q_return_correlation(self.learner, successes)
                round_log.write(row)
                self._tensorboard(writer, row)
                bar.update(min(steps_now, max(0, cfg.total_steps - bar.n)))
                bar.set_postfix(sr=f"{row.get('train_sr', 0):.2f}", sps=f"{row['avg_env_steps_per_s']:.1f}",
                                ups=f"{row['avg_updates_per_s']:.2f}", refresh=False)
                summary = row
                if cfg.eval_every > 0 and self.env_steps - self.last_eval_step >= cfg.eval_every and not warmup:
                    result = self.validate(writer, val_log, wall)
                    if result is not None:
                        bar.write(f"[validation @ {self.env_steps} steps] SR {result['sr']:.3f} SPL {result['spl']:.3f}")
                if self.env_steps - self.last_ckpt_step >= cfg.checkpoint_every:
                    self.save()
            # final validation, checkpoints
            wall = time.perf_counter() - start_wall
            if cfg.val_env is not None and self.last_eval_step < self.env_steps:
                self.validate(writer, val_log, wall)
            self.save()
            self.save_policy("final.pt", {})
        finally:
            backend.close()
            bar.close()
            writer.close()
            round_log.close()
            val_log.close()
            self._lock.release()
        summary["best_validation"] = {"sr": self.best[0], "spl": self.best[1]} if self.best[0] >= 0 else None
        return summary

    def _ppo_round(self, backend) -> tuple[list[RoundResult], float, int, dict[str, float]]:
        """One PPO rollout (``rollout_steps`` per worker, with segments) and its update: the results, the update's
        seconds, its gradient steps and statistics."""
        backend.start_round(self.learner.policy.numpy_weights(), self.config.ppo.rollout_steps, False, segments=True)
        results = backend.finish_round()
        segments = [s for r in results for s in r.segments if s.length > 0]
        if not segments:  # every worker died this round
            return results, 0.0, 0, {}
        t0 = time.perf_counter()
        before = self.learner.updates
        fields = tuple(segments[0].observations)
        stats = self.learner.update_rollout(segments, fields)
        return results, time.perf_counter() - t0, self.learner.updates - before, stats

    @staticmethod
    def _episode_summary(ep: Any) -> tuple[float, float, float, float]:
        """(success, SPL term or NaN, return, length) of a training episode; the observations are not kept."""
        spl = float("nan")
        if math.isfinite(ep.optimal_length) and ep.optimal_length > 0 and ep.path_length >= 0:
            spl = spl_term(ep.success, ep.optimal_length, ep.path_length)
        return float(ep.success), spl, ep.episode_return, float(ep.length)

    @staticmethod
    def _train_metrics(episodes: list[tuple[float, float, float, float]]) -> dict[str, float]:
        """Means over the last training episodes (stochastic policy): SR, SPL, return, length."""
        table = np.asarray(episodes, np.float64)
        spls = table[:, 1][np.isfinite(table[:, 1])]
        return {
            "train_sr": float(table[:, 0].mean()),
            "train_spl": float(spls.mean()) if len(spls) else float("nan"),
            "train_return": float(table[:, 2].mean()),
            "train_length": float(table[:, 3].mean()),
        }

    def _tensorboard(self, writer, row: dict[str, Any]) -> None:
        step = self.env_steps
        for key, tag in (("critic_loss", "losses/critic"), ("actor_loss", "losses/actor"), ("alpha_loss", "losses/alpha"),
                         ("approx_kl", "losses/approx_kl"), ("clip_fraction", "losses/clip_fraction"),
                         ("q_mean", "losses/q_mean"), ("critic_grad_norm", "losses/critic_grad_norm"),
                         ("critic_clip_fraction", "losses/critic_clip_fraction"), ("q_return_corr", "charts/q_return_corr"),
                         ("alpha", "charts/alpha"), ("entropy", "charts/entropy"), ("prior_kl", "losses/prior_kl"),
                         ("prior_weight", "charts/prior_weight"), ("oracle_ce", "losses/oracle_ce"),
                         ("oracle_agreement", "charts/oracle_agreement"),
                         ("target_entropy", "charts/target_entropy"), ("train_sr", "charts/SR"),
                         ("train_spl", "charts/SPL"), ("train_return", "charts/episode_return"),
                         ("train_length", "charts/episode_length"), ("env_steps_per_s", "charts/env_steps_per_s"),
                         ("updates_per_s", "charts/updates_per_s"), ("avg_env_steps_per_s", "charts/avg_env_steps_per_s"),
                         ("avg_updates_per_s", "charts/avg_updates_per_s"), ("worker_restarts", "charts/worker_restarts")):
            value = row.get(key)
            if value is not None and value == value:  # skip missing and NaN
                writer.add_scalar(tag, float(value), step)
