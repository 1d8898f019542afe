"""Rollout workers and the backends that run them.

A :class:`RolloutWorker` owns ``num_envs`` environments, stepped in lockstep, and a CPU copy of the policy. Each
*round* the learner broadcasts the current policy weights and every worker runs ``steps`` environment steps,
sampling actions from the policy (or uniformly among valid actions during warm-up). Episodes continue across rounds
(the LSTM state too); a round returns the episodes that *finished* in it, whole, so the replay buffer only ever sees
complete episodes.

Backends:
- ``inline``: the worker runs in the learner's process (``--workers 0``; tests, debugging).
- ``local`` (default): worker processes (``multiprocessing`` spawn) talking over pipes; collection runs while the
  learner does its gradient steps.
- ``ray``: the same worker class as Ray actors (``--backend ray``); weights go through the object store once per round.

A worker process / actor that dies is replaced by a fresh one (its unfinished episode is lost) and training goes on.

On-policy training (PPO) asks a round for its *segments* as well (``collect(..., segments=True)``): every environment's
steps of the round, cut at episode ends, each with the LSTM state it started from and the behaviour log-probabilities
(:class:`Segment`). TD3 asks for ``action_noise``: the deterministic action (the softmax of the scores, a point of the
simplex over valid candidates) plus Gaussian noise, snapped to the nearest vertex, instead of a softmax sample.
:meth:`RolloutWorker.state` / :meth:`RolloutWorker.load_state` save and restore a worker between rounds (random
streams, LSTM states, and each unfinished episode as its reset seed and actions, replayed on restore), so that a
resumed run continues exactly where it stopped.
"""

from __future__ import annotations

import json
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
class Segment:
    """The steps one environment took in one round within one episode (on-policy training).

    observations: field -> (L+1, ...), ``o_0..o_L``; ``o_L`` is the observation after the last step (the bootstrap
    observation of a time-out or of a segment cut by the round's end; unused after a success). actions, log_probs,
    rewards: (L,), ``log_probs`` those of the behaviour policy. terminated: ``o_L`` is a success (no bootstrap).
    h0, c0: (d,) the LSTM state the policy had before ``o_0`` (zeros at an episode's start).
    """

    observations: dict[str, np.ndarray]
    actions: np.ndarray
    log_probs: np.ndarray
    rewards: np.ndarray
    terminated: bool
    h0: np.ndarray
    c0: np.ndarray
    worker_id: int
    env_index: int

    @property
    def length(self) -> int:
        return int(len(self.actions))


@dataclass
class RoundResult:
    """What one worker returns for a round (``segments`` only when asked for)."""

    worker_id: int
    episodes: list[EpisodeRecord]
    steps: int
    env_seconds: float
    policy_seconds: float
    wall_seconds: float
    stage_seconds: dict[str, float]
    segments: list[Segment] = field(default_factory=list)


class RolloutWorker:
    """``num_envs`` environments + one CPU copy of the policy; see the module docstring.

    model_meta: ``PolicyModel.metadata()``. seed_key: tuple mixed into the episode-seed stream, e.g.
    ``(seed, worker_id, generation)``, so restarted or resumed workers never repeat a stream. cache_tokens: store the
    (frozen) encoder's tokens of every observation instead of its context map, so the learner never runs the encoder.
    The environments advance in lockstep: one batched policy call per step of all of them, which amortises the
    per-call overhead of small networks. Cached tokens are encoded in batches of exactly ``num_envs`` rows (see
    :meth:`_with_tokens`), and a frozen ResNet runs on NHWC (channels-last) input, which together make its encoding
    about twice as fast on one CPU core (``benchmarks/learning/token_encoding.py``).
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
        self._channels_last = bool(cache_tokens and self.model.branch.recipe.get("kind") == "resnet")
        if self._channels_last:  # load_state_dict copies into these tensors and keeps their layout
            self.model.branch.encoder.to(memory_format=torch.channels_last)
        fields = self.model.observation_fields
        self.fields = tuple("context_tokens" if f == "context" and cache_tokens else f for f in fields)
        self.model_fields = fields if not cache_tokens else self.fields
        if "privileged" in self.envs[0].observation_space.spaces:  # stored for the critic; the policy never reads it
            self.fields += ("privileged",)
        seq = np.random.SeedSequence(list(seed_key))
        self.rng = np.random.default_rng(seq)
        self.torch_gen = torch.Generator().manual_seed(int(seq.generate_state(1)[0]))
        d = self.model.policy_config.embed_dim
        self._h = torch.zeros(1, num_envs, d)
        self._c = torch.zeros(1, num_envs, d)
        self._obs: list[dict[str, Any] | None] = [None] * num_envs
        self._episodes: list[dict[str, list]] = [{} for _ in range(num_envs)]
        self._seeds: list[int | None] = [None] * num_envs  # reset seed of each unfinished episode
        self._log_probs: list[float] = []  # behaviour log-probs of the last _act

    def _with_tokens(self, observations: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """The observations (at most ``num_envs``) with their cached ``context_tokens`` added, encoded in one batch
        of exactly ``num_envs`` rows, zero-padded. One shape on every call makes each observation's tokens
        independent of what was encoded beside it, so a restored worker, replaying an episode one observation at a
        time, computes bit-identical ones (a batch of one can take other kernels than a batch of several)."""
        n = len(self.envs)
        if not 1 <= len(observations) <= n:
            raise ValueError(f"expected 1 to {n} observations, got {len(observations)}")
        first = np.asarray(observations[0]["context"])
        contexts = np.zeros((n, *first.shape), np.float32)
        for row, obs in enumerate(observations):
            contexts[row] = obs["context"]
        tokens = self.model.batch_tokens(contexts, channels_last=self._channels_last)
        return [{**obs, "context_tokens": tokens[row]} for row, obs in enumerate(observations)]

    def _start_episode(self, i: int, seed: int | None = None, tokens: bool = True) -> None:
        """Reset environment ``i``; ``tokens=False`` leaves the first observation's cached tokens to the caller."""
        seed = int(self.rng.integers(0, 2**31 - 1)) if seed is None else int(seed)
        obs, _ = self.envs[i].reset(seed=seed)
        if self.cache_tokens and tokens:
            obs = self._with_tokens([obs])[0]
        self._obs[i] = obs
        self._seeds[i] = seed
        self._h[:, i] = 0.0
        self._c[:, i] = 0.0
        self._episodes[i] = {"observations": [obs], "actions": [], "rewards": []}

    @torch.no_grad()
    def _act(self, sample: bool, action_noise: float = 0.0) -> list[int]:
        """One batched policy step over all environments (LSTM states advance). Sampling draws from the masked
        softmax; ``action_noise > 0`` takes the argmax of the softmax plus Gaussian noise on the valid entries
        instead (TD3's exploration). The chosen actions' log-probabilities are left in ``self._log_probs``."""
        batch = obs_to_tensors({k: np.stack([np.asarray(o[k]) for o in self._obs])[:, None] for k in self.model_fields})
        logits, (self._h, self._c) = self.model(batch, (self._h, self._c))
        mask = batch["action_mask"][:, 0]
        probs, log_probs = masked_probs_and_log_probs(logits[:, 0], mask)
        if not sample:
            chosen = logits[:, 0].masked_fill(~mask, float("-inf")).argmax(-1)
        elif action_noise > 0:
            noise = torch.randn(probs.shape, generator=self.torch_gen) * action_noise
            chosen = (probs + noise).masked_fill(~mask, float("-inf")).argmax(-1)
        else:
            chosen = torch.multinomial(probs, 1, generator=self.torch_gen)[:, 0]
        self._log_probs = [float(x) for x in log_probs.gather(1, chosen[:, None])[:, 0]]
        return [int(a) for a in chosen]

    def collect(
        self, weights: dict[str, np.ndarray] | None, steps: int, random_actions: bool, segments: bool = False,
        action_noise: float = 0.0,
    ) -> RoundResult:
        """Load ``weights`` (if given) and run ``steps`` env steps in all (rounded up to a multiple of the number of
        environments); return the episodes finished meanwhile, and with ``segments`` every step of the round as
        :class:`Segment` s. ``action_noise``: see :meth:`_act`."""
        start = time.perf_counter()
        if weights is not None:
            self.model.load_numpy_weights(weights)
        n = len(self.envs)
        episodes: list[EpisodeRecord] = []
        pieces: list[dict[str, Any] | None] = [None] * n  # the open segment of each environment
        finished: list[Segment] = []
        env_s = policy_s = 0.0
        stages: dict[str, float] = {}
        rounds = -(-steps // n)
        for _ in range(rounds):
            t0 = time.perf_counter()
            starting = [i for i in range(n) if self._obs[i] is None]
            for i in starting:
                self._start_episode(i, tokens=False)
            if self.cache_tokens and starting:  # the new episodes' first observations in one batch
                for i, obs in zip(starting, self._with_tokens([self._obs[i] for i in starting])):
                    self._obs[i] = self._episodes[i]["observations"][0] = obs
            for i in range(n):
                if segments and pieces[i] is None:
                    pieces[i] = {"observations": [self._obs[i]], "actions": [], "log_probs": [], "rewards": [],
                                 "h0": self._h[0, i].numpy().copy(), "c0": self._c[0, i].numpy().copy()}
            t1 = time.perf_counter()
            env_s += t1 - t0
            if random_actions:
                actions = [int(self.rng.choice(np.flatnonzero(np.asarray(o["action_mask"])))) for o in self._obs]
                self._log_probs = [-math.log(np.count_nonzero(o["action_mask"])) for o in self._obs]
            else:
                actions = self._act(sample=True, action_noise=action_noise)
            policy_s += time.perf_counter() - t1
            t2 = time.perf_counter()
            steps_out = [env.step(action) for env, action in zip(self.envs, actions)]
            t3 = time.perf_counter()
            env_s += t3 - t2
            observations = [out[0] for out in steps_out]
            if self.cache_tokens:  # one batch for all the environments' new observations
                observations = self._with_tokens(observations)
                policy_s += time.perf_counter() - t3
            for i, (action, obs, (_, reward, terminated, truncated, info)) in enumerate(
                    zip(actions, observations, steps_out)):
                for stage, seconds in (info.get("timings") or {}).items():
                    stages[stage] = stages.get(stage, 0.0) + float(seconds)
                record = self._episodes[i]
                record["actions"].append(action)
                record["rewards"].append(float(reward))
                record["observations"].append(obs)
                self._obs[i] = obs
                if segments:
                    piece = pieces[i]
                    piece["actions"].append(action)
                    piece["log_probs"].append(self._log_probs[i])
                    piece["rewards"].append(float(reward))
                    piece["observations"].append(obs)
                    if terminated or truncated:
                        finished.append(self._segment(piece, bool(terminated), i))
                        pieces[i] = None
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
                    self._seeds[i] = None
        finished += [self._segment(p, False, i) for i, p in enumerate(pieces) if p is not None]  # cut by the round
        return RoundResult(self.worker_id, episodes, rounds * n, env_s, policy_s, time.perf_counter() - start, stages,
                           finished)

    def _segment(self, piece: dict[str, Any], terminated: bool, env_index: int) -> Segment:
        return Segment(
            observations=stack_observations(piece["observations"], self.fields),
            actions=np.asarray(piece["actions"], np.int64),
            log_probs=np.asarray(piece["log_probs"], np.float32),
            rewards=np.asarray(piece["rewards"], np.float32),
            terminated=terminated, h0=piece["h0"], c0=piece["c0"], worker_id=self.worker_id, env_index=env_index,
        )

    # ------------------------------------------------------------------ state between rounds
    def state(self) -> dict[str, Any]:
        """Everything the next round depends on besides the weights, as tensors, strings and ints (safe for a
        weights-only checkpoint): random streams, LSTM states, each unfinished episode's reset seed and actions."""
        return {
            "rng": json.dumps(self.rng.bit_generator.state),
            "torch_gen": self.torch_gen.get_state(),
            "h": self._h.clone(),
            "c": self._c.clone(),
            "seeds": [-1 if s is None else int(s) for s in self._seeds],
            "actions": [[int(a) for a in ep.get("actions", [])] if s is not None else []
                        for s, ep in zip(self._seeds, self._episodes)],
        }

    def load_state(self, state: dict[str, Any], weights: dict[str, np.ndarray] | None = None) -> bool:
        """Restore :meth:`state`: each unfinished episode is reset with its seed and its actions replayed (with
        ``weights`` loaded first, so that cached encoder tokens are the learner's). False (and fresh episodes) when
        the state belongs to another number of environments or a replay diverges."""
        if weights is not None:
            self.model.load_numpy_weights(weights)
        if len(state["seeds"]) != len(self.envs) or tuple(state["h"].shape) != tuple(self._h.shape):
            return False
        self.rng.bit_generator.state = json.loads(state["rng"])
        self.torch_gen.set_state(state["torch_gen"])
        ok = True
        for i, (seed, actions) in enumerate(zip(state["seeds"], state["actions"])):
            self._obs[i], self._seeds[i] = None, None
            if seed < 0:
                continue
            self._start_episode(i, seed)
            record = self._episodes[i]
            for action in actions:
                if not np.asarray(self._obs[i]["action_mask"])[action]:
                    ok = False
                    break
                obs, reward, terminated, truncated, _ = self.envs[i].step(action)
                if self.cache_tokens:
                    obs = self._with_tokens([obs])[0]
                record["actions"].append(action)
                record["rewards"].append(float(reward))
                record["observations"].append(obs)
                self._obs[i] = obs
                if terminated or truncated:
                    ok = False
                    break
            if not ok:
                break
        if not ok:  # the environment did not replay the same episode: start afresh
            self._obs = [None] * len(self.envs)
            self._seeds = [None] * len(self.envs)
            return False
        self._h, self._c = state["h"].clone(), state["c"].clone()
        return True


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

    def start_round(self, weights: dict[str, np.ndarray], steps: int, random_actions: bool, segments: bool = False,
                    action_noise: float = 0.0) -> None:
        """``segments``, ``action_noise``: see :meth:`RolloutWorker.collect` (the same in every backend)."""
        self._pending = (weights, steps, random_actions, segments, action_noise)

    def finish_round(self) -> list[RoundResult]:
        payload = self._pending
        self._pending = None
        return [w.collect(*payload) for w in self.workers]

    def worker_states(self) -> list[dict[str, Any]]:
        """Every worker's :meth:`RolloutWorker.state`, between rounds."""
        return [w.state() for w in self.workers]

    def load_worker_states(self, states: list[dict[str, Any]], weights: dict[str, np.ndarray] | None = None) -> bool:
        """Restore :meth:`worker_states`, the policy ``weights`` loaded first (False when they do not fit these
        workers)."""
        return len(states) == len(self.workers) and all([w.load_state(s, weights) for w, s in zip(self.workers, states)])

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
            method = {"collect": worker.collect, "state": worker.state, "load_state": worker.load_state}[command]
            conn.send(("ok", method(*payload)))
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
        try:
            status, payload = self.conns[i].recv()
        except EOFError:  # the process exited before it could report, e.g. an unguarded script re-ran its main
            self.procs[i].join(timeout=10)
            raise RuntimeError(
                f"rollout worker {i} exited during start-up (exit code {self.procs[i].exitcode}); workers are "
                "spawned, so a script that trains must guard its entry point with `if __name__ == \"__main__\":`"
            ) from None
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

    def start_round(self, weights: dict[str, np.ndarray], steps: int, random_actions: bool, segments: bool = False,
                    action_noise: float = 0.0) -> None:
        for i, conn in enumerate(self.conns):
            try:
                conn.send(("collect", (weights, steps, random_actions, segments, action_noise)))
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

    def _call_all(self, command: str, payloads: list[tuple]) -> list[Any] | None:
        """One command to every worker between rounds; None when any of them fails (nothing is restarted here)."""
        try:
            for conn, payload in zip(self.conns, payloads):
                conn.send((command, payload))
            replies = [conn.recv() for conn in self.conns]
        except (EOFError, OSError):
            return None
        return [payload for status, payload in replies] if all(s == "ok" for s, _ in replies) else None

    def worker_states(self) -> list[dict[str, Any]] | None:
        return self._call_all("state", [()] * len(self.conns))

    def load_worker_states(self, states: list[dict[str, Any]], weights: dict[str, np.ndarray] | None = None) -> bool:
        if len(states) != len(self.conns):
            return False
        replies = self._call_all("load_state", [(s, weights) for s in states])
        return replies is not None and all(replies)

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

    def start_round(self, weights: dict[str, np.ndarray], steps: int, random_actions: bool, segments: bool = False,
                    action_noise: float = 0.0) -> None:
        ref = self.ray.put(weights)  # one copy in the object store, shared by all actors
        self.futures = [a.collect.remote(ref, steps, random_actions, segments, action_noise) for a in self.actors]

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

    def worker_states(self) -> list[dict[str, Any]] | None:
        try:
            return self.ray.get([a.state.remote() for a in self.actors], timeout=self.round_timeout)
        except Exception:  # a dead actor: its state is gone, the others resume afresh too
            return None

    def load_worker_states(self, states: list[dict[str, Any]], weights: dict[str, np.ndarray] | None = None) -> bool:
        if len(states) != len(self.actors):
            return False
        try:
            ref = self.ray.put(weights)
            return all(self.ray.get([a.load_state.remote(s, ref) for a, s in zip(self.actors, states)]))
        except Exception:
            return False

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
