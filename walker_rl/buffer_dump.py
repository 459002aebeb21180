"""The replay buffer dump beside the checkpoints (``checkpoint.save_buffer=true``).

``save_buffer`` replaces the old dump only once the new one is complete, so a crash at any
step leaves a loadable one; ``load_buffer`` finds the dump that belongs to a checkpoint and
refuses one whose loading could run code from the files.
"""

from __future__ import annotations

import fnmatch
import json
import pickletools
import shutil
import warnings
from pathlib import Path

from tensordict import TensorDict
from torchrl.data import TensorDictReplayBuffer

from walker_rl.checkpoint import CheckpointError

# What a dump of this project's buffers holds: memory-mapped tensors with their JSON metadata,
# the samplers' JSON state and priorities (read with ``weights_only=True``), and TorchRL's
# prefetch-queue pickle. TorchRL reads that pickle with ``pickle.load``, and tensordict reads a
# non-tensor field's ``pickle.pkl`` the same way: both would run code a crafted file holds.
PLAIN_DATA_FILES = ("*.memmap", "*.json", "frames.txt", "priority.pt")
PICKLED_FILES = ("prefetch.pkl",)
# pickle opcodes that import, construct or call something; a pickle without any is plain data
_CODE_OPCODES = frozenset(
    {
        "GLOBAL",
        "STACK_GLOBAL",
        "INST",
        "OBJ",
        "REDUCE",
        "NEWOBJ",
        "NEWOBJ_EX",
        "BUILD",
        "EXT1",
        "EXT2",
        "EXT4",
        "PERSID",
        "BINPERSID",
    }
)


def save_buffer(buffer: TensorDictReplayBuffer, path: Path, frames: int) -> None:
    """Dumps the replay buffer beside the checkpoints, replacing the old dump only when done.

    The dump records the frame count of the ``last.pt`` written with it in ``frames.txt``,
    written last (so a dump without it is incomplete), and a resume never pairs a checkpoint
    with a buffer from another moment. A crash at any step leaves each complete dump in one of
    ``path``, ``.NAME.tmp`` (written, not yet moved) or ``.NAME.old`` (replaced, not yet
    removed); ``load_buffer`` looks in all three.
    """
    tmp, old = (path.with_name(f".{path.name}.{suffix}") for suffix in ("tmp", "old"))

    def remove(dump: Path) -> None:
        if dump.is_symlink():  # a link planted here: never write into its target
            dump.unlink()
            return
        # frames.txt first, so that a dump removed halfway never looks complete
        (dump / "frames.txt").unlink(missing_ok=True)
        shutil.rmtree(dump, ignore_errors=True)

    remove(tmp)
    buffer.dumps(tmp)
    stamp = tmp / ".frames.txt.tmp"
    stamp.write_text(str(frames))
    stamp.replace(tmp / "frames.txt")
    # last.pt already records these frames, so an older dump can no longer be resumed from;
    # and a leftover .old (an earlier save cut short) would block the rename below
    remove(old)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    remove(old)


def load_buffer(buffer: TensorDictReplayBuffer, path: Path, frames: int) -> Path | None:
    """Loads the dump written with the checkpoint at ``frames``; returns where it was found.

    Besides ``path`` it looks where ``save_buffer`` leaves a dump when cut short
    (``.NAME.tmp``, ``.NAME.old``). Only a complete dump (one with ``frames.txt``) of exactly
    ``frames`` is loaded; with none, the buffer stays empty and a warning says why. A dump
    whose loading could run code raises ``CheckpointError`` (``refuse_code``), reading nothing.
    """
    saved_at = _complete_dumps(path)
    for dump, saved in saved_at.items():
        if saved != str(frames):
            continue
        refuse_code(dump)
        try:
            buffer.loads(dump)
        except Exception as error:
            buffer.empty()
            warnings.warn(
                f"{dump}: cannot load this replay buffer dump ({type(error).__name__}: {error})",
                stacklevel=2,
            )
            continue
        return dump
    if str(frames) in saved_at.values():
        return None  # the failed loads warned already
    if not saved_at:
        warnings.warn(
            f"{path} holds no replay buffer dump (the run was saved without "
            "checkpoint.save_buffer=true); starting with an empty replay buffer",
            stacklevel=2,
        )
    else:
        warnings.warn(
            f"{path} was saved at frame {', '.join(sorted(set(saved_at.values())))}, the "
            f"checkpoint at frame {frames}; starting with an empty replay buffer",
            stacklevel=2,
        )
    return None


def _complete_dumps(path: Path) -> dict[Path, str]:
    """Each complete dump where ``save_buffer`` may have left one, with its ``frames.txt``."""
    saved_at: dict[Path, str] = {}
    for dump in (path, *(path.with_name(f".{path.name}.{s}") for s in ("tmp", "old"))):
        try:
            saved_at[dump] = (dump / "frames.txt").read_text().strip()
        except OSError:
            continue
    return saved_at


def refuse_code_in_dumps(path: Path, frames: int) -> None:
    """``refuse_code`` for every dump ``load_buffer(buffer, path, frames)`` may load."""
    for dump, saved in _complete_dumps(path).items():
        if saved == str(frames):
            refuse_code(dump)


def refuse_code(dump: Path) -> None:
    """Raises ``CheckpointError`` naming the first file of ``dump`` whose loading could run code.

    Only the files a dump of this project holds pass (``PLAIN_DATA_FILES``), and the pickles
    TorchRL writes into it (``PICKLED_FILES``) only when ``pickletools`` finds no opcode in them
    that imports or calls anything. A tensordict ``meta.json`` must describe a plain
    ``TensorDict`` of tensors (its ``_type`` picks the class that loads the folder, and some
    classes call a method the file names), and the storage must not be a pytree (whose
    metadata names paths to read). Nothing is unpickled here.
    """
    for file in sorted(dump.rglob("*")):
        name = file.relative_to(dump)
        if file.is_symlink():  # its target, which rglob does not look into, would be read
            raise CheckpointError(
                f"replay buffer dump {dump}: refused, {name} is a symbolic link (a dump holds "
                "none); nothing in it was read"
            )
        if file.is_dir():
            continue
        reason = None
        if file.name in PICKLED_FILES:
            reason = _code_in_pickle(file)
        elif file.name in _JSON_CHECKS:
            reason = _JSON_CHECKS[file.name](file)
        if reason is not None:
            raise CheckpointError(
                f"replay buffer dump {dump}: refused, {name} {reason}; nothing in it was run"
            )
        if file.name not in PICKLED_FILES and not any(
            fnmatch.fnmatch(file.name, pattern) for pattern in PLAIN_DATA_FILES
        ):
            raise CheckpointError(
                f"replay buffer dump {dump}: refused, {name} is none of the files a dump holds "
                f"({', '.join(PLAIN_DATA_FILES + PICKLED_FILES)}); nothing in it was read"
            )


def _code_in_pickle(path: Path) -> str | None:
    """Why loading the pickle at ``path`` could run code, or None when it is plain data."""
    try:
        for opcode, _, _ in pickletools.genops(path.read_bytes()):
            if opcode.name in _CODE_OPCODES:
                return f"is a pickle that would import or call code (opcode {opcode.name})"
    except Exception as error:
        return f"is not a readable pickle ({type(error).__name__}: {error})"
    return None


_TENSOR_ENTRY_KEYS = {"device", "shape", "dtype", "is_nested"}  # one memory-mapped tensor
_TENSORDICT_ENTRY = {"type": "TensorDict"}  # a nested TensorDict, in its own folder


def _meta_json_problem(path: Path) -> str | None:
    """Why tensordict's loading of this ``meta.json`` could do more than map tensors."""
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        return f"is not readable JSON ({type(error).__name__})"
    if not isinstance(meta, dict) or meta.get("_type") != str(TensorDict):
        return f"names another class than {TensorDict.__name__} to load it with"
    for key, entry in meta.items():
        if key in ("_type", "shape", "device"):
            continue
        plain_tensor = isinstance(entry, dict) and set(entry) <= _TENSOR_ENTRY_KEYS
        if not plain_tensor and entry != _TENSORDICT_ENTRY:
            return f"describes {key!r} as something other than a tensor or a TensorDict"
    return None


def _storage_metadata_problem(path: Path) -> str | None:
    """Why TorchRL's loading of this storage metadata could read files outside the dump."""
    try:
        metadata = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        return f"is not readable JSON ({type(error).__name__})"
    if not isinstance(metadata, dict) or metadata.get("is_pytree", False) is not False:
        return "describes a pytree storage, whose metadata names the paths it reads"
    return None


_JSON_CHECKS = {"meta.json": _meta_json_problem, "storage_metadata.json": _storage_metadata_problem}
