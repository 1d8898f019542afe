"""The network part of a decision, without torch: an exported policy run by onnxruntime, or (for comparison) the
same checkpoint run by torch, or a classical baseline. Each carries its own episode state (the LSTM state).

All deciders share one call: ``decide(obs, view) -> (action, scores)`` with ``obs`` a NavEnv-format observation
(numpy, no batch axis), ``view`` an env-like object (only the baselines read it), ``scores`` float64 (K_max,)
action probabilities (0 on masked slots).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from macronav.maps.files import is_plain_file_name, read_json_file, require_regular_file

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


# Bounds on an exported policy folder from a stranger: the manifest is ~4 KB, the small policy's graph 1-3 MB.
MAX_MANIFEST_BYTES = 1 << 20
MAX_ONNX_BYTES = 2 << 30  # protobuf's limit for one serialised model
MAX_STATE_DIM = 1 << 16
INPUT_DTYPES = ("float32", "bool", "int64")


def read_manifest(directory: str | Path) -> dict[str, Any]:
    """The checked manifest of an exported policy folder: a regular JSON file of at most MAX_MANIFEST_BYTES whose
    ``onnx`` names a file inside the folder, with its inputs' dtypes and the LSTM state shape bounded.
    FileNotFoundError when there is none, ValueError naming the file and the field otherwise."""
    path = Path(directory) / MANIFEST
    if not path.exists():
        raise FileNotFoundError(f"{path}: no exported policy here (run `macronav export --policy checkpoint:PATH "
                                f"--out {directory}`)")
    manifest = read_json_file(path, MAX_MANIFEST_BYTES)
    if not isinstance(manifest, dict):
        raise ValueError(f"{path}: not a JSON object")
    if manifest.get("format") != FORMAT:
        raise ValueError(f"{path}: format {manifest.get('format')!r}, expected {FORMAT!r}")
    onnx = manifest.get("onnx")
    if not is_plain_file_name(onnx):
        raise ValueError(f"{path}: 'onnx' must name a file in this folder, got {onnx!r}")
    inputs = manifest.get("inputs")
    if not isinstance(inputs, list) or not all(
            isinstance(i, dict) and isinstance(i.get("name"), str) and i.get("dtype") in INPUT_DTYPES for i in inputs):
        raise ValueError(f"{path}: 'inputs' must be a list of {{name, dtype}} with dtype in {INPUT_DTYPES}")
    shape = manifest.get("state_shape")
    if not isinstance(shape, list) or not 1 <= len(shape) <= 4 or not all(
            isinstance(d, int) and not isinstance(d, bool) and 1 <= d <= MAX_STATE_DIM for d in shape):
        raise ValueError(f"{path}: 'state_shape' must be 1 to 4 integers in [1, {MAX_STATE_DIM}], got {shape!r}")
    if not isinstance(manifest.get("nav_config"), dict):
        raise ValueError(f"{path}: 'nav_config' must be a JSON object")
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
        graph = self.directory / self.manifest["onnx"]
        require_regular_file(graph, MAX_ONNX_BYTES)
        try:
            self.session = ort.InferenceSession(str(graph), options, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime's own exception types (InvalidProtobuf, Fail, ...) share no base
            raise ValueError(f"{graph}: onnxruntime cannot load it ({' '.join(str(err).split())[:300]})") from None
        specs = {s["name"]: s for s in self.manifest["inputs"]}
        missing = [i.name for i in self.session.get_inputs() if i.name not in specs]
        if missing or len(self.session.get_outputs()) != 3:
            raise ValueError(f"{graph}: does not match {MANIFEST} (inputs not in the manifest: {missing}; "
                             f"{len(self.session.get_outputs())} outputs, expected logits, state_h, state_c)")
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
