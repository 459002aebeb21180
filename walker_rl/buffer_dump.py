"""The replay buffer dump beside the checkpoints (``checkpoint.save_buffer=true``).

``save_buffer`` replaces the old dump only once the new one is complete, so a crash at any
step leaves a loadable one; ``load_buffer`` finds the dump that belongs to a checkpoint.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path


def save_buffer(buffer, path: Path, frames: int) -> None:
    """Dumps the replay buffer beside the checkpoints, replacing the old dump only when done.

    The dump records the frame count of the ``last.pt`` written with it in ``frames.txt``,
    written last (so a dump without it is incomplete), and a resume never pairs a checkpoint
    with a buffer from another moment. A crash at any step leaves each complete dump in one of
    ``path``, ``.NAME.tmp`` (written, not yet moved) or ``.NAME.old`` (replaced, not yet
    removed); ``load_buffer`` looks in all three.
    """
    tmp, old = (path.with_name(f".{path.name}.{suffix}") for suffix in ("tmp", "old"))

    def remove(dump: Path) -> None:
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


def load_buffer(buffer, path: Path, frames: int) -> Path | None:
    """Loads the dump written with the checkpoint at ``frames``; returns where it was found.

    Besides ``path`` it looks where ``save_buffer`` leaves a dump when cut short
    (``.NAME.tmp``, ``.NAME.old``). Only a complete dump (one with ``frames.txt``) of exactly
    ``frames`` is loaded; with none, the buffer stays empty and a warning says why.
    """
    saved_at: dict[Path, str] = {}
    for dump in (path, *(path.with_name(f".{path.name}.{s}") for s in ("tmp", "old"))):
        try:
            saved_at[dump] = (dump / "frames.txt").read_text().strip()
        except OSError:
            continue
    for dump, saved in saved_at.items():
        if saved != str(frames):
            continue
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
