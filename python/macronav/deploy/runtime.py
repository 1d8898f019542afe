"""The network part of a decision, without torch: an exported policy run by onnxruntime, or (for comparison) the
same checkpoint run by torch, or a classical baseline. Each carries its own episode state (the LSTM state).

All deciders share one call: ``decide(obs, view) -> (action, scores)`` with ``obs`` a NavEnv-format observation
(numpy, no batch axis), ``view`` an env-like object (only the baselines read it), ``scores`` float64 (K_max,)
action probabilities (0 on masked slots).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

MANIFEST = "macronav-policy.json"
FORMAT = "macronav-policy-onnx-v1"


def masked_argmax(logits: np.ndarray, mask: np.ndarray) -> int:
    """Greedy action: the highest logit among ``mask``'s slots (ties: lowest index, as ``torch.argmax``)."""
    masked = np.where(np.asarray(mask, dtype=bool), logits, -np.inf)
    return int(np.argmax(masked))


def masked_softmax(logits: np.ndarray, mask: np.ndarray) -> np.ndarray:
    mask = np.asarray(mask, dtype=bool)
    out = np.zeros(len(logits))
    if mask.any():
        z = logits[mask].astype(np.float64)
        z = np.exp(z - z.max())
        out[mask] = z / z.sum()
    return out


def read_manifest(directory: str | Path) -> dict[str, Any]:
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no exported policy here (run `macronav export --policy checkpoint:PATH "
                                f"--out {directory}`)")
    manifest = json.loads(path.read_text())
    if manifest.get("format") != FORMAT:
        raise ValueError(f"{path}: format {manifest.get('format')!r}, expected {FORMAT!r}")
    return manifest


class OnnxDecider:
    """An exported policy (``macronav export``) run by onnxruntime on one thread."""

    kind = "onnxruntime"

    def __init__(self, directory: str | Path, threads: int = 1) -> None:
        import onnxruntime as ort  # noqa: PLC0415

        self.directory = Path(directory)
        self.manifest = read_manifest(directory)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(str(self.directory / self.manifest["onnx"]), options,
                                            providers=["CPUExecutionProvider"])
        specs = {s["name"]: s for s in self.manifest["inputs"]}
        self._inputs = [(i.name, np.dtype(specs[i.name]["dtype"])) for i in self.session.get_inputs()]
        self._state_shape = tuple(self.manifest["state_shape"])
        self.fields = [n for n, _ in self._inputs if not n.startswith("state_")]
        self.reset()

    def reset(self) -> None:
        self.state = (np.zeros(self._state_shape, np.float32), np.zeros(self._state_shape, np.float32))

    def logits(self, obs: dict[str, Any]) -> np.ndarray:
        """Unmasked logits (K_max,) of ``obs``; advances the LSTM state."""
        feed = {}
        for name, dtype in self._inputs:
            if name == "state_h":
                feed[name] = self.state[0]
            elif name == "state_c":
                feed[name] = self.state[1]
            else:
                feed[name] = np.asarray(obs[name]).astype(dtype, copy=False)[None]
        logits, h, c = self.session.run(None, feed)
        self.state = (h, c)
        return logits[0]

    def decide(self, obs: dict[str, Any], view: Any = None) -> tuple[int, np.ndarray]:
        logits = self.logits(obs)
        return masked_argmax(logits, obs["action_mask"]), masked_softmax(logits, obs["action_mask"])


class TorchDecider:
    """The checkpoint itself run by torch (``CheckpointPolicy``, one thread): the reference for equality and
    latency. Imports torch."""

    kind = "torch"

    def __init__(self, path: str | Path | None = None, *, model: Any = None, nav_config: Any = None) -> None:
        import torch  # noqa: PLC0415

        if model is None:
            from macronav.rl.agent import CheckpointPolicy  # noqa: PLC0415

            policy = CheckpointPolicy(path)
            model, nav_config = policy.model, policy.nav_config
        torch.set_num_threads(1)  # one decision at a time: intra-op threads only add overhead (as CheckpointPolicy)
        self.model = model.eval()
        self.nav_config = nav_config
        self._fields: list[str] | None = None
        self.reset()

    def reset(self) -> None:
        self.state = None

    def decide(self, obs: dict[str, Any], view: Any = None) -> tuple[int, np.ndarray]:
        import torch  # noqa: PLC0415

        from macronav.deploy.export import model_fields  # noqa: PLC0415
        from macronav.rl.sac import obs_to_tensors  # noqa: PLC0415

        model = self.model
        if self._fields is None:
            self._fields = model_fields(model, list(obs))
        fields = self._fields
        batch = obs_to_tensors({k: np.asarray(obs[k])[None, None] for k in fields})
        with torch.no_grad():
            logits, self.state = model(batch, self.state)
        logits = logits[0, 0].numpy()
        return masked_argmax(logits, obs["action_mask"]), masked_softmax(logits, obs["action_mask"])


class BaselineDecider:
    """A classical baseline of ``macronav.baselines`` (e.g. ``optimistic``) on the planner's env-like view."""

    kind = "baseline"

    def __init__(self, name: str) -> None:
        from macronav.baselines import make_policy  # noqa: PLC0415

        self.name = name
        self.policy = make_policy(name)
        self._started = False

    def reset(self) -> None:
        self._started = False

    def decide(self, obs: dict[str, Any], view: Any = None) -> tuple[int, np.ndarray]:
        if not self._started:
            self.policy.reset(view)
            self._started = True
        action = int(self.policy.act(obs, view))
        scores = np.zeros(len(obs["action_mask"]))
        scores[action] = 1.0
        return action, scores


def finite(value: float) -> bool:
    return isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(float(value))
