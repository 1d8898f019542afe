"""How often a run's actor picks what the oracle would, with its map and with the map blanked: on replayed windows
of a SAC run whose replay holds the ground truth (``--oracle-imitation`` or ``--privileged-critic``), per decision
with >= 2 valid candidates, the share where the greedy choice is the oracle's (``argmax`` of the optimistic prior's
criterion on the ground-truth progress, ``Actor.oracle_logits``), for the classical prior alone, the actor, and the
actor with its context map all unknown (the ``blank`` probe of ``macronav diagnose``). If the actor agrees with
the oracle more than the prior does, it has learnt something the belief does not say; if blanking the map takes
that away, it learnt it from the map. Two more rows look only at the decisions where the choice changes: where the
actor departs from the prior, and where blanking the map changes the actor's choice; each prints how often either
side of the change is the oracle's, i.e. whether the changes are improvements, and by how much the first side's node
is nearer the goal than the second's, by the true geodesic (``true_cost_to_go`` of ``obs["privileged"]``, in metres,
clipped at ``goal_distance_clip_m`` as that column is; the distance driven to reach either node is not in it).

    python benchmarks/learning/teacher_agreement.py RUN [--batches 30] [--checkpoint best.pt]

RUN is a training folder with ``last.pt``, ``replay.npz`` and ``config.json``; they are copied to a temporary
folder first, so that a run still training is never touched. ``--checkpoint`` names the policy to score (a file in
RUN, default ``best.pt``; the replay is always the run's own).
"""

from __future__ import annotations

import numpy as np
import torch

from replay_run import open_run, parser_with_run  # this folder's helper (the script's directory is on sys.path)


def picked(values: torch.Tensor, choice: torch.Tensor) -> torch.Tensor:
    """``values`` (B, T, K) at each step's chosen node ``choice`` (B, T) -> (B, T)."""
    return values.gather(-1, choice.unsqueeze(-1)).squeeze(-1)


def main() -> None:
    parser = parser_with_run(__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="best.pt", help="policy file in RUN to score (default best.pt)")
    args = parser.parse_args()
    config, trainer = open_run(parser, args, args.checkpoint)

    from macronav.rl.agent import load_policy
    from macronav.rl.sac import obs_to_tensors
    from macronav.rl.trainer import probe_env

    if "privileged" not in trainer.replay.obs:
        parser.error(f"{args.run}: its replay holds no ground truth (train with --oracle-imitation or "
                     "--privileged-critic)")
    model = load_policy(args.run / args.checkpoint).model
    actor = model.actor
    if not actor.has_prior:
        parser.error(f"{args.run}: the run has no classical prior (--prior-weight)")
    sac = config.sac
    blank_tokens = None  # a run with cached tokens replays tokens, so the blank map is encoded once here
    if model.uses_context and "context_tokens" in trainer.replay.obs:
        side = probe_env(config.env)["context_size"]
        blank_tokens = torch.as_tensor(model.single_tokens(np.zeros((1, side, side), np.float32))).float()
    counts = {"prior": 0, "actor": 0, "actor, map blanked": 0}
    decisions = 0
    # decisions where the two choices differ, and how often each side of the change is the oracle's
    changes = {"actor departs from the prior": [0, 0, 0, 0.0],
               "blanking the map changes the actor's choice": [0, 0, 0, 0.0]}
    metres = float(config.env.config.get("goal_distance_clip_m", 100.0))  # the privileged columns' normalisation
    model.eval()
    with torch.no_grad():
        for _ in range(args.batches):
            batch = trainer.replay.sample(sac.batch_size, sac.seq_len, sac.burn_in, horizon=sac.n_step)
            obs = obs_to_tensors(batch["obs"])
            mask = obs["action_mask"]

            def choice(logits: torch.Tensor) -> torch.Tensor:
                return logits.masked_fill(~mask, -torch.inf).argmax(-1)[:, :-1]  # the W-1 transitions' steps

            teacher = choice(actor.oracle_logits(obs["nodes"], obs["privileged"]))
            prior = choice(actor.initial_prior_logits(obs["nodes"]))
            greedy = choice(model(obs)[0])
            blanked = None
            if model.uses_context:
                if blank_tokens is not None:
                    empty = {**obs, "context_tokens": blank_tokens.expand_as(obs["context_tokens"]).contiguous()}
                else:
                    empty = {**obs, "context": torch.zeros_like(obs["context"])}
                blanked = choice(model(empty)[0])
            counted = (mask[:, :-1].sum(-1) >= 2) & torch.as_tensor(batch["valid"]).bool()
            decisions += int(counted.sum())
            counts["prior"] += int(((prior == teacher) & counted).sum())
            counts["actor"] += int(((greedy == teacher) & counted).sum())
            pairs = {"actor departs from the prior": (greedy, prior)}
            if blanked is not None:
                counts["actor, map blanked"] += int(((blanked == teacher) & counted).sum())
                pairs["blanking the map changes the actor's choice"] = (greedy, blanked)
            cost_to_go = obs["privileged"][:, :-1, :, 0]  # (B, W-1, K) true cost-to-go / goal_distance_clip_m
            for name, (first, second) in pairs.items():
                differ = (first != second) & counted
                changes[name][0] += int(differ.sum())
                changes[name][1] += int(((first == teacher) & differ).sum())
                changes[name][2] += int(((second == teacher) & differ).sum())
                nearer = picked(cost_to_go, second) - picked(cost_to_go, first)
                changes[name][3] += float((nearer * differ).sum()) * metres
    print(f"{args.run} ({args.checkpoint}): {decisions} replayed decisions with >= 2 candidates, "
          f"{args.batches} batches")
    print("| greedy choice of | agrees with the oracle (%) |\n|---|---:|")
    for name, hits in counts.items():
        if name == "actor, map blanked" and not model.uses_context:
            print(f"| {name} | – (no map) |")
        else:
            print(f"| {name} | {100.0 * hits / max(decisions, 1):.1f} |")
    print("\n| decisions where | n (% of all) | first side is the oracle's (%) | second side (%) | "
          "first side nearer the goal by (m) |\n|---|---:|---:|---:|---:|")
    sides = {"actor departs from the prior": "actor / prior", "blanking the map changes the actor's choice":
             "actor with map / blanked"}
    for name, (n, first, second, gain) in changes.items():
        if name.startswith("blanking") and not model.uses_context:
            continue
        share = 100.0 * n / max(decisions, 1)
        if n == 0:
            print(f"| {name} ({sides[name]}) | 0 (0.0) | – | – | – |")
        else:
            print(f"| {name} ({sides[name]}) | {n} ({share:.1f}) | {100.0 * first / n:.1f} | {100.0 * second / n:.1f} "
                  f"| {gain / n:+.2f} |")


if __name__ == "__main__":
    main()
