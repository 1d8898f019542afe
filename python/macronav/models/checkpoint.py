"""Checkpoint files: atomic writes and reads that fail with a clear error naming the file."""

from __future__ import annotations

import hashlib
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from macronav._atomic import atomic_write


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# Largest checkpoint read (bytes): far above the paper-size model (~0.2 GB with optimiser state), so a stray
# multi-gigabyte file is refused instead of being loaded whole into memory.
MAX_CHECKPOINT_BYTES = 4 << 30


def atomic_torch_save(obj: object, path: str | Path) -> None:
    """``torch.save`` to ``path`` atomically: a crash mid-write leaves the previous file intact."""
    with atomic_write(path) as f:
        torch.save(obj, f)


def _short_reason(err: BaseException) -> str:
    """One line for a failed load; torch's weights-only refusal is a page of advice around one useful line."""
    text = str(err)
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if "WeightsUnpickler error:" in line:
            reason = line.split("WeightsUnpickler error:", 1)[1].strip().split(". Please use", 1)[0]
            if not reason:  # the reason can be on the next non-empty line
                reason = next((rest.strip() for rest in lines[i + 1:] if rest.strip()), "")
            if reason.startswith("Unsupported operand"):  # not a pickle stream at all: text, another format
                return f"not a torch checkpoint file ({reason[:200]})"
            return f"refused by the weights-only loader, it holds more than tensors and plain data: {reason[:300]}"
    first = text.strip().splitlines()[0] if text.strip() else ""
    first = first.split(". ", 1)[0]  # torch's long explanations follow the first sentence
    return f"{type(err).__name__}: {first[:300]}"


def check_checkpoint_file(path: str | Path, what: str = "checkpoint") -> Path:
    """``path`` as a Path once it is a regular file of at most MAX_CHECKPOINT_BYTES: FileNotFoundError when missing,
    ValueError naming it for a directory, FIFO (reading would block) or device (``/dev/zero``: endless), or a file
    too large to load."""
    path = Path(path)
    if not path.is_file():
        if path.exists():
            raise ValueError(f"{path}: not a regular file, so not a {what}")
        raise FileNotFoundError(f"{what} not found: {path}")
    size = path.stat().st_size
    if size > MAX_CHECKPOINT_BYTES:
        raise ValueError(f"{path}: {size} bytes, over the {what} limit of {MAX_CHECKPOINT_BYTES} bytes")
    return path


# torch.save writes a zip archive; files of torch < 1.6 are a pickle stream (protocol 2 starts with 0x80).
_TORCH_FILE_HEADS = (b"PK\x03\x04", b"\x80")


def read_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Load a checkpoint dict with ``weights_only=True`` (no arbitrary code runs).

    Raises FileNotFoundError for a missing file and ValueError naming it when it is not a regular file, is over
    MAX_CHECKPOINT_BYTES, is corrupt, holds anything but tensors and plain data, or is not a dict.
    """
    path = check_checkpoint_file(path)
    with path.open("rb") as f:
        head = f.read(4)
    if not head.startswith(_TORCH_FILE_HEADS):  # before torch, whose errors on other formats say nothing useful
        found = "an empty file" if not head else f"it starts with {head!r}"
        raise ValueError(f"{path}: not a readable checkpoint (not a torch checkpoint file: {found}, "
                         f"neither a zip archive nor a pickle stream)")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError, OSError, KeyError,
            TypeError, AttributeError, IndexError) as err:  # weights_only refuses anything but tensors and plain data
        raise ValueError(f"{path}: not a readable checkpoint ({_short_reason(err)})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a MacroNav checkpoint (top level is {type(data).__name__}, not a dict)")
    return data


# Bounds on architecture metadata, checked before anything is built: even on the meta device, a network of 10**7
# layers takes minutes to construct. Far above any real model (the paper's ViT has depth 12, the policy 2 layers).
MAX_META_INT = 1 << 16
MAX_META_COUNT = 256
_COUNT_KEYS = ("depth", "num_layers", "layers", "num_heads", "heads")


def check_metadata_sizes(meta: Any, path: str | Path, where: str = "model", key: str = "") -> None:
    """ValueError naming ``path`` and the field when an integer in architecture metadata is beyond any real
    model (counts of layers and heads above MAX_META_COUNT, other sizes above MAX_META_INT)."""
    if isinstance(meta, bool):
        return
    if isinstance(meta, int):
        limit = MAX_META_COUNT if key in _COUNT_KEYS else MAX_META_INT
        if abs(meta) > limit:
            raise ValueError(f"{path}: {where} = {meta} is beyond any real model (limit {limit})")
    elif isinstance(meta, dict):
        for k, value in meta.items():
            check_metadata_sizes(value, path, f"{where}.{k}", str(k))
    elif isinstance(meta, (list, tuple)):
        for i, value in enumerate(meta):
            check_metadata_sizes(value, path, f"{where}[{i}]", key)
