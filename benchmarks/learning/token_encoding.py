"""CPU milliseconds per observation (one thread) to encode the context maps a rollout worker caches as tokens for a
frozen encoder, three ways: one observation per call (the workers' first way), one batch of ``--envs`` observations
per call (what ``RolloutWorker._with_tokens`` does), and that batch on NHWC (channels-last) input with the weights
converted likewise (what the workers do for the ResNets). Encoders: ``resnet18``, ``resnet34`` (random init) and the
small ViT (``vit-scratch``, the SSL encoder's architecture), at the policy's 128 px context. Rounds alternate the
ways, so a change of load hits all alike; each prints the median over rounds and its ratio to the single way.

    python benchmarks/learning/token_encoding.py [--rounds 12] [--envs 4] [--encoders resnet34,resnet18,vit-scratch]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time

import torch

from macronav.models.registry import build_context_branch

SIZE = 128


def per_observation_ms(fn, batch: torch.Tensor) -> float:
    start = time.perf_counter()
    fn(batch)
    return (time.perf_counter() - start) * 1e3 / batch.shape[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=12, help="timed rounds per way (after 2 untimed ones)")
    parser.add_argument("--envs", type=int, default=4, help="environments per worker: the batch of one call")
    parser.add_argument("--encoders", default="resnet34,resnet18,vit-scratch", help="comma-separated encoder specs")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.envs < 1:
        parser.error("--rounds and --envs must be >= 1")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    print(f"CPU ms per observation, one thread, {SIZE} px context, median of {args.rounds} rounds; "
          f"batch = {args.envs} observations")
    print("| encoder | single | batch | batch, channels-last | speed-up, batch | speed-up, batch + channels-last |")
    print("|---|---:|---:|---:|---:|---:|")
    for spec in args.encoders.split(","):
        try:
            branch = build_context_branch(spec, preset="small", context_size=SIZE, freeze=True)
        except ValueError as err:
            print(f"token_encoding.py: --encoders: {err}", file=sys.stderr)
            return 2
        nhwc = copy.deepcopy(branch)
        nhwc.encoder.to(memory_format=torch.channels_last)
        one = torch.rand(1, 1, SIZE, SIZE) * 2 - 1
        batch = torch.rand(args.envs, 1, SIZE, SIZE) * 2 - 1
        ways = {
            "single": (branch, one),
            "batch": (branch, batch),
            "batch, channels-last": (lambda x: nhwc(x.contiguous(memory_format=torch.channels_last)), batch),
        }
        times: dict[str, list[float]] = {name: [] for name in ways}
        with torch.inference_mode():
            for round_index in range(args.rounds + 2):
                for name, (fn, x) in ways.items():
                    ms = per_observation_ms(fn, x)
                    if round_index >= 2:
                        times[name].append(ms)
        med = {name: sorted(v)[len(v) // 2] for name, v in times.items()}
        print(f"| {spec} | {med['single']:.1f} | {med['batch']:.1f} | {med['batch, channels-last']:.1f} | "
              f"{med['single'] / med['batch']:.2f}x | {med['single'] / med['batch, channels-last']:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
