"""The global random-number generators a run draws from: Python's, NumPy's and torch's.

``seed_everything`` seeds all three; ``rng_state``/``set_rng_state`` save and restore them as
plain data (what a checkpoint holds, so a resume continues the same draws);
``training_rng_kept`` lets code draw from them without changing training's later draws.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def rng_state() -> dict:
    """Python, NumPy and torch RNG states as plain data (safe to save and load).

    Once CUDA is in use the state of every CUDA generator is included too (``"cuda"``), so a
    resumed GPU run draws the same target-policy noise as one that was never stopped.
    """
    version, internal, gauss = random.getstate()
    name, keys, pos, has_gauss, cached = np.random.get_state()
    state = {
        "python": [version, list(internal), gauss],
        "numpy": [name, torch.from_numpy(keys.astype(np.int64)), pos, has_gauss, cached],
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def cuda_rng_mismatch(state: dict) -> str | None:
    """Why ``state`` (an ``rng_state``) cannot restore this machine's CUDA generators, or None:
    it holds one per CUDA device of the machine that saved it."""
    cuda = state.get("cuda")
    if cuda is None or not torch.cuda.is_available() or len(cuda) == torch.cuda.device_count():
        return None
    return (
        f"the run's RNG state is for {len(cuda)} CUDA device(s); "
        f"this machine has {torch.cuda.device_count()}"
    )


def set_rng_state(state: dict) -> None:
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        mismatch = cuda_rng_mismatch(state)
        if mismatch is not None:
            raise ValueError(mismatch)
        torch.cuda.set_rng_state_all(state["cuda"])


@contextmanager
def training_rng_kept() -> Iterator[None]:
    """Whatever runs inside draws from the global RNGs without changing training's draws."""
    # torch.random.fork_rng restores torch's generators only, not Python's or NumPy's
    python, numpy = random.getstate(), np.random.get_state()
    # the CUDA generator too once CUDA is in use; forking it otherwise would initialise CUDA
    cuda = [torch.cuda.current_device()] if torch.cuda.is_initialized() else []
    with torch.random.fork_rng(devices=cuda, device_type="cuda"):
        try:
            yield
        finally:
            random.setstate(python)
            np.random.set_state(numpy)
