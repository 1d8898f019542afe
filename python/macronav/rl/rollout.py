"""Rollout workers and the backends that run them.

A :class:`RolloutWorker` owns one environment and a CPU copy of the policy. Each *round* the learner broadcasts the
current policy weights and every worker runs ``steps`` environment steps, sampling actions from the policy (or
uniformly among valid actions during warm-up). Episodes continue across rounds (the LSTM state too); a round returns
the episodes that *finished* in it, whole, so the replay buffer only ever sees complete episodes.

Backends:
- ``inline``: the worker runs in the learner's process (``--workers 0``; tests, debugging).
- ``local`` (default): worker processes (``multiprocessing`` spawn) talking over pipes; collection runs while the
  learner does its gradient steps.
- ``ray``: the same worker class as Ray actors (``--backend ray``); weights go through the object store once per round.

A worker process / actor that dies is replaced by a fresh one (its unfinished episode is lost) and training goes on.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from macronav.models.policy import masked_probs_and_log_probs
from macronav.rl.sac import PolicyModel, obs_to_tensors, stack_observations


@dataclass
class EnvSpec:
    """How to build an environment in any process: ``kind`` ``"nav"`` (``macronav.envs.NavEnv``) or ``"toy"``
    (:class:`macronav.rl.toy_env.ToyNavEnv`), and the config as a plain dict."""

    kind: str
    config: dict[str, Any] = field(default_factory=dict)

    def make(self):
        if self.kind == "nav":
            from macronav.envs import NavConfig, NavEnv

            return NavEnv(NavConfig.from_dict(self.config))
        if self.kind == "toy":
            from macronav.rl.toy_env import ToyNavConfig, ToyNavEnv

            return ToyNavEnv(ToyNavConfig.from_dict(self.config))
        raise ValueError(f"EnvSpec.kind must be 'nav' or 'toy', got {self.kind!r}")


@dataclass
class EpisodeRecord:
    """One finished episode: observations (T+1 entries per field), actions, rewards (T,), how it ended, metrics."""

    observations: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool
    success: bool
    path_length: float
    optimal_length: float
    level: str | None
    worker_id: int

    @property
    def length(self) -> int:
        return int(len(self.actions))

    @property
    def episode_return(self) -> float:
        return float(self.rewards.sum())


@dataclass
class RoundResult:
    """What one worker returns for a round."""

    worker_id: int
    episodes: list[EpisodeRecord]
    steps: int
    env_seconds: float
    policy_seconds: float
    wall_seconds: float
    stage_seconds: dict[str, float]


class RolloutWorker:
    """``num_envs`` environments + one CPU copy of the policy; see the module docstring.

    model_meta: ``PolicyModel.metadata()``. seed_key: tuple mixed into the episode-seed stream, e.g.
    ``(seed, worker_id, generation)``, so restarted or resumed workers never repeat a stream. cache_tokens: store the
    (frozen) encoder's tokens of every observation instead of its context map, so the learner never runs the encoder.
    The environments advance in lockstep: one batched policy call (and one batched encoder call) per step of all of
    them, which amortises the per-call overhead of small networks.
    """

    def __init__(
        self, env_spec: EnvSpec, model_meta: dict[str, Any], worker_id: int, seed_key: tuple[int, ...],
        cache_tokens: bool = False, num_envs: int = 1,
    ) -> None:
        torch.set_num_threads(1)
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.worker_id = worker_id
        self.envs = [env_spec.make() for _ in range(num_envs)]
        self.model = PolicyModel.from_metadata(model_meta)
        self.model.eval()
        if cache_tokens and not (self.model.branch is not None and self.model.branch.frozen):
            raise ValueError("cache_tokens needs a frozen context encoder")
        self.cache_tokens = cache_tokens
        fields = self.model.observation_fields
        self.fields = tuple("context_tokens" if f == "context" and cache_tokens else f for f in fields)
        self.model_fields = fields if not cache_tokens else self.fields
        seq = np.random.SeedSequence(list(seed_key))
        self.rng = np.random.default_rng(seq)
        self.torch_gen = torch.Generator().manual_seed(int(seq.generate_state(1)[0]))
        d = self.model.policy_config.embed_dim
        self._h = torch.zeros(1, num_envs, d)
        self._c = torch.zeros(1, num_envs, d)
        self._obs: list[dict[str, Any] | None] = [None] * num_envs
        self._episodes: list[dict[str, list]] = [{} for _ in range(num_envs)]

    def _start_episode(self, i: int) -> None:
        obs, _ = self.envs[i].reset(seed=int(self.rng.integers(0, 2**31 - 1)))
        if self.cache_tokens:
            obs = {**obs, "context_tokens": self.model.single_tokens(obs["context"])}
        self._obs[i] = obs
        self._h[:, i] = 0.0
        self._c[:, i] = 0.0
        self._episodes[i] = {"observations": [obs], "actions": [], "rewards": []}

    @torch.no_grad()
    def _act(self, sample: bool) -> list[int]:
        """One batched policy step over all environments (LSTM states advance)."""
        batch = obs_to_tensors({k: np.stack([np.asarray(o[k]) for o in self._obs])[:, None] for k in self.model_fields})
        logits, (self._h, self._c) = self.model(batch, (self._h, self._c))
        mask = batch["action_mask"][:, 0]
        if not sample:
            return [int(a) for a in logits[:, 0].masked_fill(~mask, float("-inf")).argmax(-1)]
        probs, _ = masked_probs_and_log_probs(logits[:, 0], mask)
        return [int(a) for a in torch.multinomial(probs, 1, generator=self.torch_gen)[:, 0]]

    def collect(self, weights: dict[str, np.ndarray] | None, steps: int, random_actions: bool) -> RoundResult:
        """Load ``weights`` (if given) and run ``steps`` env steps in all (rounded up to a multiple of the number of
        environments); return the episodes finished meanwhile."""
        start = time.perf_counter()
        if weights is not None:
            self.model.load_numpy_weights(weights)
        n = len(self.envs)
        episodes: list[EpisodeRecord] = []
        env_s = policy_s = 0.0
        stages: dict[str, float] = {}
        rounds = -(-steps // n)
        for _ in range(rounds):
            t0 = time.perf_counter()
            for i in range(n):
                if self._obs[i] is None:
                    self._start_episode(i)
            t1 = time.perf_counter()
            env_s += t1 - t0
            if random_actions:
                actions = [int(self.rng.choice(np.flatnonzero(np.asarray(o["action_mask"])))) for o in self._obs]
            else:
                actions = self._act(sample=True)
            policy_s += time.perf_counter() - t1
            for i, (env, action) in enumerate(zip(self.envs, actions)):
                t2 = time.perf_counter()
                obs, reward, terminated, truncated, info = env.step(action)
                t3 = time.perf_counter()
                env_s += t3 - t2
                if self.cache_tokens:
                    obs = {**obs, "context_tokens": self.model.single_tokens(obs["context"])}
                    policy_s += time.perf_counter() - t3
                for stage, seconds in (info.get("timings") or {}).items():
                    stages[stage] = stages.get(stage, 0.0) + float(seconds)
                record = self._episodes[i]
                record["actions"].append(action)
                record["rewards"].append(float(reward))
                record["observations"].append(obs)
                self._obs[i] = obs
                if terminated or truncated:
                    episodes.append(
                        EpisodeRecord(
                            observations=stack_observations(record["observations"], self.fields),
                            actions=np.asarray(record["actions"], np.int64),
                            rewards=np.asarray(record["rewards"], np.float32),
                            terminated=bool(terminated),  # success wins over a simultaneous time-out
                            truncated=bool(truncated and not terminated),
                            success=bool(info.get("is_success", terminated)),
                            path_length=float(info.get("path_length", float("nan"))),
                            optimal_length=float(info.get("optimal_length", float("nan"))),
                            level=info.get("level"),
                            worker_id=self.worker_id,
                        )
                    )
                    self._obs[i] = None
        return RoundResult(self.worker_id, episodes, rounds * n, env_s, policy_s, time.perf_counter() - start, stages)


# ---------------------------------------------------------------------------------------------------------------


class InlineBackend:
    """Runs one worker in this process, synchronously in :meth:`finish_round`."""

    name = "inline"

    def __init__(
        self, env_spec: EnvSpec, model_meta: dict[str, Any], seed: int, num_workers: int = 1, cache_tokens: bool = False,
        num_envs: int = 1,
    ) -> None:
        self.workers = [
            RolloutWorker(env_spec, model_meta, i, (seed, i, 0), cache_tokens, num_envs) for i in range(max(1, num_workers))
        ]
        self.restarts = 0
        self._pending: tuple[Any, int, bool] | None = None

    def start_round(self, weights: dict[str, np.ndarray], steps: int, random_actions: bool) -> None:
        self._pending = (weights, steps, random_actions)

    def finish_round(self) -> list[RoundResult]:
        weights, steps, random_actions = self._pending
        self._pending = None
        return [w.collect(weights, steps, random_actions) for w in self.workers]

    def close(self) -> None:
        pass


def _worker_process(conn, env_spec: EnvSpec, model_meta: dict[str, Any], worker_id: int, seed_key, cache_tokens,
                    num_envs) -> None:
    try:
        worker = RolloutWorker(env_spec, model_meta, worker_id, seed_key, cache_tokens, num_envs)
    except Exception:  # report construction errors instead of dying silently
        conn.send(("error", traceback.format_exc()))
        return
    conn.send(("ready", None))
    while True:
        try:
            command, payload = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):  # the learner went away
            return
        if command == "close":
            return
        try:
            conn.send(("ok", worker.collect(*payload)))
        except Exception:
            conn.send(("error", traceback.format_exc()))


class LocalBackend:
    """Worker processes over pipes. A worker that dies (killed, crashed interpreter) is restarted; a Python error
    inside a worker is re-raised here, since restarting would only repeat it. ``max_restarts`` bounds restarts."""

    name = "local"

    def __init__(
        self, env_spec: EnvSpec, model_meta: dict[str, Any], seed: int, num_workers: int, max_restarts: int = 100,
        start_timeout: float = 300.0, cache_tokens: bool = False, num_envs: int = 1, round_timeout: float = 3600.0,
    ) -> None:
        self.cache_tokens = cache_tokens
        self.num_envs = num_envs
        self.round_timeout = round_timeout
        if num_workers < 1:
            raise ValueError(f"the local backend needs num_workers >= 1, got {num_workers}")
        self.ctx = mp.get_context("spawn")
        self.env_spec, self.model_meta, self.seed = env_spec, model_meta, seed
        self.max_restarts, self.start_timeout = max_restarts, start_timeout
        self.restarts = 0
        self.generation = [0] * num_workers
        self.procs: list[Any] = [None] * num_workers
        self.conns: list[Any] = [None] * num_workers
        self._sent = [False] * num_workers
        for i in range(num_workers):
            self._spawn(i)
        for i in range(num_workers):
            self._await_ready(i)

    def _spawn(self, i: int) -> None:
        parent, child = self.ctx.Pipe()
        key = (self.seed, i, self.generation[i])
        proc = self.ctx.Process(
            target=_worker_process, args=(child, self.env_spec, self.model_meta, i, key, self.cache_tokens, self.num_envs),
            daemon=True,
            name=f"macronav-rollout-{i}",
        )
        proc.start()
        child.close()
        self.procs[i], self.conns[i] = proc, parent

    def _await_ready(self, i: int) -> None:
        if not self.conns[i].poll(self.start_timeout):
            raise RuntimeError(f"rollout worker {i} did not start within {self.start_timeout} s")
        status, payload = self.conns[i].recv()
        if status != "ready":
            raise RuntimeError(f"rollout worker {i} failed to start:\n{payload}")

    def _restart(self, i: int) -> None:
        self.restarts += 1
        if self.restarts > self.max_restarts:
            raise RuntimeError(f"rollout workers died {self.restarts} times; giving up")
        try:
            self.procs[i].kill()
        except Exception:
            pass
        self.procs[i].join(timeout=10)
        self.conns[i].close()
        self.generation[i] += 1
        self._spawn(i)
        self._await_ready(i)

    def start_round(self, weights: dict[str, np.ndarray], steps: int, random_actions: bool) -> None:
        for i, conn in enumerate(self.conns):
            try:
                conn.send(("collect", (weights, steps, random_actions)))
                self._sent[i] = True
            except (BrokenPipeError, OSError):
                self._sent[i] = False

    def finish_round(self) -> list[RoundResult]:
        results = []
        for i in range(len(self.conns)):
            result = None
            if self._sent[i]:
                try:
                    waited = 0.0
                    while not self.conns[i].poll(1.0):
                        waited += 1.0
                        if not self.procs[i].is_alive() or waited > self.round_timeout:  # dead or stuck: restart
                            raise EOFError
                    status, payload = self.conns[i].recv()
                except (EOFError, OSError, ConnectionResetError):
                    status, payload = "dead", None
                if status == "error":
                    raise RuntimeError(f"rollout worker {i} raised:\n{payload}")
                if status == "ok":
                    result = payload
            if result is None:
                self._restart(i)
            else:
                results.append(result)
            self._sent[i] = False
        return results

    def close(self) -> None:
        for conn in self.conns:
            try:
                conn.send(("close", None))
            except Exception:
                pass
        for proc in self.procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)


class RayBackend:
    """The same workers as Ray actors. ``ray.init`` is called here unless Ray is already initialised (tests call
    ``ray.init(num_cpus=2)`` themselves). A dead actor (``RayActorError``) is replaced and its result skipped."""

    name = "ray"

    def __init__(
        self, env_spec: EnvSpec, model_meta: dict[str, Any], seed: int, num_workers: int, cpus_per_worker: float = 1.0,
        max_restarts: int = 100, cache_tokens: bool = False, num_envs: int = 1, round_timeout: float = 3600.0,
    ) -> None:
        self.cache_tokens = cache_tokens
        self.num_envs = num_envs
        self.round_timeout = round_timeout
        import ray

        if num_workers < 1:
            raise ValueError(f"the ray backend needs num_workers >= 1, got {num_workers}")
        self.ray = ray
        if not ray.is_initialized():
            # one CPU per rollout actor plus the learner: Ray must not schedule more actors than asked for
            ray.init(num_cpus=int(math.ceil(num_workers * cpus_per_worker)) + 1, include_dashboard=False,
                     log_to_driver=False)
        self.actor_cls = ray.remote(num_cpus=cpus_per_worker, max_restarts=0)(RolloutWorker)
        self.env_spec, self.model_meta, self.seed = env_spec, model_meta, seed
        self.max_restarts = max_restarts
        self.restarts = 0
        self.generation = [0] * num_workers
        self.actors = [self._spawn(i) for i in range(num_workers)]
        self.futures: list[Any] = []

    def _spawn(self, i: int):
        key = (self.seed, i, self.generation[i])
        return self.actor_cls.remote(self.env_spec, self.model_meta, i, key, self.cache_tokens, self.num_envs)

    def start_round(self, weights: dict[str, np.ndarray], steps: int, random_actions: bool) -> None:
        ref = self.ray.put(weights)  # one copy in the object store, shared by all actors
        self.futures = [a.collect.remote(ref, steps, random_actions) for a in self.actors]

    def finish_round(self) -> list[RoundResult]:
        from ray.exceptions import GetTimeoutError, RayActorError

        results = []
        for i, future in enumerate(self.futures):
            try:
                results.append(self.ray.get(future, timeout=self.round_timeout))
            except (RayActorError, GetTimeoutError):  # a dead or stuck actor is replaced; its round is lost
                try:
                    self.ray.kill(self.actors[i])
                except Exception:
                    pass
                self.restarts += 1
                if self.restarts > self.max_restarts:
                    raise RuntimeError(f"rollout actors died {self.restarts} times; giving up") from None
                self.generation[i] += 1
                self.actors[i] = self._spawn(i)
        self.futures = []
        return results

    def close(self) -> None:
        for actor in self.actors:
            try:
                self.ray.kill(actor)
            except Exception:
                pass


def make_backend(
    name: str, env_spec: EnvSpec, model_meta: dict[str, Any], seed: int, num_workers: int, cache_tokens: bool = False,
    num_envs: int = 1,
) -> InlineBackend | LocalBackend | RayBackend:
    """``"local"`` (``num_workers == 0`` means inline), ``"inline"`` or ``"ray"``."""
    if name == "inline" or (name == "local" and num_workers == 0):
        return InlineBackend(env_spec, model_meta, seed, cache_tokens=cache_tokens, num_envs=num_envs)
    if name == "local":
        return LocalBackend(env_spec, model_meta, seed, num_workers, cache_tokens=cache_tokens, num_envs=num_envs)
    if name == "ray":
        return RayBackend(env_spec, model_meta, seed, max(1, num_workers), cache_tokens=cache_tokens, num_envs=num_envs)
    raise ValueError(f"backend must be 'local', 'inline' or 'ray', got {name!r}")
