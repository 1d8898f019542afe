"""CPU milliseconds per SAC update (one thread) of three critic layouts, on one synthetic batch shaped like the small
preset's: 8 windows of 16 steps, 22 nodes with the extended features, 64 cached tokens of width 128, the planner
prior with its KL. The layouts are the shared trunk (the default), a privileged critic with a trunk per critic, and
a privileged critic with twin Q heads on one critic trunk (``--critic-trunks 1``). Rounds alternate the layouts, so a
change of load hits all three alike. ``--bf16`` adds each layout under ``torch.autocast("cpu", torch.bfloat16)``
(weights and optimiser state stay fp32), to see whether the CPU's bf16 units (AVX512-BF16 / AMX where present) pay
for the casts at these small matrix sizes.

    python benchmarks/learning/update_cost.py [--rounds 4] [--updates 5] [--bf16]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import device_update_rate  # beside this file: the shared synthetic replay batch

from macronav.envs.config import NODE_FEATURE_SETS, PRIVILEGED_FEATURES
from macronav.models.policy import policy_config
from macronav.rl.sac import PolicyModel, SACConfig, SACLearner

NODES, WINDOWS, WIDTH, TOKENS, TOKEN_DIM = 22, 8, 16, 64, 128
FEATURES = len(NODE_FEATURE_SETS["extended"])
LAYOUTS = {
    "shared trunk": dict(shared_trunk=True),
    "privileged, 2 critic trunks": dict(shared_trunk=False, privileged_critic=True, critic_trunks=2),
    "privileged, 1 critic trunk": dict(shared_trunk=False, privileged_critic=True, critic_trunks=1),
}


class CachedTokensOnly(torch.nn.Module):
    """A frozen encoder whose tokens are always cached in the batch, so it is never called."""

    frozen = True
    out_dim = TOKEN_DIM
    label = "cached tokens"

    def forward(self, context: torch.Tensor) -> torch.Tensor:
        raise RuntimeError("the batch carries cached tokens")


def synthetic_batch(rng: np.random.Generator) -> dict:
    return device_update_rate.synthetic_batch(
        np, rng, WINDOWS, WIDTH, FEATURES,
        {"burn_in": 2, "seq_len": 8, "tokens": (TOKENS, TOKEN_DIM), "privileged": len(PRIVILEGED_FEATURES)})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--updates", type=int, default=5, help="updates per layout and round")
    parser.add_argument("--bf16", action="store_true", help="also time each layout under bf16 autocast")
    args = parser.parse_args()
    if args.rounds < 1 or args.updates < 1:
        parser.error("--rounds and --updates must be >= 1")
    torch.set_num_threads(1)
    pc = policy_config("small", prior_weight=10.0, prior_kind="optimistic", prior_step_scale=8.5)
    learners = {}
    for name, layout in LAYOUTS.items():
        torch.manual_seed(0)
        model = PolicyModel(pc, FEATURES, NODES, 128, CachedTokensOnly())
        learners[name] = SACLearner(model, SACConfig(batch_size=WINDOWS, prior_kl=0.5, **layout))
    batch = synthetic_batch(np.random.default_rng(0))
    runs = [(name, name, False) for name in LAYOUTS]
    if args.bf16:
        runs += [(f"{name}, bf16 autocast", name, True) for name in LAYOUTS]
    times: dict[str, list[float]] = {label: [] for label, _, _ in runs}
    for _ in range(args.rounds):
        for label, name, bf16 in runs:
            start = time.process_time()
            for _ in range(args.updates):
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    learners[name].update(batch)
            times[label].append((time.process_time() - start) / args.updates * 1e3)
    print("| layout | CPU ms per update, per round | median |\n|---|---|---:|")
    for name, values in times.items():
        print(f"| {name} | {', '.join(f'{v:.0f}' for v in values)} | {np.median(values):.0f} |")


if __name__ == "__main__":
    main()
