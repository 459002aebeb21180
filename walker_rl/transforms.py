"""TorchRL transforms: the paper's capped minimum reward (section 1.4), on the env or on the
replay buffer, and n-step TD targets."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, TensorSpec, Unbounded
from torchrl.envs.transforms import MultiStepTransform, Transform


class MinRewardClip(Transform):
    """Raises every reward below ``min_reward`` to ``min_reward``.

    BipedalWalker punishes a fall with -100; with ``min_reward=-8`` the agent sees -8 instead,
    so falling while trying to walk costs less than standing still for a whole episode. The
    bound is a buffer that can be changed while training runs (``clip.min_reward = -30``)
    without rebuilding the env, which is how the scheduler lowers it over time. The env's
    reward spec follows it: ``Bounded`` from ``min_reward`` up to the spec's old upper bound.

    Args:
        min_reward: the smallest reward that gets through; must be <= 0 (a positive bound
            would turn every step into a reward).
        in_keys: reward keys to clip, default ``["reward"]``; clipped in place unless
            ``out_keys`` names other keys.
        out_keys: where to write the clipped rewards, default ``in_keys``.

    Examples:
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> env = TransformedEnv(GymEnv("BipedalWalker-v3"), MinRewardClip(-8.0))
        >>> rollout = env.rollout(50)
        >>> bool((rollout["next", "reward"] >= -8.0).all())
        True
        >>> env.reward_spec.space.low.item()
        -8.0
        >>> env.transform.min_reward = -100.0  # no clipping left: -100 is the lowest reward
    """

    def __init__(
        self,
        min_reward: float = -8.0,
        in_keys: Sequence[NestedKey] | None = None,
        out_keys: Sequence[NestedKey] | None = None,
    ) -> None:
        in_keys = ["reward"] if in_keys is None else list(in_keys)
        super().__init__(in_keys=in_keys, out_keys=in_keys if out_keys is None else out_keys)
        self.register_buffer("_min_reward", torch.tensor(float(min_reward)))
        self.min_reward = min_reward

    @property
    def min_reward(self) -> float:
        """The current bound, as a Python float."""
        return float(self._min_reward)

    @property
    def bound(self) -> torch.Tensor:
        """The current bound as a 0-d tensor, changed in place whenever ``min_reward`` is set."""
        return self._min_reward

    @min_reward.setter
    def min_reward(self, value: float) -> None:
        value = float(value)
        if not value <= 0.0:
            raise ValueError(f"min_reward={value}: must be <= 0")
        self._min_reward.fill_(value)
        env = self.container
        if env is not None:
            env.empty_cache()  # the env caches its specs; the next read recomputes them

    def _apply_transform(self, reward: torch.Tensor) -> torch.Tensor:
        return reward.clamp_min(self._min_reward)

    def transform_reward_spec(self, reward_spec: TensorSpec) -> TensorSpec:
        """The spec of each clipped key becomes ``Bounded`` below by ``min_reward``."""
        if not isinstance(reward_spec, Composite):
            return self._clipped_spec(reward_spec)
        reward_spec = reward_spec.clone()
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            if in_key in reward_spec.keys(True, True):
                reward_spec[out_key] = self._clipped_spec(reward_spec[in_key])
        return reward_spec

    def _clipped_spec(self, spec: TensorSpec) -> Bounded:
        if not isinstance(spec, (Bounded, Unbounded)) or not spec.dtype.is_floating_point:
            raise NotImplementedError(
                f"{type(self).__name__}.transform_reward_spec: a reward spec of type "
                f"{type(spec).__name__} ({spec.dtype}) is not supported"
            )
        low, high = spec.space.low, spec.space.high
        bound = self._min_reward.to(device=low.device, dtype=low.dtype)
        return Bounded(
            low=torch.maximum(low, bound),
            high=high.clone(),
            shape=spec.shape,
            device=spec.device,
            dtype=spec.dtype,
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(min_reward={self.min_reward:g}, keys={self.in_keys})"


class ReplayedRewardClip(Transform):
    """A replay-buffer transform: each sampled reward is the stored raw reward, clipped at the
    bound an env's ``MinRewardClip`` has now.

    ``MinRewardClip`` clips rewards as they are collected, so a buffer filled while the
    min-reward schedule lowers the bound holds falls at every bound it passed through (-8
    from the first episodes, -100 from the last). On the buffer instead, every sampled fall
    counts at today's bound, whenever it was collected, and the critics learn one reward
    function at a time. The buffer must store the raw reward beside the clipped one.

    Args:
        source: the env's clip, whose bound this transform follows as it changes.
        raw_key: where the buffer keeps the unclipped reward.
        reward_key: the reward the loss reads, written on each sample.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> env_clip = MinRewardClip(-8.0)
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10),
        ...                             transform=ReplayedRewardClip(env_clip))
        >>> raw = torch.tensor([[-100.0], [0.5]])
        >>> _ = rb.extend(TensorDict({"next": {"raw_reward": raw,
        ...     "reward": raw.clamp_min(-8.0)}}, batch_size=[2]))
        >>> env_clip.min_reward = -30.0  # the schedule lowers the bound
        >>> rb[:]["next", "reward"].flatten()  # rb.sample(...) reads it the same way
        tensor([-30.0000,   0.5000])
    """

    def __init__(
        self,
        source: MinRewardClip,
        raw_key: NestedKey = ("next", "raw_reward"),
        reward_key: NestedKey = ("next", "reward"),
    ) -> None:
        super().__init__(in_keys=[raw_key], out_keys=[reward_key])
        self._bound = source.bound  # the same tensor: it follows every change of the source

    @property
    def min_reward(self) -> float:
        """The bound sampled rewards are clipped at now, the source's."""
        return float(self._bound)

    def _apply_transform(self, reward: torch.Tensor) -> torch.Tensor:
        return reward.clamp_min(self.min_reward)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(min_reward={self.min_reward:g}, keys={self.in_keys})"


class NStepReturn(MultiStepTransform):
    """TorchRL's ``MultiStepTransform`` with the done flags of each window's last step.

    A replay-buffer transform: each transition written to the buffer gets the discounted sum
    of the next ``n_steps`` rewards (fewer where the episode ends first), the observation
    after the last of them as its ``("next", "observation")``, and ``steps_to_next_obs``, from
    which TorchRL's TD(0) estimator discounts the bootstrap by ``gamma ** steps``. The last
    ``n_steps`` frames of each extend wait for the frames that complete their windows.

    ``MultiStepTransform`` keeps each transition's own done flags, so a window that ends in a
    fall (``terminated``) would still bootstrap from the fallen state; this subclass takes
    ``done``, ``terminated`` and ``truncated`` from the window's last step. Its state (the
    frames that wait) is ``waiting_state()``, plain tensors, so a resumed run writes the same
    transitions as an uninterrupted one.

    Args:
        n_steps: rewards summed per target; 1 leaves every transition as it is.
        gamma: discount of the summed rewards, the loss's ``gamma``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> flags = torch.tensor([[False], [False], [True], [False]])
        >>> frames = TensorDict({"observation": torch.arange(4.0)[:, None], "next": {
        ...     "observation": torch.arange(1.0, 5.0)[:, None], "reward": torch.ones(4, 1),
        ...     "done": flags, "terminated": flags, "truncated": torch.zeros(4, 1, dtype=bool)}},
        ...     batch_size=[4])
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10),
        ...                             transform=NStepReturn(n_steps=2, gamma=0.5))
        >>> _ = rb.extend(frames)  # the last 2 frames wait for their windows
        >>> stored = rb[:]
        >>> stored["next", "reward"].flatten(), stored["next", "terminated"].flatten()
        (tensor([1.5000, 1.5000]), tensor([False,  True]))
        >>> stored["steps_to_next_obs"].flatten(), stored["next", "observation"].flatten()
        (tensor([2, 2]), tensor([2., 3.]))
    """

    def __init__(self, n_steps: int, gamma: float) -> None:
        super().__init__(n_steps, gamma)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase | None:
        if self._buffer is not None and self._buffer.device != tensordict.device:
            self._buffer = self._buffer.to(tensordict.device)  # waiting frames of a checkpoint
        waiting = self._buffer
        out = super()._inv_call(tensordict)
        if out is None:
            return None
        steps = out["steps_to_next_obs"].reshape(-1)
        last_step = torch.arange(out.shape[-1], device=steps.device) + steps - 1
        for key in self.done_keys:
            if ("next", key) not in tensordict.keys(True):
                continue
            flags = tensordict["next", key]
            if waiting is not None:
                flags = torch.cat([waiting["next", key], flags])
            out["next", key] = flags[last_step]
        return out.exclude("gamma", "nonterminal", ("next", "original_reward"))

    def waiting_state(self) -> dict[str, Any]:
        """The frames that wait for their windows, as plain tensors (a checkpoint keeps them;
        not in ``state_dict()``, which TorchRL's buffer dump would pickle beside the data)."""
        return {"waiting": None if self._buffer is None else self._buffer.to_dict()}

    def load_waiting_state(self, state: dict[str, Any]) -> None:
        """Takes back what ``waiting_state`` gave. The env resets after a restore, so the
        last waiting frame ends its episode: ``done`` (a truncation unless it fell), which
        changes nothing where the run had stopped at an episode's end."""
        waiting = state["waiting"]
        self._buffer = None
        if waiting is not None:
            waiting = TensorDict(waiting, batch_size=[len(waiting["observation"])])
            waiting["next", "done"][-1] = True
            self._buffer = waiting
