"""MinRewardClip, ReplayedRewardClip and NStepReturn on real BipedalWalker rollouts."""

import pytest
import torch
from torchrl.data import Bounded, Unbounded
from torchrl.envs import Compose, GymEnv, RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs

from walker_rl.envs import CLIPPED_RETURN, RAW_RETURN, RAW_REWARD, make_env, reward_clip_of
from walker_rl.replay import make_replay_buffer
from walker_rl.training import STORED_KEYS
from walker_rl.transforms import MinRewardClip, NStepReturn, ReplayedRewardClip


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


@pytest.mark.parametrize("sampler", ["uniform", "lap"])
def test_replayed_clip_samples_the_falls_at_the_bound_of_the_moment(sampler):
    env = make_env("normal", seed=0, min_reward=-8.0)
    clip = reward_clip_of(env)
    buffer = make_replay_buffer(100, sampler, reclip_from=clip)
    buffer.extend(falling_rollout(env).select(*STORED_KEYS, ("next", RAW_REWARD)))
    stored = buffer.storage[:]["next"].clone()
    assert stored["reward"].min().item() == pytest.approx(-8.0)  # clipped when collected
    for bound in (-8.0, -30.0, -100.0):
        clip.min_reward = bound  # what the min-reward schedule does
        sample = buffer.sample(500)["next"]
        assert torch.equal(sample["reward"], sample[RAW_REWARD].clamp_min(bound))
        assert sample["reward"].min().item() == pytest.approx(bound)  # the fall, re-clipped
    assert torch.equal(buffer.storage[:]["next", "reward"], stored["reward"])  # as stored


def test_replayed_clip_follows_the_source_after_a_state_load():
    source = MinRewardClip(-8.0)
    replayed = ReplayedRewardClip(source)
    source.load_state_dict(MinRewardClip(-55.0).state_dict())  # a resumed run's env clip
    assert replayed.min_reward == -55.0
    assert "_bound" not in replayed.state_dict()  # the source's bound, not a copy of it


def test_reclipping_needs_one_step_transitions():
    with pytest.raises(ValueError, match="n_steps=1"):
        make_replay_buffer(100, n_steps=3, reclip_from=MinRewardClip(-8.0))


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


# ---- NStepReturn: n-step transitions on the replay buffer ----


def one_step_frames(seed=0, steps=300):
    """A real run of frames across several falls, as the collector hands them to the buffer."""
    env = make_env("normal", seed=seed)
    torch.manual_seed(seed)
    with torch.no_grad():
        frames = env.rollout(steps, break_when_any_done=False)
    assert frames["next", "terminated"].sum() >= 2
    return frames.select(*STORED_KEYS)


def n_step_by_hand(frames, n, gamma):
    """Each frame's n-step target terms, written out from the definition, one frame at a time."""
    rewards = frames["next", "reward"].flatten()
    done = frames["next", "done"].flatten()
    out = []
    for t in range(len(frames) - n):
        total, k = 0.0, 0
        while True:
            total += gamma**k * float(rewards[t + k])
            k += 1
            if done[t + k - 1] or k == n:
                break
        last = frames[t + k - 1]
        out.append((total, k, bool(last["next", "terminated"]), last["next", "observation"]))
    return out


def extend_in_pieces(transform, frames, sizes):
    stored, start = [], 0
    for size in sizes:
        out = transform.inv(frames[start : start + size])
        if out is not None:
            stored.append(out)
        start += size
    return torch.cat(stored)


@pytest.mark.parametrize("n", [1, 3, 5])
@pytest.mark.parametrize(
    "sizes", [[300], [10] * 30, [1, 2, 7, 40, 250]], ids=["one", "tens", "odd"]
)
def test_n_step_return_matches_the_definition_across_falls_and_batch_edges(n, sizes):
    frames = one_step_frames()
    gamma = 0.9
    stored = extend_in_pieces(NStepReturn(n, gamma), frames, sizes)
    expected = n_step_by_hand(frames, n, gamma)
    assert len(stored) == len(expected) == len(frames) - n
    for row, (reward, steps, terminated, next_observation) in zip(stored, expected, strict=True):
        assert float(row["next", "reward"]) == pytest.approx(reward, rel=1e-5, abs=1e-5)
        assert int(row["steps_to_next_obs"]) == steps
        assert bool(row["next", "terminated"]) == terminated
        assert torch.equal(row["next", "observation"], next_observation)
    assert torch.equal(stored["observation"], frames["observation"][: len(stored)])
    assert set(stored.keys(True, True)) == set(STORED_KEYS) | {"steps_to_next_obs"}


def test_a_window_that_ends_in_a_fall_is_terminal_and_the_one_before_bootstraps():
    frames = one_step_frames()
    stored = NStepReturn(3, 0.99).inv(frames)
    fall = int(frames["next", "terminated"].flatten().nonzero()[0])
    assert stored["next", "terminated"][fall - 2 : fall + 1].flatten().tolist() == [True] * 3
    assert stored["steps_to_next_obs"][fall - 2 : fall + 1].flatten().tolist() == [3, 2, 1]
    assert not bool(stored["next", "terminated"][fall - 3])  # its window ends before the fall


def test_a_window_cut_by_the_time_limit_bootstraps_from_its_last_observation():
    frames = one_step_frames()[:6].clone()
    frames["next", "done"][:] = False
    frames["next", "terminated"][:] = False
    frames["next", "done"][2] = True  # truncated: done, not terminated
    stored = NStepReturn(3, 0.5).inv(frames)
    assert stored["steps_to_next_obs"].flatten().tolist() == [3, 2, 1]
    assert not stored["next", "terminated"].any() and stored["next", "done"].all()
    assert torch.equal(stored["next", "observation"][1], frames["next", "observation"][2])


def test_n_step_return_waiting_state_continues_as_if_never_stopped():
    frames = one_step_frames()
    end = int(frames["next", "done"].flatten().nonzero()[0])  # a stop at an episode's end
    whole = NStepReturn(3, 0.99)
    whole.inv(frames[: end + 1])
    rest = whole.inv(frames[end + 1 :])
    stopped = NStepReturn(3, 0.99)
    stopped.inv(frames[: end + 1])
    resumed = NStepReturn(3, 0.99)
    resumed.load_waiting_state(stopped.waiting_state())
    continued = resumed.inv(frames[end + 1 :])
    assert (continued == rest).all()
    assert not torch.equal(
        NStepReturn(3, 0.99).inv(frames[end + 1 :])["observation"][:3], rest["observation"][:3]
    )  # without the state the first rows differ


def test_a_restore_mid_episode_ends_the_waiting_episode_before_the_reset():
    """A run stopped inside an episode resumes in a fresh one: no window spans the reset."""
    frames = one_step_frames()
    stopped = NStepReturn(3, 0.99)
    stopped.inv(frames[:20])
    assert not frames["next", "done"][:20].any()
    resumed = NStepReturn(3, 0.99)
    resumed.load_waiting_state(stopped.waiting_state())
    after_reset = frames[100:110]  # whatever comes next, the waiting windows end at 19
    out = resumed.inv(after_reset)
    assert out["steps_to_next_obs"][:3].flatten().tolist() == [3, 2, 1]
    assert not out["next", "terminated"][:3].any()
    assert torch.equal(out["next", "observation"][2], frames["next", "observation"][19])
