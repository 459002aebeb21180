"""MinRewardClip on real BipedalWalker rollouts, alone and inside the pipeline's Compose."""

import pytest
import torch
from torchrl.data import Bounded, Unbounded
from torchrl.envs import Compose, GymEnv, RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs

from walker_rl.envs import CLIPPED_RETURN, RAW_RETURN, RAW_REWARD, make_env, reward_clip_of
from walker_rl.transforms import MinRewardClip


def falling_rollout(env, steps=400):
    """Random actions: the walker falls within a few hundred steps (reward -100)."""
    torch.manual_seed(0)
    with torch.no_grad():
        return env.rollout(steps, break_when_any_done=True)


def test_clip_raises_the_fall_to_min_reward():
    env = TransformedEnv(GymEnv("BipedalWalker-v3"), MinRewardClip(-8.0))
    env.set_seed(0)
    rollout = falling_rollout(env)
    rewards = rollout["next", "reward"]
    assert rollout["next", "terminated"][-1].item()
    assert rewards[-1].item() == pytest.approx(-8.0)
    assert rewards.min().item() >= -8.0


def test_inside_compose_raw_and_clipped_returns_differ_by_the_fall():
    env = make_env("normal", seed=0, min_reward=-8.0)
    rollout = falling_rollout(env)
    last = rollout["next"][-1]
    assert last[RAW_REWARD].item() == pytest.approx(-100.0)
    assert last["reward"].item() == pytest.approx(-8.0)
    raw = rollout["next", RAW_REWARD].sum().item()
    assert last[RAW_RETURN].item() == pytest.approx(raw, abs=1e-3)
    assert last[CLIPPED_RETURN].item() - last[RAW_RETURN].item() == pytest.approx(92.0, abs=1e-3)


def test_bound_changes_while_running_without_rebuild():
    env = TransformedEnv(GymEnv("BipedalWalker-v3"), Compose(MinRewardClip(-8.0), RewardSum()))
    env.set_seed(0)
    clip = env.transform[0]
    clip.min_reward = -30.0
    assert falling_rollout(env)["next", "reward"][-1].item() == pytest.approx(-30.0)
    clip.min_reward = -100.0
    env.set_seed(0)
    assert falling_rollout(env)["next", "reward"][-1].item() == pytest.approx(-100.0)


def test_reward_clip_of_finds_the_transform():
    env = make_env("hardcore", min_reward=-5.0)
    assert reward_clip_of(env).min_reward == -5.0


@pytest.mark.parametrize("bad", [0.5, 8.0])
def test_positive_min_reward_is_refused(bad):
    with pytest.raises(ValueError, match=f"min_reward={bad}"):
        MinRewardClip(bad)
    clip = MinRewardClip(-8.0)
    with pytest.raises(ValueError, match="must be <= 0"):
        clip.min_reward = bad
    assert clip.min_reward == -8.0


def test_reward_spec_is_bounded_below_by_min_reward_and_follows_it():
    env = make_env("normal", seed=0, min_reward=-8.0)
    spec = env.reward_spec
    assert isinstance(spec["reward"], Bounded) and spec["reward"].space.low.item() == -8.0
    assert isinstance(spec[RAW_REWARD], Unbounded)  # the copy taken before the clip
    rewards = falling_rollout(env)["next", "reward"]
    assert spec["reward"].is_in(rewards) and rewards.min().item() == pytest.approx(-8.0)
    assert not spec["reward"].is_in(torch.tensor([-9.0]))
    check_env_specs(env)
    reward_clip_of(env).min_reward = -30.0
    assert env.reward_spec["reward"].space.low.item() == -30.0
    assert env.reward_spec["reward"].is_in(torch.tensor([-29.0]))
    check_env_specs(env)
