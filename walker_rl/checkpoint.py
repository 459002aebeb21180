"""Checkpoints: written atomically, read without running code from the file.

A checkpoint is a ``torch.save`` of plain data only (tensors, numbers, strings, lists and
dicts), loaded with ``torch.load(weights_only=True)``, which refuses any pickled object that
would execute code. It records the run's resolved config so the actor can be rebuilt from it.
"""

from __future__ import annotations

import os
import pickle
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import torch

FORMAT = "walker-rl-checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """The file is not a usable checkpoint of this project; the message names it."""


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Writes ``state`` to ``path`` atomically: a crash mid-write leaves the old file intact."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "version": VERSION, **state}
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes the file private; match open()
        with os.fdopen(fd, "wb") as file:
            torch.save(payload, file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Reads a checkpoint safely; raises ``CheckpointError`` naming the file when it is not one."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path}: no such file")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except (pickle.UnpicklingError, zipfile.BadZipFile, RuntimeError, EOFError, OSError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise CheckpointError(
            f"checkpoint {path}: not a walker-rl checkpoint or unsafe to load ({reason[:160]})"
        ) from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: not a walker-rl checkpoint")
    if state.get("version") != VERSION:
        raise CheckpointError(
            f"checkpoint {path}: format version {state.get('version')} is not supported "
            f"(this walker-rl reads version {VERSION})"
        )
    return state


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
