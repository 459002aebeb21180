"""Colored exploration noise: its spectrum, one sequence per episode, and its place in the agent."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from walker_rl.agent import TD3Agent
from walker_rl.config import AgentConfig
from walker_rl.envs import make_env
from walker_rl.exploration import ColoredNoiseModule
from walker_rl.knobs import make_knobs, read_knobs

WIDE = Bounded(-100.0, 100.0, shape=(4,))  # bounds far from the noise: nothing is projected


def episode_noise(module: ColoredNoiseModule, steps: int) -> torch.Tensor:
    """The noise ``module`` adds over one episode of ``steps`` steps, [steps, 4]."""
    rows = []
    for t in range(steps):
        td = TensorDict(action=torch.zeros(4), step_count=torch.tensor([t]))
        rows.append(module(td)["action"])
    return torch.stack(rows)


def lag_one_correlation(noise: torch.Tensor) -> float:
    centred = noise - noise.mean(0)
    return float((centred[1:] * centred[:-1]).sum() / (centred * centred).sum())


@pytest.mark.parametrize(
    "exponent,low,high", [(0.0, -0.1, 0.1), (1.0, 0.5, 0.95), (2.0, 0.95, 1.0)]
)
def test_the_exponent_sets_how_much_of_each_step_carries_into_the_next(exponent, low, high):
    torch.manual_seed(0)
    module = ColoredNoiseModule(WIDE, sigma=0.5, exponent=exponent, sequence_length=1600)
    noise = torch.cat([episode_noise(module, 1600) for _ in range(2)])
    assert low < lag_one_correlation(noise) < high
    if exponent == 0.0:  # white noise: the scale is sigma itself
        assert noise.std().item() == pytest.approx(0.5, rel=0.05)


def test_each_episode_starts_a_new_sequence_and_a_long_one_draws_another():
    torch.manual_seed(0)
    module = ColoredNoiseModule(WIDE, sigma=1.0, sequence_length=50)
    first = episode_noise(module, 120)
    again = episode_noise(module, 120)
    assert not torch.allclose(first, again)  # a new episode, new noise
    torch.manual_seed(0)  # the first 50 steps are one sequence, whatever the episode's length
    assert torch.equal(
        first[:50], episode_noise(ColoredNoiseModule(WIDE, 1.0, sequence_length=50), 50)
    )
    # past sequence_length steps the episode goes on with a fresh sequence, not a repeat
    assert not torch.allclose(first[:50], first[50:100])


def test_the_same_torch_seed_gives_the_same_noise():
    def noise_after_seed():
        torch.manual_seed(3)
        return episode_noise(ColoredNoiseModule(WIDE, sigma=0.3), 40)

    assert torch.equal(noise_after_seed(), noise_after_seed())


def test_noisy_actions_stay_in_the_spec_and_deterministic_exploration_adds_none():
    spec = Bounded(-1.0, 1.0, shape=(4,))
    module = ColoredNoiseModule(spec, sigma=5.0)
    actions = episode_noise(module, 30)
    assert actions.abs().max() <= 1.0 and (actions.abs() == 1.0).any()
    td = TensorDict(action=torch.full((4,), 0.25), step_count=torch.tensor([0]))
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert torch.equal(module(td)["action"], torch.full((4,), 0.25))


def test_a_batched_tensordict_is_refused():
    module = ColoredNoiseModule(WIDE, sigma=0.1)
    batched = TensorDict(action=torch.zeros(2, 4), step_count=torch.zeros(2, 1), batch_size=[2])
    with pytest.raises(ValueError, match="unbatched"):
        module(batched)


def test_the_agent_explores_with_it_on_the_real_env_and_the_sigma_knob_reaches_it():
    env = make_env("normal", seed=0)
    hp = AgentConfig(hidden_sizes=[32, 32], exploration_noise="colored", sigma_a=0.2)
    agent = TD3Agent(env.observation_spec["observation"].shape[-1], env.action_spec, hp)
    assert isinstance(agent.exploration, ColoredNoiseModule)
    make_knobs(agent, env.transform[1])["sigma_a"](0.05)
    assert read_knobs(agent, env.transform[1])["sigma_a"] == pytest.approx(0.05)
    torch.manual_seed(0)
    rollout = env.rollout(60, agent.exploration_policy, break_when_any_done=True)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        clean = agent.actor(rollout.select("observation").clone())["action"]
    noise = rollout["action"] - clean
    inside = clean.abs() < 0.9  # rows where the projection into [-1, 1] left the noise whole
    assert inside.all(), "a tiny untrained actor should act well inside the bounds"
    assert 0.01 < noise.std().item() < 0.15
    assert lag_one_correlation(noise) > 0.5
