"""BipedalWalker-v3 as a TorchRL env that reports raw and clipped returns side by side."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import gymnasium as gym
import torch
from torchrl.envs import (
    Compose,
    GymWrapper,
    RenameTransform,
    RewardSum,
    StepCounter,
    TransformedEnv,
)

from walker_rl.config import TERRAINS
from walker_rl.transforms import MinRewardClip

ENV_ID = "BipedalWalker-v3"
FALL_REWARD = -100.0  # what BipedalWalker gives when the hull touches the ground
RAW_REWARD = "raw_reward"  # the environment's own reward, copied before clipping
RAW_RETURN = "raw_return"  # running sum of RAW_REWARD over the episode
CLIPPED_RETURN = "clipped_return"  # running sum of the clipped reward the agent learns from


class SeedEachEpisode(gym.Wrapper):
    """Starts every episode in a new env seeded ``base_seed + k`` (k counts resets).

    BipedalWalker keeps its Box2D world from one episode to the next, so the same seed can
    play out differently depending on the episodes before it. A new world per episode makes
    each episode a function of its seed and actions alone: an evaluation seed means the same
    episode wherever it runs, and a resumed run meets the same episodes as an uninterrupted
    one. ``reset(seed=s)`` restarts the count at ``s``. Building the env costs about 3 ms.

    Args:
        make_env: builds a fresh gymnasium env (picklable, e.g. a ``functools.partial``).
        base_seed: seed of the first episode.
    """

    def __init__(self, make_env: Callable[[], gym.Env], base_seed: int = 0) -> None:
        super().__init__(make_env())
        self._make_env = make_env
        self.base_seed = base_seed
        self.episodes = 0  # resets done since base_seed was set

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        if seed is not None:
            self.base_seed, self.episodes = int(seed), 0
        self.env.close()
        self.env = self._make_env()
        result = self.env.reset(seed=self.base_seed + self.episodes, options=options)
        self.episodes += 1
        return result


def make_gym_env(terrain: str = "normal", render: bool = False) -> SeedEachEpisode:
    """The gymnasium env under ``make_env``: BipedalWalker-v3, a new world every episode."""
    if terrain not in TERRAINS:
        raise ValueError(f"terrain={terrain!r}: must be one of {', '.join(TERRAINS)}")
    kwargs = {"render_mode": "rgb_array"} if render else {}
    return SeedEachEpisode(partial(gym.make, ENV_ID, hardcore=terrain == "hardcore", **kwargs))


def make_env(
    terrain: str = "normal",
    seed: int | None = None,
    min_reward: float = FALL_REWARD,
    device: str | torch.device = "cpu",
    render: bool = False,
) -> TransformedEnv:
    """``GymWrapper(make_gym_env(...))`` + transforms: raw reward copy, ``MinRewardClip``,
    both returns, step count.

    Args:
        terrain: ``"normal"`` or ``"hardcore"`` (obstacles, stairs and pits).
        seed: seeds the environment: episode k starts from ``reset(seed=seed + k)`` (terrain
            and start state), see ``SeedEachEpisode``.
        min_reward: the starting bound of the clip; ``-100`` leaves every reward as it is.
        device: where the env's tensors live.
        render: build the env with ``render_mode="rgb_array"`` so frames can be recorded.
    """
    base = GymWrapper(make_gym_env(terrain, render), device=device)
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


def episode_seeder(env: TransformedEnv) -> SeedEachEpisode:
    """The ``SeedEachEpisode`` wrapper inside ``env``."""
    return env.base_env._env
