"""Replay storage and sampling: TorchRL's uniform sampler, the paper's fade-weighted one, and
LAP priorities by TD error with or without the fade weights (``PrioritizedFadeSampler``)."""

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

from walker_rl.config import PRIORITISED_SAMPLERS, SAMPLERS
from walker_rl.envs import RAW_REWARD
from walker_rl.transforms import MinRewardClip, NStepReturn, ReplayedRewardClip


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

    def fade_weight(self, ranks: torch.Tensor, n: int) -> torch.Tensor:
        """``tanh(fade * (rank / n) ** 2)`` for age ranks 1..n (1 = oldest)."""
        return torch.tanh(self.fade * (ranks / n) ** 2)

    def age_rank_probabilities(self, n: int) -> torch.Tensor:
        """The probability of each age rank 1..n, oldest first (for tests and plots)."""
        weights = self.fade_weight(torch.arange(1, n + 1, dtype=torch.float64), n)
        return weights / weights.sum()

    def _draw_age_ranks(self, n: int, batch_size: int) -> torch.Tensor:
        """Age ranks in 1..n, drawn exactly by rejection against the newest item's weight."""
        top_weight = math.tanh(self.fade)
        drawn: list[torch.Tensor] = []
        missing = batch_size
        while missing > 0:
            candidates = torch.randint(1, n + 1, (3 * missing + 8,), generator=self._rng)
            weights = self.fade_weight(candidates, n)
            accepted = candidates[
                torch.rand(candidates.shape, generator=self._rng) * top_weight < weights
            ]
            drawn.append(accepted[:missing])
            missing -= drawn[-1].numel()
        return drawn[0] if len(drawn) == 1 else torch.cat(drawn)

    def _storage_index(self, ranks: torch.Tensor, n: int, capacity: int) -> torch.Tensor:
        # rank n is the newest write; counting back wraps around the circular storage
        return torch.remainder(self._newest - n + ranks, capacity)

    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        n = len(storage)
        if n == 0:
            raise RuntimeError(f"{type(self).__name__}: cannot sample from an empty storage")
        ranks = self._draw_age_ranks(n, batch_size)
        return self._storage_index(ranks, n, storage.max_size), {}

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


class PrioritizedFadeSampler(FadeSampler):
    """Replay prioritised by TD error (LAP form), optionally times the paper's fade weights.

    The stored item i is drawn with probability proportional to
    ``fade_weight(age rank of i) * p_i``, where ``p_i = max(|delta_i|, floor) ** alpha`` is its
    priority from the critics' latest TD error ``delta_i`` (LAP, Fujimoto et al. 2020: floor
    1 and alpha 0.4, paired with a Huber critic loss and no importance weights) and the fade
    weight is ``FadeSampler``'s ``tanh(fade * (rank / N) ** 2)``; with ``fade=None`` only the
    priorities count. New items, and items written over old ones, get the running maximum
    priority (as in LAP's code), so each is likely drawn soon after it arrives.

    Priorities come back through TorchRL's priority path: ``buffer.update_priority(index,
    priority)`` with the ``"index"`` of a sampled batch and ``|delta|`` per row. Sampling is
    exact and costs O(batch size / acceptance) whatever N is: candidates drawn uniformly are
    kept with probability ``fade_weight / tanh(fade) * p_i / bound``, where ``bound`` is never
    below any stored priority (it is recomputed exactly every ``refresh_every`` priority
    updates, so that acceptance stays near ``mean(p) / max(p)``).

    Args:
        capacity: the storage's size (the priority table has one entry per slot).
        fade: fade strength as in ``FadeSampler`` (> 0), or None for priorities alone.
        alpha: priority exponent (>= 0; 0 draws every item equally, as ``FadeSampler``).
        floor: TD errors below this count as this (> 0; LAP's 1).
        refresh_every: priority updates between exact recomputations of ``bound``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> sampler = PrioritizedFadeSampler(100, fade=None, alpha=1.0)
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=sampler)
        >>> _ = rb.extend(TensorDict({"x": torch.arange(4)}, batch_size=[4]))
        >>> rb.update_priority(torch.arange(4), torch.tensor([0.0, 0.0, 0.0, 97.0]))
        >>> batch = rb.sample(1000)  # item 3 has priority 97, the others 1
        >>> 0.9 < float((batch["x"] == 3).float().mean()) < 1.0
        True
    """

    def __init__(
        self,
        capacity: int,
        fade: float | None = 7.0,
        alpha: float = 0.4,
        floor: float = 1.0,
        refresh_every: int = 1000,
    ) -> None:
        if fade is None:
            self.fade = None
            self._newest = -1
        else:
            super().__init__(fade)
        if not (alpha >= 0 and math.isfinite(alpha)):
            raise ValueError(f"alpha={alpha}: must be a finite number >= 0")
        if not (floor > 0 and math.isfinite(floor)):
            raise ValueError(f"floor={floor}: must be a finite number > 0")
        if not (isinstance(refresh_every, int) and refresh_every >= 1):
            raise ValueError(f"refresh_every={refresh_every!r}: must be an integer >= 1")
        self.alpha, self.floor, self.refresh_every = float(alpha), float(floor), refresh_every
        self.priority = torch.zeros(int(capacity), dtype=torch.float32)
        self._bound = self.floor**self.alpha  # >= every stored priority
        self._updates = 0
        self._acceptance = 0.5  # running estimate, only sizes the candidate draws

    def _write(self, index: torch.Tensor | int) -> None:
        if isinstance(index, torch.Tensor):
            index = index.cpu()
        self.priority[index] = self._bound

    def extend(self, index: torch.Tensor) -> None:
        super().extend(index)
        self._write(index if isinstance(index, torch.Tensor) else torch.as_tensor(index))

    def add(self, index: int) -> None:
        super().add(index)
        self._write(int(index))

    @torch.no_grad()
    def update_priority(
        self, index: torch.Tensor, priority: torch.Tensor, *, storage: Storage | None = None
    ) -> None:
        """Sets the items at ``index`` to priority ``max(|priority|, floor) ** alpha``."""
        index = torch.as_tensor(index, dtype=torch.long).cpu().reshape(-1)
        value = torch.as_tensor(priority, dtype=torch.float32).detach().cpu().abs()
        value = value.reshape(-1).clamp_min(self.floor).pow(self.alpha)
        self.priority[index] = value.expand(index.shape)
        self._bound = max(self._bound, float(value.max()))
        self._updates += 1
        if self._updates % self.refresh_every == 0:
            self._bound = max(float(self.priority.max()), self.floor**self.alpha)

    def probabilities(self, n: int) -> torch.Tensor:
        """The probability of each storage slot ``0..capacity-1`` when ``n`` items are stored."""
        ranks = torch.arange(1, n + 1)
        slots = self._storage_index(ranks, n, self.priority.numel())
        weights = torch.zeros(self.priority.numel(), dtype=torch.float64)
        weights[slots] = self.priority[slots].double()
        if self.fade is not None:
            weights[slots] *= self.fade_weight(ranks.double(), n)
        return weights / weights.sum()

    def acceptance_rate(self, n: int) -> float:
        """The share of uniform candidates that ``sample``'s rejection keeps with ``n`` items
        stored: the mean of their weights over the bound they are tested against."""
        ranks = torch.arange(1, n + 1)
        weights = self.priority[self._storage_index(ranks, n, self.priority.numel())].double()
        top = self._bound
        if self.fade is not None:
            weights = weights * self.fade_weight(ranks.double(), n)
            top *= math.tanh(self.fade)
        return float(weights.mean() / top)

    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        n = len(storage)
        if n == 0:
            raise RuntimeError(f"{type(self).__name__}: cannot sample from an empty storage")
        capacity = storage.max_size
        top = self._bound * (math.tanh(self.fade) if self.fade is not None else 1.0)
        drawn: list[torch.Tensor] = []
        missing = batch_size
        while missing > 0:
            count = int(missing / max(self._acceptance, 0.02)) + 8
            ranks = torch.randint(1, n + 1, (count,), generator=self._rng)
            index = self._storage_index(ranks, n, capacity)
            weights = self.priority[index]
            if self.fade is not None:
                weights = weights * self.fade_weight(ranks, n)
            accepted = index[torch.rand(count, generator=self._rng) * top < weights]
            self._acceptance = 0.9 * self._acceptance + 0.1 * max(accepted.numel() / count, 1e-3)
            drawn.append(accepted[:missing])
            missing -= drawn[-1].numel()
        return (drawn[0] if len(drawn) == 1 else torch.cat(drawn)), {}

    def _empty(self) -> None:
        super()._empty()
        self.priority.zero_()
        self._bound = self.floor**self.alpha

    def state_dict(self) -> dict[str, Any]:
        return {
            "fade": self.fade,
            "newest": self._newest,
            "alpha": self.alpha,
            "floor": self.floor,
            "bound": self._bound,
            "updates": self._updates,
            "acceptance": self._acceptance,
            "priority": self.priority.clone(),
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.fade = None if state_dict["fade"] is None else float(state_dict["fade"])
        self._newest = int(state_dict["newest"])
        self.alpha, self.floor = float(state_dict["alpha"]), float(state_dict["floor"])
        self._bound, self._updates = float(state_dict["bound"]), int(state_dict["updates"])
        self._acceptance = float(state_dict["acceptance"])
        self.priority.copy_(state_dict["priority"])

    def dumps(self, path: str | Path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        state = self.state_dict()
        torch.save(state.pop("priority"), path / "priority.pt")
        (path / "prioritized_fade_sampler.json").write_text(json.dumps(state))

    def loads(self, path: str | Path) -> None:
        path = Path(path)
        state = json.loads((path / "prioritized_fade_sampler.json").read_text())
        state["priority"] = torch.load(path / "priority.pt", weights_only=True)
        self.load_state_dict(state)

    def __repr__(self) -> str:
        fade = "None" if self.fade is None else f"{self.fade:g}"
        return f"{type(self).__name__}(fade={fade}, alpha={self.alpha:g}, floor={self.floor:g})"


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


def make_sampler(
    sampler: str,
    fade: float = 7.0,
    capacity: int = 1_000_000,
    priority_alpha: float = 0.4,
    priority_floor: float = 1.0,
) -> Sampler:
    """The sampler named by ``replay.sampler``.

    ``uniform``: TorchRL's ``RandomSampler``; ``fade``: ``FadeSampler``; ``lap``:
    ``PrioritizedFadeSampler`` without fade; ``fade_lap``: ``PrioritizedFadeSampler`` with it.
    """
    if sampler == "uniform":
        return RandomSampler()
    if sampler == "fade":
        return FadeSampler(fade)
    if sampler in PRIORITISED_SAMPLERS:
        return PrioritizedFadeSampler(
            capacity,
            fade=fade if sampler == "fade_lap" else None,
            alpha=priority_alpha,
            floor=priority_floor,
        )
    raise ValueError(f"replay.sampler={sampler!r}: must be one of {', '.join(SAMPLERS)}")


def make_replay_buffer(
    capacity: int,
    sampler: str = "uniform",
    fade: float = 7.0,
    device: str | torch.device = "cpu",
    priority_alpha: float = 0.4,
    priority_floor: float = 1.0,
    n_steps: int = 1,
    gamma: float = 0.99,
    reclip_from: MinRewardClip | None = None,
) -> TensorDictReplayBuffer:
    """A ``TensorDictReplayBuffer`` over a ``DirectGatherStorage`` of ``capacity`` transitions.

    The storage allocates its tensors on the first write. The batch size is given to each
    ``sample(batch_size)`` call, since the scheduler changes it while training runs. With
    ``n_steps > 1`` the buffer stores n-step transitions (``NStepReturn``, discounted by
    ``gamma``). With ``reclip_from`` (an env's ``MinRewardClip``) each sample's reward is the
    stored raw reward clipped at that clip's bound of the moment (``ReplayedRewardClip``).
    """
    if n_steps > 1 and reclip_from is not None:
        raise ValueError("reclip_from needs n_steps=1: an n-step reward is a sum of rewards")
    transform = None
    if n_steps > 1:
        transform = NStepReturn(n_steps, gamma)
    elif reclip_from is not None:
        transform = ReplayedRewardClip(reclip_from, raw_key=("next", RAW_REWARD))
    return TensorDictReplayBuffer(
        storage=DirectGatherStorage(int(capacity), device=device),
        sampler=make_sampler(sampler, fade, int(capacity), priority_alpha, priority_floor),
        transform=transform,
    )


def n_step_return_of(buffer: TensorDictReplayBuffer) -> NStepReturn | None:
    """The buffer's ``NStepReturn``, whose waiting frames a checkpoint keeps; None without."""
    transforms = buffer.transform if buffer.transform is not None else []
    return next((t for t in transforms if isinstance(t, NStepReturn)), None)


def is_prioritized(buffer: TensorDictReplayBuffer) -> bool:
    """Whether the buffer's sampler takes TD-error priorities (``buffer.update_priority``)."""
    return isinstance(buffer.sampler, PrioritizedFadeSampler)
