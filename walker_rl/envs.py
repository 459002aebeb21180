"""BipedalWalker-v3 as a TorchRL env that reports raw and clipped returns side by side."""

from __future__ import annotations

import torch
from torchrl.envs import Compose, GymEnv, RenameTransform, RewardSum, StepCounter, TransformedEnv

from walker_rl.transforms import MinRewardClip

ENV_ID = "BipedalWalker-v3"
FALL_REWARD = -100.0  # what BipedalWalker gives when the hull touches the ground
RAW_REWARD = "raw_reward"  # the environment's own reward, copied before clipping
RAW_RETURN = "raw_return"  # running sum of RAW_REWARD over the episode
CLIPPED_RETURN = "clipped_return"  # running sum of the clipped reward the agent learns from


def make_env(
    terrain: str = "normal",
    seed: int | None = None,
    min_reward: float = FALL_REWARD,
    device: str | torch.device = "cpu",
    render: bool = False,
) -> TransformedEnv:
    """``GymEnv`` + transforms: raw reward copy, ``MinRewardClip``, both returns, step count.

    Args:
        terrain: ``"normal"`` or ``"hardcore"`` (obstacles, stairs and pits).
        seed: seeds the environment's RNG (terrain and start state) when given.
        min_reward: the starting bound of the clip; ``-100`` leaves every reward as it is.
        device: where the env's tensors live.
        render: build the env with ``render_mode="rgb_array"`` so frames can be recorded.
    """
    if terrain not in ("normal", "hardcore"):
        raise ValueError(f"terrain={terrain!r}: must be normal or hardcore")
    kwargs = {"render_mode": "rgb_array"} if render else {}
    base = GymEnv(ENV_ID, hardcore=terrain == "hardcore", device=device, **kwargs)
    env = TransformedEnv(
        base,
        Compose(
            RenameTransform(["reward"], [RAW_REWARD], create_copy=True),
            MinRewardClip(min_reward),
            RewardSum(in_keys=[RAW_REWARD, "reward"], out_keys=[RAW_RETURN, CLIPPED_RETURN]),
            StepCounter(),
        ),
    )
    if seed is not None:
        env.set_seed(seed)
    return env


def reward_clip_of(env: TransformedEnv) -> MinRewardClip:
    """The ``MinRewardClip`` inside ``env`` (the knob the min-reward schedule turns)."""
    for transform in env.transform:
        if isinstance(transform, MinRewardClip):
            return transform
    raise LookupError("env has no MinRewardClip transform")
