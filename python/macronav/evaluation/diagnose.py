"""``macronav diagnose``: does a trained policy use its map, its features and its memory?

Greedy episodes of a checkpoint on an episode list. At every decision the same observation and LSTM state are
also scored with one input perturbed, in one batched forward pass:

- ``blank``: the context map all unknown (zeros), the goal token and nodes unchanged;
- ``other_map``: the context map of another episode (the previous episode's map at a random step);
- ``feature:NAME``: one node feature zeroed on every node;
- ``lstm``: the carried LSTM state replaced by zeros.

A perturbation's *sensitivity* is the share of decisions whose greedy action changes. Then the same episodes run
again with the map blanked throughout (SR / SPL without the map, and what blanking costs: the paired per-episode
difference with a 95 % bootstrap interval, ``SPL − SPL blank`` in the table), and, when the checkpoint carries its critic, the
Pearson correlation of ``Q(s_t, a_t)`` with the discounted return of the successful episodes. Everything is reported
per difficulty level. A policy that ignores its map shows ~0 % blank sensitivity and the same SR / SPL blanked.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from macronav._atomic import atomic_write_text
from macronav.envs.episode import spl_term
from macronav.evaluation.metrics import paired_bootstrap, spread_indices
from macronav.evaluation.policies import blank_map_fields
from macronav.models.policy import Critic, QHead
from macronav.rl.sac import branch_tokens, critic_node_features, obs_to_tensors, with_privileged
from macronav.rl.trainer import correlation, discounted_returns


def _batched(obs: dict[str, Any], fields: tuple[str, ...], variants: list[dict[str, np.ndarray]]) -> dict:
    """Stack ``len(variants)`` copies of ``obs`` (fields replaced per variant) as a (V, 1, ...) batch."""
    return obs_to_tensors({k: np.stack([np.asarray(v.get(k, obs[k])) for v in variants])[:, None] for k in fields})


def _greedy(logits: torch.Tensor, mask: torch.Tensor) -> np.ndarray:
    return logits.masked_fill(~mask, float("-inf")).argmax(-1).numpy()


class Diagnosis:
    """Accumulates per-level counts; :meth:`table` and :meth:`summary` report them."""

    def __init__(self, names: list[str]) -> None:
        self.names = names
        self.changed: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self.decisions: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self.episodes: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        self.q_pairs: dict[str, list[tuple[float, float]]] = defaultdict(list)

    def summary(self) -> dict[str, dict[str, float]]:
        out = {}
        levels = sorted(set(self.decisions) | set(self.episodes))
        for level in levels + ["all"]:
            pick = levels if level == "all" else [level]
            row: dict[str, float] = {}
            for name in self.names:
                n = sum(self.decisions[lv][name] for lv in pick)
                row[f"sens_{name}"] = sum(self.changed[lv][name] for lv in pick) / n if n else float("nan")
            values = {key: [x for lv in pick for x in self.episodes[lv][key]]
                      for key in ("sr", "spl", "sr_blank", "spl_blank")}
            for key, v in values.items():
                row[key] = float(np.mean(v)) if v else float("nan")
            for key in ("sr", "spl"):  # what the map is worth: each episode with its map minus the same one blanked
                seen, blank = values[key], values[key + "_blank"]
                if blank and len(blank) == len(seen):
                    cost = paired_bootstrap(np.subtract(seen, blank))
                    row.update({f"{key}_blank_cost": cost["diff"], f"{key}_blank_cost_lo": cost["lo"],
                                f"{key}_blank_cost_hi": cost["hi"]})
            row["episodes"] = float(sum(len(self.episodes[lv]["sr"]) for lv in pick))
            pairs = np.asarray([p for lv in pick for p in self.q_pairs[lv]]).reshape(-1, 2)
            row["q_return_corr"] = correlation(pairs[:, 0], pairs[:, 1])
            out[level] = row
        return out

    def table(self) -> str:
        summary = self.summary()
        cols = ["episodes", "sr", "spl", "sr_blank", "spl_blank", "spl_blank_cost", "sens_blank", "sens_other_map",
                "sens_lstm", "q_return_corr"] + [f"sens_{n}" for n in self.names if n.startswith("feature:")]
        cols = [c for c in cols if c in summary["all"]]
        header = {"spl_blank_cost": "SPL − SPL blank [95 %]"}
        lines = ["| level | " + " | ".join(header.get(c, c.replace("sens_", "Δ ")) for c in cols) + " |",
                 "|---|" + "---:|" * len(cols)]
        for level, row in summary.items():
            cells = []
            for c in cols:
                v = row.get(c, float("nan"))
                if c == "spl_blank_cost" and v == v:
                    cells.append(f"{100 * v:+.1f} [{100 * row[c + '_lo']:+.1f}, {100 * row[c + '_hi']:+.1f}]")
                    continue
                cells.append("–" if v != v else (f"{v:.0f}" if c == "episodes" else
                                                 f"{v:.2f}" if c == "q_return_corr" else f"{100 * v:.1f}"))
            lines.append(f"| {level} | " + " | ".join(cells) + " |")
        return "\n".join(lines)


def diagnose(model, env, episodes: list[int], feature_names: tuple[str, ...], critic=None, gamma: float = 0.99,
             reward_scale: float = 1.0, seed: int = 0, blank_runs: bool = True) -> Diagnosis:
    """Run the diagnostics for a :class:`macronav.rl.sac.PolicyModel`-like ``model`` (``forward(obs, state)`` ->
    ``(logits, state)``, ``observation_fields``, ``initial_state``) on ``env`` (``reset(seed, options)`` with
    ``episode_index``). ``critic(obs_sequence) -> Q (1, T, K)`` is optional."""
    fields = tuple(model.observation_fields)
    uses_context = "context" in fields
    names = (["blank", "other_map"] if uses_context else []) + [f"feature:{f}" for f in feature_names] + ["lstm"]
    result = Diagnosis(names)
    rng = np.random.default_rng(seed)
    previous: list[dict[str, Any]] = []  # the last full episode's observations (its maps serve as "other_map")
    for index in episodes:
        for blank in ([False, True] if (blank_runs and uses_context) else [False]):
            obs, info = env.reset(seed=seed + index, options={"episode_index": index})
            state = model.initial_state(1)
            done, trajectory, actions, rewards = False, [], [], []
            level = str(info.get("level", "all"))
            while not done:
                probes: list[tuple[str, dict[str, np.ndarray]]] = []  # (label, replaced fields), zero LSTM last
                if blank:
                    obs = {**obs, **blank_map_fields(obs)}
                else:
                    trajectory.append(obs)
                    if uses_context:
                        probes.append(("blank", blank_map_fields(obs)))
                        if previous:
                            probes.append(("other_map", {"context": previous[rng.integers(len(previous))]["context"]}))
                    for j, name in enumerate(feature_names):
                        nodes = np.array(obs["nodes"], copy=True)
                        nodes[:, j] = 0.0
                        probes.append((f"feature:{name}", {"nodes": nodes}))
                    probes.append(("lstm", {}))
                batch = _batched(obs, fields, [{}] + [changes for _, changes in probes])
                h, c = state
                h_all, c_all = h.repeat(1, 1 + len(probes), 1), c.repeat(1, 1 + len(probes), 1)
                if probes:  # the "lstm" probe, last, starts from a zero state
                    h_all[:, -1] = 0.0
                    c_all[:, -1] = 0.0
                with torch.no_grad():
                    logits, (h_new, c_new) = model(batch, (h_all, c_all))
                greedy = _greedy(logits[:, 0], batch["action_mask"][:, 0])
                action = int(greedy[0])
                for (label, _), a in zip(probes, greedy[1:]):
                    result.decisions[level][label] += 1
                    result.changed[level][label] += int(a != action)
                state = (h_new[:, :1].contiguous(), c_new[:, :1].contiguous())
                obs, reward, terminated, truncated, info = env.step(action)
                actions.append(action)
                rewards.append(float(reward))
                done = terminated or truncated
            success = bool(info.get("is_success", terminated))
            spl = spl_term(success, float(info["optimal_length"]), float(info["path_length"]))
            suffix = "_blank" if blank else ""
            result.episodes[level]["sr" + suffix].append(float(success))
            result.episodes[level]["spl" + suffix].append(spl)
            if not blank:
                previous = trajectory
                if critic is not None and success:
                    seq_fields = fields + (("privileged",) if "privileged" in trajectory[0] else ())
                    seq = {k: np.stack([np.asarray(o[k]) for o in trajectory])[None] for k in seq_fields}
                    with torch.no_grad():
                        q = critic(obs_to_tensors(seq))[0]
                    returns = discounted_returns(np.asarray(rewards), gamma, reward_scale)
                    result.q_pairs[level] += [(float(q[t, a]), float(returns[t])) for t, a in enumerate(actions)]
    return result


def load_critic(data: dict[str, Any], policy_model):
    """``critic(obs) -> Q (1, T, K)`` from a checkpoint's ``critic`` entry, or None when it has none."""

    entry = data.get("critic")
    if not entry:
        return None
    pc = policy_model.policy_config
    pool = pc.token_pool
    if entry["shared_trunk"]:
        head = QHead(pc.embed_dim)
        head.load_state_dict(entry["state"])
        head.eval()

        def critic(obs):
            h2, z_n, _ = policy_model.actor.trunk(obs, branch_tokens(policy_model.branch, obs, pool))
            return head(h2, z_n)
    else:
        privileged = bool(entry.get("privileged", False))  # an asymmetric critic also reads obs["privileged"]
        net = Critic(pc, critic_node_features(policy_model.node_features, privileged), policy_model.context_dim)
        net.load_state_dict(entry["state"])
        net.eval()

        def critic(obs):
            tokens = branch_tokens(policy_model.branch, obs, pool)
            return net(with_privileged(obs) if privileged else obs, tokens)[0]
    return critic


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True, help="checkpoint:PATH of a trained policy")
    parser.add_argument("--episodes", required=True, help="episode list (JSON), e.g. benchmarks/episodes/dungeon_test.json")
    parser.add_argument("--limit", type=int, default=60, help="episodes to run, spread evenly over the list (0 = all)")
    parser.add_argument("--no-blank-runs", action="store_true", help="skip the episodes re-run with the map blanked")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="write diagnose.json and diagnose.md here")


def run(args: argparse.Namespace) -> int:
    from macronav.envs import NavEnv  # noqa: PLC0415
    from macronav.maps.episodes import load_episodes  # noqa: PLC0415
    from macronav.rl.agent import CheckpointPolicy, read_checkpoint  # noqa: PLC0415

    if not args.policy.startswith("checkpoint:"):
        raise ValueError(f"--policy must be checkpoint:PATH, got {args.policy!r}")
    if args.limit < 0:
        raise ValueError(f"--limit must be >= 0, got {args.limit}")
    path = args.policy.split(":", 1)[1]
    policy = CheckpointPolicy(path)
    if policy.nav_config is None:
        raise ValueError(f"{path}: diagnose needs a policy trained on NavEnv")
    episodes_path = Path(args.episodes)
    if not episodes_path.is_file():
        raise ValueError(f"--episodes: no such episode list {episodes_path}")
    total = len(load_episodes(episodes_path))
    indices = spread_indices(total, total if args.limit == 0 else args.limit)
    data = read_checkpoint(path)
    privileged = bool((data.get("critic") or {}).get("privileged", False))  # its critic reads the ground truth
    env = NavEnv(policy.nav_config.replace(map_source="episodes", episodes=str(episodes_path),
                                           privileged_features=privileged))
    critic = load_critic(data, policy.model)
    result = diagnose(policy.model, env, indices, env.node_features, critic, float(data.get("gamma", 0.99)),
                      float(data.get("reward_scale", 1.0)), args.seed, not args.no_blank_runs)
    table = result.table()
    print(f"diagnose {args.policy} on {episodes_path} ({len(indices)} episodes; Δ = % of greedy actions changed)")
    print(table)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "diagnose.json", json.dumps(result.summary(), indent=2))
        atomic_write_text(out / "diagnose.md", table + "\n")
    return 0
