"""``macronav export``: a trained policy as an ONNX decision plus a JSON manifest (torch needed here only).

    macronav export --policy checkpoint:checkpoints/small-ssl.pt --out out/policy-small

writes ``DIR/macronav-policy.onnx`` (context encoder + actor in one graph) and ``DIR/macronav-policy.json``.

The ONNX graph is one decision at batch size 1: the observation fields the model consumes (leading batch axis,
no time axis) plus the LSTM state ``state_h``, ``state_c`` (each ``(1, 1, d)``) as inputs; ``logits`` ``(1, K)``
(unmasked, as ``PolicyModel.forward`` returns them) and the next ``state_h_out``, ``state_c_out`` as outputs.
The caller carries the state from one decision to the next and zeroes it for a new goal; the greedy action is
the argmax of the logits over ``action_mask``.

The manifest holds what a robot needs to rebuild the observation without torch: the ``NavConfig`` fields that
define observations, node and goal feature names in order, the normalisation, every ONNX input's name, shape and
dtype, the encoder label, the checkpoint's sha256 and the opset / library versions.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import platform
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from macronav._atomic import atomic_write
from macronav.deploy.runtime import FORMAT, MANIFEST

ONNX_FILE = "macronav-policy.onnx"
OPSET = 18
MIN_OPSET = 18  # torch's exporter writes opset 18 natively; lower ones go through onnx's converter, which fails here
STATE_INPUTS = ("state_h", "state_c")
STATE_OUTPUTS = ("state_h_out", "state_c_out")
# NavConfig fields the observation builder reads beyond macronav.envs.config.OBSERVATION_FIELDS.
EXTRA_OBSERVATION_FIELDS = ("success_radius_m",)


def observation_field_names() -> tuple[str, ...]:
    """NavConfig fields that define an observation (shared list of the env config, plus what the builder reads)."""
    from macronav.envs import config as env_config  # noqa: PLC0415

    names = tuple(getattr(env_config, "OBSERVATION_FIELDS", ()))
    return names + tuple(n for n in EXTRA_OBSERVATION_FIELDS if n not in names)


def model_fields(model: Any, observation_keys: list[str]) -> list[str]:
    """Observation keys the model consumes: ``model.observation_fields`` when the model declares them, else every
    observation key (an unused input costs nothing and keeps the export generic)."""
    declared = getattr(model, "observation_fields", None)
    if declared:
        missing = [k for k in declared if k not in observation_keys]
        if missing:
            raise ValueError(f"the model consumes {missing}, which the observation does not have")
        return list(declared)
    return [k for k in observation_keys if k != "context_tokens"]


def example_observation(nav_config: Any) -> dict[str, np.ndarray]:
    """A valid observation of ``nav_config``'s shapes (zeros, a robot and three candidates, a goal slot)."""
    from macronav.envs import NavEnv  # noqa: PLC0415

    space = NavEnv(nav_config).observation_space
    obs = {}
    for key, sub in space.spaces.items():
        obs[key] = np.zeros(sub.shape, dtype=sub.dtype)
    k = nav_config.max_nodes
    if "node_mask" in obs:
        obs["node_mask"][:4] = 1
        obs["node_mask"][k - 1] = 1
    if "action_mask" in obs:
        obs["action_mask"][1:4] = 1
    if "adjacency" in obs:
        obs["adjacency"][:4, :4] = 1
    if "nodes" in obs:
        obs["nodes"][:4] = np.linspace(-1, 1, obs["nodes"][:4].size, dtype=np.float32).reshape(4, -1)
    return obs


def _decision_module(model: Any, fields: list[str]):
    import torch  # noqa: PLC0415

    class _Decision(torch.nn.Module):
        """One decision at batch 1: field tensors (1, ...) and the LSTM state -> logits (1, K), next state."""

        def __init__(self) -> None:
            super().__init__()
            self.model = model

        def forward(self, *inputs):
            obs = {name: value.unsqueeze(1) for name, value in zip(fields, inputs)}  # (B, T=1, ...)
            h, c = inputs[len(fields)], inputs[len(fields) + 1]
            logits, state = self.model(obs, (h, c))
            if state is None:  # a model without an LSTM: the state passes through unchanged
                state = (h, c)
            return logits[:, 0], state[0], state[1]

    return _Decision().eval()


def initial_state(model: Any) -> tuple[Any, Any]:
    """Zero LSTM state for batch 1: ``model.initial_state(1)`` when the model has one, else zeros (1, 1, d)."""
    import torch  # noqa: PLC0415

    if hasattr(model, "initial_state"):
        state = model.initial_state(1)
        if state is not None:
            return state
    d = int(model.policy_config.embed_dim)
    return torch.zeros(1, 1, d), torch.zeros(1, 1, d)


def torch_inputs(obs: dict[str, np.ndarray], fields: list[str]) -> list[Any]:
    """Observation fields (no batch axis) -> batch-1 tensors with the model's dtypes (``obs_to_tensors``)."""
    from macronav.rl.sac import obs_to_tensors  # noqa: PLC0415

    tensors = obs_to_tensors({k: np.asarray(obs[k])[None] for k in fields})
    return [tensors[k] for k in fields]


def export_model(model: Any, nav_config: Any, out_dir: str | Path, *, encoder_label: str = "",
                 source: str | Path | None = None, opset: int = OPSET) -> dict[str, Any]:
    """Export ``model`` (a ``PolicyModel``) for observations of ``nav_config``; returns the manifest written.

    ValueError for an opset outside ``MIN_OPSET`` .. onnx's newest, or when the graph written is not of that opset."""
    import onnx  # noqa: PLC0415
    import torch  # noqa: PLC0415

    from macronav.envs.config import GOAL_FEATURES, NODE_FEATURE_SETS  # noqa: PLC0415
    from macronav.models.checkpoint import sha256_file  # noqa: PLC0415

    newest = onnx.defs.onnx_opset_version()
    if isinstance(opset, bool) or not isinstance(opset, int) or not MIN_OPSET <= opset <= newest:
        raise ValueError(f"--opset must be an integer in {MIN_OPSET}..{newest} (this onnx's newest), got {opset!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    obs = example_observation(nav_config)
    fields = model_fields(model, list(obs))
    inputs = torch_inputs(obs, fields)
    h0, c0 = initial_state(model)
    module = _decision_module(model, fields)
    names_in = list(fields) + list(STATE_INPUTS)
    names_out = ["logits", *STATE_OUTPUTS]
    logging.getLogger("torch.onnx._internal.exporter._registration").setLevel(logging.ERROR)  # no torchvision
    with torch.no_grad(), warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        # the exporter's progress lines and its notes on LSTM weights / cached tensors turned into constants
        warnings.simplefilter("ignore")
        torch.onnx.export(module, (*inputs, h0, c0), str(out / ONNX_FILE), input_names=names_in,
                          output_names=names_out, opset_version=opset, dynamo=True, external_data=False,
                          optimize=True, verify=False, verbose=False)
    graph = onnx.load(str(out / ONNX_FILE))
    onnx.checker.check_model(graph)
    written = [o.version for o in graph.opset_import if o.domain in ("", "ai.onnx")]
    if written != [opset]:  # the manifest must name the opset the graph really has
        raise ValueError(f"the exporter wrote opset {written}, not the requested {opset}")
    kept = {i.name for i in graph.graph.input}
    np_dtype = {torch.float32: "float32", torch.bool: "bool", torch.int64: "int64"}
    specs = [{"name": n, "shape": list(t.shape), "dtype": np_dtype[t.dtype], "used": n in kept}
             for n, t in zip(names_in, [*inputs, h0, c0])]
    cfg = nav_config.to_dict()
    import onnxruntime  # noqa: PLC0415

    manifest = {
        "format": FORMAT,
        "onnx": ONNX_FILE,
        "nav_config": {k: cfg[k] for k in observation_field_names() if k in cfg},
        "training_env_config": cfg,  # the whole training NavConfig (the simulator's settings, for evaluation)
        "node_features": list(NODE_FEATURE_SETS[getattr(nav_config, "node_features", "paper")]),
        "goal_features": list(GOAL_FEATURES),
        "normalisation": {
            "context": {"free": 1.0, "unknown": 0.0, "occupied": -1.0, "window_m": cfg["context_window_m"],
                        "size_px": cfg["context_size"]},
            "utility_norm": cfg["utility_norm"],
            "goal_distance_clip_m": cfg["goal_distance_clip_m"],
            "context_xy": "(node - robot) / (context_window_m / 2), clipped to [-1, 1]",
        },
        "inputs": specs,
        "outputs": names_out,
        "observation_fields": fields,
        "state_shape": list(h0.shape),
        "max_nodes": int(nav_config.max_nodes),
        "encoder_label": encoder_label,
        "uses_context": bool(getattr(model, "uses_context", True)),
        "source": {"path": str(source) if source else None,
                   "sha256": sha256_file(source) if source else None},
        "opset": opset,
        "versions": {"torch": torch.__version__, "onnx": onnx.__version__, "onnxruntime": onnxruntime.__version__,
                     "python": platform.python_version(), "macronav": _macronav_version()},
    }
    with atomic_write(out / MANIFEST, "w") as f:  # written last: a folder with a manifest holds a whole export
        f.write(json.dumps(manifest, indent=2) + "\n")
    return manifest


def _macronav_version() -> str:
    try:
        from importlib.metadata import version  # noqa: PLC0415

        return version("macronav")
    except Exception:  # noqa: BLE001 - an uninstalled tree
        return "unknown"


def export_checkpoint(path: str | Path, out_dir: str | Path, opset: int = OPSET) -> dict[str, Any]:
    """Export a SAC checkpoint (``best.pt`` / ``final.pt`` / ``last.pt``) of the navigation environment."""
    from macronav.rl.agent import CheckpointPolicy  # noqa: PLC0415

    policy = CheckpointPolicy(path)
    nav = policy.nav_config
    if nav is None:
        raise ValueError(f"{path}: trained on the {policy.env_kind!r} environment, not the navigation one")
    return export_model(policy.model, nav, out_dir, encoder_label=policy.label, source=path, opset=opset)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True, help="checkpoint:PATH (a macronav train checkpoint)")
    parser.add_argument("--out", required=True, type=Path, help="output folder (ONNX + macronav-policy.json)")
    parser.add_argument("--opset", type=int, default=OPSET, help=f"ONNX opset (default {OPSET})")
    parser.add_argument("--check", type=int, default=20,
                        help="compare onnxruntime with torch on this many observations after export (0: skip)")


def run(args: argparse.Namespace) -> int:
    """Input errors raise ValueError or OSError, which ``macronav.cli`` prints as one line on stderr (exit 2)."""
    spec = args.policy
    if not spec.startswith("checkpoint:"):
        raise ValueError(f"--policy must be checkpoint:PATH, got {spec!r}")
    path = spec.split(":", 1)[1]
    manifest = export_checkpoint(path, args.out, opset=args.opset)
    print(f"wrote {args.out / manifest['onnx']} and {args.out / MANIFEST} (opset {manifest['opset']}, "
          f"encoder: {manifest['encoder_label'] or 'none'})")
    if args.check > 0:
        from macronav.deploy.verify import compare_on_env  # noqa: PLC0415

        report = compare_on_env(path, args.out, steps=args.check)
        print(f"check: {report['steps']} observations, max |logit diff| {report['max_abs_diff']:.2e}, "
              f"greedy actions equal: {report['actions_equal']}")
        if not report["actions_equal"] or report["max_abs_diff"] > 1e-4:
            return 1
    return 0
