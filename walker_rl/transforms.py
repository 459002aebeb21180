"""The capped minimum reward of the paper (section 1.4) as a TorchRL transform."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, TensorSpec, Unbounded
from torchrl.envs.transforms import Transform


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
