"""Replay storage and sampling: TorchRL's uniform sampler or the paper's fade-weighted one."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import torch
from tensordict import is_tensor_collection
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages import Storage

from walker_rl.config import SAMPLERS


class FadeSampler(Sampler):
    """Draws newer transitions more often, with the paper's fade weights (section 1.5).

    Among the N items stored, the item of age rank i (1 = oldest, N = newest) is drawn with
    probability proportional to ``tanh(fade * (i / N) ** 2)``. With ``fade=7`` the newest half
    of the buffer is drawn almost uniformly and the oldest tenth rarely.

    Sampling is exact and costs O(batch size), whatever N is: candidates are drawn uniformly
    and kept with probability ``w_i / w_N`` (rejection sampling; at least a third of them are
    kept for any ``fade``). The sampler follows insertion order itself through the buffer's
    ``add``/``extend`` hooks, so it stays right after the circular storage wraps, and it saves
    that position in its ``state_dict`` and ``dumps``.

    Args:
        fade: how strongly recent items are favoured; must be > 0. The paper uses 7.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), sampler=FadeSampler(7.0))
        >>> _ = rb.extend(TensorDict({"x": torch.arange(1500)}, batch_size=[1500]))
        >>> batch = rb.sample(256)
        >>> bool((batch["x"] >= 500).all())  # the 500 oldest items were overwritten
        True
    """

    def __init__(self, fade: float = 7.0) -> None:
        fade = float(fade)
        if not (fade > 0 and math.isfinite(fade)):
            raise ValueError(f"fade={fade}: must be a finite number > 0")
        self.fade = fade
        self._newest = -1  # storage index of the most recent write, -1 when empty

    def extend(self, index: torch.Tensor) -> None:
        if isinstance(index, torch.Tensor):
            if index.numel():
                self._newest = int(index.reshape(-1)[-1])
        else:
            self._newest = int(index[-1])

    def add(self, index: int) -> None:
        self._newest = int(index)

    def age_rank_probabilities(self, n: int) -> torch.Tensor:
        """The probability of each age rank 1..n, oldest first (for tests and plots)."""
        weights = torch.tanh(self.fade * (torch.arange(1, n + 1, dtype=torch.float64) / n) ** 2)
        return weights / weights.sum()

    def _draw_age_ranks(self, n: int, batch_size: int) -> torch.Tensor:
        """Age ranks in 1..n, drawn exactly by rejection against the newest item's weight."""
        top_weight = math.tanh(self.fade)
        drawn: list[torch.Tensor] = []
        missing = batch_size
        while missing > 0:
            candidates = torch.randint(1, n + 1, (3 * missing + 8,), generator=self._rng)
            weights = torch.tanh(self.fade * (candidates / n) ** 2)
            accepted = candidates[
                torch.rand(candidates.shape, generator=self._rng) * top_weight < weights
            ]
            drawn.append(accepted[:missing])
            missing -= drawn[-1].numel()
        return drawn[0] if len(drawn) == 1 else torch.cat(drawn)

    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        n = len(storage)
        if n == 0:
            raise RuntimeError("FadeSampler: cannot sample from an empty storage")
        ranks = self._draw_age_ranks(n, batch_size)
        # rank n is the newest write; counting back wraps around the circular storage
        index = torch.remainder(self._newest - n + ranks, storage.max_size)
        return index, {}

    def _empty(self) -> None:
        self._newest = -1

    def state_dict(self) -> dict[str, Any]:
        return {"fade": self.fade, "newest": self._newest}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.fade = float(state_dict["fade"])
        self._newest = int(state_dict["newest"])

    def dumps(self, path: str | Path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        (path / "fade_sampler.json").write_text(json.dumps(self.state_dict()))

    def loads(self, path: str | Path) -> None:
        self.load_state_dict(json.loads((Path(path) / "fade_sampler.json").read_text()))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(fade={self.fade:g})"


class DirectGatherStorage(LazyTensorStorage):
    """``LazyTensorStorage`` that gathers sampled rows straight from its full-size tensors.

    Until it is full, ``LazyTensorStorage.get`` first slices every stored tensor to the
    filled length, then indexes the slice: a fifth to a third of a ``buffer.sample`` here
    (docs/benchmarks.md). For an integer index tensor whose entries all lie in
    ``[0, len(storage))``, as every sampler's do, the slice changes nothing, and this storage
    gathers without it. Everything else (a full storage, which ``LazyTensorStorage`` already
    indexes directly; negative entries; masks; slices; non-TensorDict storages) goes through
    ``LazyTensorStorage.get``. Arguments are ``LazyTensorStorage``'s.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import TensorDictReplayBuffer
        >>> rb = TensorDictReplayBuffer(storage=DirectGatherStorage(1000))
        >>> _ = rb.extend(TensorDict({"x": torch.arange(10.0)}, batch_size=[10]))
        >>> rb.sample(4)["x"].shape, rb[torch.tensor([-1, 2])]["x"]
        (torch.Size([4]), tensor([9., 2.]))
    """

    def get(self, index: Any) -> Any:
        if (
            isinstance(index, torch.Tensor)
            and self.initialized
            and not self._is_full
            and index.dtype in (torch.int64, torch.int32)
            and index.numel() > 0
            and is_tensor_collection(self._storage)
        ):
            low, high = (int(bound) for bound in torch.aminmax(index))
            if low >= 0 and high < self._len_along_dim0:
                return self._storage[index]
        return super().get(index)


def make_sampler(sampler: str, fade: float = 7.0) -> Sampler:
    """TorchRL's uniform ``RandomSampler`` for ``"uniform"``, a ``FadeSampler`` for ``"fade"``."""
    if sampler == "uniform":
        return RandomSampler()
    if sampler == "fade":
        return FadeSampler(fade)
    raise ValueError(f"replay.sampler={sampler!r}: must be one of {', '.join(SAMPLERS)}")


def make_replay_buffer(
    capacity: int, sampler: str = "uniform", fade: float = 7.0, device: str | torch.device = "cpu"
) -> TensorDictReplayBuffer:
    """A ``TensorDictReplayBuffer`` over a ``DirectGatherStorage`` of ``capacity`` transitions.

    The storage allocates its tensors on the first write. The batch size is given to each
    ``sample(batch_size)`` call, since the scheduler changes it while training runs.
    """
    return TensorDictReplayBuffer(
        storage=DirectGatherStorage(int(capacity), device=device),
        sampler=make_sampler(sampler, fade),
    )
