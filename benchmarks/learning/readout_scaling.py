"""Does a readout of the partial map predict the hidden cost better when it is fitted on more maps? The held-out R²
of ``log r`` (`map_readout_planner.py`: a node's true cost-to-go over its belief cost) against the number of probe
maps each readout is fitted on.

For each readout (ridge on the SSL tokens, on a random-init encoder's tokens, on raw pixels, on the no-map inputs;
with ``--cnn`` also the supervised CNN on the map) and each fraction of the probe data's fitting maps, the readout
is fitted on that many maps, drawn at random (``--repeats`` draws; one at the whole set), its ridge weight (the CNN:
its stopping point) chosen on the same inner fifth of the training maps as there, and scored on the same test maps.
The ridge grid runs to 1e8, past `map_readout_planner.py`'s 1e5, and the table says which weight each fit chose, so
that a choice at the grid's edge shows. A curve still rising at the whole set says more maps would help that
readout; a flat one says the limit is what the partial map shows, not how much of it the readout saw. Each fit also
reports its R² within snapshots (each snapshot's mean removed: how well it ranks one decision's candidates, which
is what a planner's choice depends on; `map_readout_planner.r_squared_within`).

    python benchmarks/learning/readout_scaling.py --data runs/probe/probe-data.npz \\
        --encoder checkpoints/encoder-small.pt --out results/learning/map-readout/scaling.json [--cnn]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

_spec = importlib.util.spec_from_file_location("map_readout_planner", Path(__file__).with_name("map_readout_planner.py"))
M = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(M)

RIDGE_WIDE = tuple(10.0 ** e for e in range(0, 9))
RIDGE_KINDS = {"ssl": "ssl", "scratch": "vit-scratch", "pixels": "none", "nomap": None}
FRACTIONS = (0.125, 0.25, 0.5, 1.0)


def maps_drawn(fraction: float, n_fitting: int) -> int:
    """How many of the ``n_fitting`` fitting maps a draw at ``fraction`` takes (at least one)."""
    return max(1, int(round(fraction * n_fitting)))


def map_subsets(data: dict, fraction: float, repeats: int, seed: int) -> list[np.ndarray]:
    """Node masks, one per draw: the nodes of :func:`maps_drawn` of the fitting maps (the training maps outside the
    inner fifth), drawn without replacement; one draw (all of them) at fraction 1."""
    test, inner = M.probe_split(data)
    groups = data["group"][data["node_sample"]]
    fitting = np.unique(groups[~test & ~inner])
    k = maps_drawn(fraction, len(fitting))
    draws = 1 if k == len(fitting) else repeats
    out = []
    for r in range(draws):
        chosen = np.random.default_rng([seed, r, k]).choice(fitting, size=k, replace=False)
        out.append(np.isin(groups, chosen))
    return out


def interval(values: list[float]) -> str:
    if len(values) == 1:
        return f"{values[0]:.3f}"
    return f"{np.mean(values):.3f} [{min(values):.3f}, {max(values):.3f}]"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="probe data (`macronav probe --make-data N`)")
    parser.add_argument("--encoder", required=True, help="the SSL encoder (encoder.pt of `macronav pretrain`)")
    parser.add_argument("--fractions", default=",".join(map(str, FRACTIONS)),
                        help="comma-separated shares of the fitting maps, each in (0, 1]")
    parser.add_argument("--repeats", type=int, default=3, help="random draws of maps per fraction below 1")
    parser.add_argument("--kinds", default=",".join(RIDGE_KINDS), help=f"ridge readouts, from {sorted(RIDGE_KINDS)}")
    parser.add_argument("--within", action="store_true",
                        help="fit the ridge readouts on snapshot-centred features and log r (each snapshot's mean "
                             "removed): trained to rank one decision's candidates, not to predict log r")
    parser.add_argument("--cnn", action="store_true", help="also the supervised CNN readout (~15 min per fit at 1)")
    parser.add_argument("--cnn-epochs", type=int, default=3)
    parser.add_argument("--out", required=True, help="JSON file for the results (a Markdown table goes to stdout)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        fractions = [float(f) for f in args.fractions.split(",") if f.strip()]
    except ValueError:
        parser.error(f"--fractions: not a comma-separated list of numbers: {args.fractions!r}")
    if not fractions or any(not 0 < f <= 1 for f in fractions):
        parser.error(f"--fractions: each must be in (0, 1], got {args.fractions!r}")
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    if not set(kinds) <= set(RIDGE_KINDS):
        parser.error(f"--kinds: unknown {sorted(set(kinds) - set(RIDGE_KINDS))}; choose from {sorted(RIDGE_KINDS)}")
    if args.repeats < 1 or args.cnn_epochs < 1:
        parser.error("--repeats and --cnn-epochs must be >= 1")

    from macronav.ssl.probe import load_probe_data  # noqa: PLC0415

    torch.set_num_threads(1)
    try:
        data = load_probe_data(args.data)
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    test, inner = M.probe_split(data)
    y = M.log_ratio(data["node_ratio"])
    n_maps = len(np.unique(data["group"][data["node_sample"]][~test & ~inner]))
    subsets = {f: map_subsets(data, f, args.repeats, args.seed) for f in fractions}
    results: dict = {"data": args.data, "fitting_maps": n_maps, "fractions": fractions, "ridge_grid": RIDGE_WIDE,
                     "within": args.within, "readouts": {}}
    for kind in kinds:
        t0 = time.perf_counter()
        spec = RIDGE_KINDS[kind]
        readout = M.Readout(f"ssl:{args.encoder}" if spec == "ssl" else spec, data, seed=args.seed, fit=False)
        x = readout.features(data, data["context"])
        target = y
        if args.within:
            x, target = M.centred_within(x, data["node_sample"]), M.centred_within(y, data["node_sample"])
        rows = []
        for f in fractions:
            for mask in subsets[f]:
                weight, model, r2 = M.fit_ridge_readout(x, target, test, inner, fit=mask, weights=RIDGE_WIDE)
                within = M.r_squared_within(y[test], M.predict(model, x[test]), data["node_sample"][test])
                if args.within:  # the fit's own R² is on centred log r already: the pooled one does not apply
                    r2 = None
                rows.append({"fraction": f, "maps": maps_drawn(f, n_maps), "r2": r2, "r2_within": within,
                             "chosen": weight})
        results["readouts"][kind] = {"rows": rows, "seconds": round(time.perf_counter() - t0, 1)}
        print(f"{kind}: " + "; ".join(f"{r['maps']} maps R² {'–' if r['r2'] is None else format(r['r2'], '.3f')}, "
                                      f"within snapshots {r['r2_within']:.3f} (ridge {r['chosen']:g})" for r in rows),
              flush=True)
    if args.cnn:
        t0 = time.perf_counter()
        crops = M.goal_frame_crops(data["context"], data["node_sample"], data["node_pix"], data["node_dir"])
        rows = []
        for f in fractions:
            for mask in subsets[f]:
                cnn = M.CnnReadout(data, epochs=args.cnn_epochs, seed=args.seed, fit=mask, crops=crops,
                                   log=lambda line: None)
                rows.append({"fraction": f, "maps": maps_drawn(f, n_maps), "r2": cnn.r2, "r2_within": cnn.r2_within,
                             "chosen": cnn.epoch})
                print(f"cnn: {rows[-1]['maps']} maps R² {cnn.r2:.3f}, within snapshots {cnn.r2_within:.3f} "
                      f"(epoch {cnn.epoch:.2f})", flush=True)
        results["readouts"]["cnn"] = {"rows": rows, "seconds": round(time.perf_counter() - t0, 1)}

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2))
    maps = [maps_drawn(f, n_maps) for f in fractions]
    score = "r2_within" if args.within else "r2"
    print(f"\nR² of log r{' within snapshots' if args.within else ''} on the probe's test maps, by fitting maps "
          f"(mean [min, max] over {args.repeats} draws; chosen ridge weights or CNN epochs in brackets)\n")
    print("| readout | " + " | ".join(f"{m} maps" for m in maps) + " |")
    print("|---|" + "---:|" * len(maps))
    for kind, entry in results["readouts"].items():
        cells = []
        for f in fractions:
            rows = [r for r in entry["rows"] if r["fraction"] == f]
            chosen = sorted({f"{r['chosen']:g}" for r in rows})
            cells.append(f"{interval([r[score] for r in rows])} ({', '.join(chosen)})")
        print(f"| {kind} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
