"""Checkpoints: written atomically, read without running code from the file.

A checkpoint is a ``torch.save`` of plain data only (tensors, numbers, strings, lists and
dicts), loaded with ``torch.load(weights_only=True)``, which refuses any pickled object that
would execute code. It records the run's resolved config so the actor can be rebuilt from it.
"""

from __future__ import annotations

import pickle
import pickletools
import re
import warnings
import zipfile
from pathlib import Path
from typing import Any

import torch

from walker_rl.atomic_files import replace_file

FORMAT = "walker-rl-checkpoint"
VERSION = 1
ZIP_MAGIC = b"PK\x03\x04"  # torch.save writes a zip archive (one pickle plus tensor files)


class CheckpointError(ValueError):
    """The file is not a usable checkpoint of this project; the message names it."""


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Writes ``state`` to ``path`` atomically: a crash mid-write leaves the old file intact."""
    payload = {"format": FORMAT, "version": VERSION, **state}
    return replace_file(path, lambda file: torch.save(payload, file), binary=True, fsync=True)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Reads a checkpoint safely; raises ``CheckpointError`` naming the file when it is not one.

    Each cause has its own message: a missing or unreadable file, a file that is not a torch
    checkpoint (text, a truncated or corrupt archive) and a pickle that would run code when
    loaded, which ``weights_only=True`` refuses before running any of it.
    """
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path}: no such file")
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path}: not a file")
    try:
        with open(path, "rb") as file:
            head = file.read(len(ZIP_MAGIC))
    except OSError as error:
        raise CheckpointError(
            f"checkpoint {path}: cannot read it ({error.strerror or type(error).__name__})"
        ) from None
    if not head:
        raise CheckpointError(f"checkpoint {path}: an empty file, not a torch checkpoint")
    if head == ZIP_MAGIC and not zipfile.is_zipfile(path):
        raise CheckpointError(
            f"checkpoint {path}: a truncated or corrupt torch checkpoint (its zip archive has no "
            "end record)"
        )
    if head == ZIP_MAGIC and not _has_torch_pickle(path):
        raise CheckpointError(
            f"checkpoint {path}: not a torch checkpoint (a zip archive without torch's data.pkl)"
        )
    if head != ZIP_MAGIC and head[0] != pickle.PROTO[0]:
        raise CheckpointError(
            f"checkpoint {path}: not a torch checkpoint (neither a zip archive nor a pickle)"
        )
    try:
        with warnings.catch_warnings():  # the one-line error below says what went wrong
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as error:
        # a pickle cut short can end inside a name, which the unpickler refuses as unknown
        if not _pickle_is_whole(path):
            raise CheckpointError(
                f"checkpoint {path}: a truncated or corrupt torch checkpoint (its pickle is cut "
                "short or malformed)"
            ) from None
        code = _refused_code(str(error))
        if code is not None:
            raise CheckpointError(
                f"checkpoint {path}: refused, it holds a pickled object whose loading would call "
                f"{code}; only tensors and plain data are loaded, and nothing in it was run"
            ) from None
        raise CheckpointError(
            f"checkpoint {path}: not a torch checkpoint the safe loader can read "
            f"({_unpickler_detail(str(error))})"
        ) from None
    except Exception as error:
        # weights_only runs no code from the file, so whatever damaged bytes make torch.load
        # raise (RuntimeError, EOFError, KeyError, ValueError, ...) the file is just unreadable
        raise CheckpointError(
            f"checkpoint {path}: a truncated or corrupt torch checkpoint ({_first_line(error)})"
        ) from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: a torch file, but not a walker-rl checkpoint")
    if state.get("version") != VERSION:
        raise CheckpointError(
            f"checkpoint {path}: format version {state.get('version')} is not supported "
            f"(this walker-rl reads version {VERSION})"
        )
    return state


# How torch's weights-only unpickler names what it refused to import, build or call
# (torch/_weights_only_unpickler.py); any other UnpicklingError is damage, not danger.
_REFUSALS = (
    re.compile(r"Unsupported global: GLOBAL (\S+)"),
    re.compile(r"unsupported GLOBAL (\S+)"),
    re.compile(r"reduce for unrecognized function (.+?)(?: which belongs to|$)"),
    re.compile(r"Can only create new object for .* but got (.+)$"),
    re.compile(r"Can only build .* but got (.+)$"),
)
_UNPICKLER_ERROR = "WeightsUnpickler error:"


def _refused_code(message: str) -> str | None:
    for line in message.splitlines():
        for pattern in _REFUSALS:
            match = pattern.search(line)
            if match:
                return match.group(1).strip()
    return None


def _unpickler_detail(message: str) -> str:
    """The unpickler's own reason inside torch's long "Weights only load failed" text."""
    _, found, rest = message.partition(_UNPICKLER_ERROR)
    lines = [line.strip() for line in (rest if found else message).splitlines() if line.strip()]
    return (lines[0] if lines else "unreadable pickle")[:160]


def _pickle_is_whole(path: Path) -> bool:
    """Whether the checkpoint's pickle parses to its STOP; read with pickletools, not run."""
    try:
        if zipfile.is_zipfile(path):
            with zipfile.ZipFile(path) as archive:
                name = next(n for n in archive.namelist() if n.endswith("data.pkl"))
                data = archive.read(name)
        else:
            data = path.read_bytes()
        for _ in pickletools.genops(data):
            pass
    except Exception:
        return False
    return True


def _has_torch_pickle(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as archive:
            return any(name.endswith("data.pkl") for name in archive.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return (text.splitlines()[0] if text else type(error).__name__)[:160]
