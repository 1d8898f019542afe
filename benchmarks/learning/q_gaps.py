"""How much a run's critic says there is to gain over the classical prior: on replayed windows of a SAC run with a
prior (``--prior-weight``), per decision with >= 2 valid candidates, the spread of ``min(Q1, Q2)`` over the valid
candidates, the gap between the best and the second-best candidate, and the gap between the best candidate and
the prior's choice (all in the critic's scaled-reward units), and how often the actor's greedy choice differs from
the prior's. If the prior's choice is nearly Q-optimal almost everywhere, the actor has little reason to move.

    python benchmarks/learning/q_gaps.py RUN [--batches 30]

RUN is a training folder with ``last.pt``, ``replay.npz`` and ``config.json``; they are copied to a temporary
folder first, so that a run still training is never touched.
"""

from __future__ import annotations

import numpy as np
import torch

from replay_run import open_run, parser_with_run  # this folder's helper (the script's directory is on sys.path)


def main() -> None:
    parser = parser_with_run(__doc__.splitlines()[0])
    args = parser.parse_args()
    config, trainer = open_run(parser, args)

    from macronav.rl.sac import obs_to_tensors

    learner, sac = trainer.learner, config.sac
    if not learner.policy.actor.has_prior:
        parser.error(f"{args.run}: the run has no classical prior (--prior-weight)")
    rows: dict[str, list[float]] = {"Q spread (std over candidates)": [], "Q gap, best - second": [],
                                    "Q gap, best - prior's choice": [], "actor's choice != prior's (%)": [],
                                    "prior's choice != Q's best (%)": []}
    with torch.no_grad():
        for _ in range(args.batches):
            batch = trainer.replay.sample(sac.batch_size, sac.seq_len, sac.burn_in, horizon=sac.n_step)
            obs = obs_to_tensors(batch["obs"])
            q1, q2, logits = learner.online_outputs(obs)
            q, mask = torch.minimum(q1, q2), obs["action_mask"]
            prior = learner.policy.actor.initial_prior_logits(obs["nodes"])
            for b, t in zip(*torch.nonzero(mask.sum(-1) >= 2, as_tuple=True)):
                valid = mask[b, t]
                qv, lv, pv = q[b, t][valid], logits[b, t][valid], prior[b, t][valid]
                top = torch.sort(qv, descending=True).values
                choice = int(pv.argmax())
                rows["Q spread (std over candidates)"].append(float(qv.std()))
                rows["Q gap, best - second"].append(float(top[0] - top[1]))
                rows["Q gap, best - prior's choice"].append(float(top[0] - qv[choice]))
                rows["actor's choice != prior's (%)"].append(100.0 * (int(lv.argmax()) != choice))
                rows["prior's choice != Q's best (%)"].append(100.0 * (int(qv.argmax()) != choice))
    n = len(rows["Q gap, best - second"])
    print(f"{args.run}: {n} decisions from {args.batches} replay batches; temperature {learner.alpha:.3f}, "
          f"prior KL weight {sac.prior_kl}")
    print("| quantity | mean | median | 90th percentile |\n|---|---:|---:|---:|")
    for name, values in rows.items():
        v = np.asarray(values)
        if name.endswith("(%)"):
            print(f"| {name} | {v.mean():.1f} | – | – |")
        else:
            print(f"| {name} | {v.mean():.3f} | {np.median(v):.3f} | {np.percentile(v, 90):.3f} |")


if __name__ == "__main__":
    main()
