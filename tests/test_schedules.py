"""Schedule values, the stall-reward trigger, and the hook turning the live objects' knobs."""

import math
import pickle

import pytest
import torch

from walker_rl.agent import TD3Agent
from walker_rl.config import AgentConfig, ParamSchedule, ScheduleConfig
from walker_rl.envs import make_env, reward_clip_of
from walker_rl.knobs import make_knobs, read_knobs
from walker_rl.schedules import (
    ConstantSchedule,
    CosineSchedule,
    LinearSchedule,
    StallTrigger,
    build_schedule_hook,
    make_schedule,
)


@pytest.mark.parametrize(
    "cls,halfway", [(LinearSchedule, 0.5 * (0.25 + 0.05)), (CosineSchedule, 0.5 * (0.25 + 0.05))]
)
def test_values_at_0_half_horizon_and_beyond(cls, halfway):
    schedule = cls(start=0.25, end=0.05, horizon=60)
    assert schedule(0) == pytest.approx(0.25)
    assert schedule(30) == pytest.approx(halfway)
    assert schedule(60) == pytest.approx(0.05)
    assert schedule(61) == schedule(1000) == pytest.approx(0.05)


def test_linear_and_cosine_follow_the_papers_formulas():
    x_max, x_min, horizon = 0.000526, 0.00001, 120
    linear = LinearSchedule(x_max, x_min, horizon)
    cosine = CosineSchedule(x_max, x_min, horizon)
    for t in (10, 40, 90):
        assert linear(t) == pytest.approx(x_min + (x_max - x_min) * (1 - t / horizon))
        assert cosine(t) == pytest.approx(
            x_min + 0.5 * (x_max - x_min) * (1 + math.cos(t / horizon * math.pi))
        )
    # cosine stays near the start longer, then falls faster
    assert cosine(10) > linear(10) and cosine(110) < linear(110)


def test_schedules_can_grow():
    batch = CosineSchedule(start=100, end=512, horizon=120)
    assert batch(0) == 100 and batch(120) == 512 and 100 < batch(60) < 512


@pytest.mark.parametrize(
    "schedule", [LinearSchedule(1, 0, 5), CosineSchedule(1, 0, 5), ConstantSchedule(3.0)]
)
def test_schedules_pickle(schedule):
    assert pickle.loads(pickle.dumps(schedule))(2) == schedule(2)


@pytest.mark.parametrize("horizon", [0, -5])
def test_bad_horizon_is_refused(horizon):
    with pytest.raises(ValueError, match=f"horizon={horizon}"):
        LinearSchedule(1.0, 0.0, horizon)


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="'exponential'"):
        make_schedule("exponential", 1.0, 0.0, 10)


def test_trigger_fires_once_on_the_first_clipped_return_above_stall():
    trigger = StallTrigger(stall_reward=60.0)
    for episode, clipped in enumerate([-20, 59.9, 60.0, -50], start=1):
        trigger.observe(episode, clipped)
        assert trigger.t(episode) == 0
    trigger.observe(5, 61.0)
    trigger.observe(6, 300.0)
    assert trigger.fired_at == 5
    assert [trigger.t(e) for e in (5, 6, 9)] == [0, 1, 4]


@pytest.fixture
def live():
    env = make_env("normal", seed=0, min_reward=-8.0)
    agent = TD3Agent(
        24,
        env.action_spec,
        AgentConfig(hidden_sizes=[16, 16], lr=0.000526, tau=0.25, sigma_a=0.18),
    )
    return agent, reward_clip_of(env)


def every_param_linear() -> ScheduleConfig:
    ends = {
        "lr": 1e-5,
        "tau": 0.05,
        "sigma_a": 0.05,
        "sigma_t": 0.1,
        "min_reward": -100.0,
        "batch_size": 512,
        "updates_per_frame": 2.0,
    }
    return ScheduleConfig(
        stall_reward=60.0,
        horizon=10,
        **{name: ParamSchedule(kind="linear", end=end) for name, end in ends.items()},
    )


def test_hook_changes_every_live_object(live):
    agent, clip = live
    hook = build_schedule_hook(
        every_param_linear(), read_knobs(agent, clip), make_knobs(agent, clip)
    )
    for episode in range(1, 4):  # before the trigger every value holds its start
        hook.on_episode_end(episode, clipped_return=10.0)
    assert read_knobs(agent, clip) == pytest.approx(
        {
            "lr": 0.000526,
            "tau": 0.25,
            "sigma_a": 0.18,
            "sigma_t": 0.2,
            "min_reward": -8.0,
            "batch_size": 100,
            "updates_per_frame": 1.0,
        }
    )
    hook.on_episode_end(4, clipped_return=80.0)  # trigger: t = 0
    hook.on_episode_end(9, clipped_return=0.0)  # t = 5, halfway
    assert agent.actor_optimizer.param_groups[0]["lr"] == pytest.approx((0.000526 + 1e-5) / 2)
    assert agent.critic_optimizer.param_groups[0]["lr"] == pytest.approx((0.000526 + 1e-5) / 2)
    assert agent.target_updater.eps == pytest.approx(1 - 0.15)
    assert agent.exploration.sigma.item() == pytest.approx(0.115)
    assert agent.loss.policy_noise == pytest.approx(0.15)
    assert clip.min_reward == pytest.approx(-54.0)
    assert agent.batch_size == 306
    assert agent.updates_per_frame == pytest.approx(1.5)
    hook.on_episode_end(40, clipped_return=0.0)  # past the horizon: end values
    assert agent.batch_size == 512 and clip.min_reward == -100.0


def test_scheduled_target_noise_reaches_the_loss(live):
    """TD3Loss reads policy_noise at each value_loss: zero noise makes targets repeatable."""
    agent, clip = live
    env = make_env("normal", seed=0)
    with torch.no_grad():
        batch = env.rollout(64, agent.exploration_policy, break_when_any_done=False)
    make_knobs(agent, clip)["sigma_t"](0.0)
    targets = [agent.loss.value_loss(batch)[1]["target_value"] for _ in range(2)]
    assert torch.equal(*targets)
    make_knobs(agent, clip)["sigma_t"](0.5)
    targets = [agent.loss.value_loss(batch)[1]["target_value"] for _ in range(2)]
    assert not torch.equal(*targets)


def test_hook_state_survives_a_reload(live):
    agent, clip = live
    knobs = make_knobs(agent, clip)
    hook = build_schedule_hook(every_param_linear(), read_knobs(agent, clip), knobs)
    hook.on_episode_end(3, clipped_return=100.0)
    fresh = build_schedule_hook(every_param_linear(), read_knobs(agent, clip), knobs)
    fresh.load_state_dict(pickle.loads(pickle.dumps(hook.state_dict())))
    assert fresh.trigger.fired_at == 3 and fresh.values(8) == hook.values(8)


@pytest.mark.parametrize("scheduled", [True, False])
def test_a_cap_holds_a_knob_below_its_ceiling_from_then_on(live, scheduled):
    agent, clip = live
    config = every_param_linear() if scheduled else ScheduleConfig(stall_reward=60.0)
    hook = build_schedule_hook(config, read_knobs(agent, clip), make_knobs(agent, clip))
    hook.on_episode_end(1, clipped_return=80.0)  # trigger: sigma_a 0.18 at t = 0
    assert hook.cap("sigma_a", 0.07, current=read_knobs(agent, clip)["sigma_a"]) == 0.07
    assert agent.exploration.sigma.item() == pytest.approx(0.07)
    hook.on_episode_end(6, clipped_return=0.0)  # t = 5: the schedule alone says 0.115
    assert agent.exploration.sigma.item() == pytest.approx(0.07)
    if scheduled:
        hook.on_episode_end(40, clipped_return=0.0)  # past the horizon: its end, 0.05
        assert agent.exploration.sigma.item() == pytest.approx(0.05)
        assert hook.values(40)["tau"] == pytest.approx(0.05)  # other parameters: untouched


def test_a_cap_survives_a_reload_and_older_states_have_none(live):
    agent, clip = live
    knobs, starts = make_knobs(agent, clip), read_knobs(agent, clip)
    hook = build_schedule_hook(every_param_linear(), starts, knobs)
    hook.on_episode_end(3, clipped_return=100.0)
    hook.cap("sigma_a", 0.07, current=0.18)
    fresh = build_schedule_hook(every_param_linear(), starts, knobs)
    fresh.load_state_dict(pickle.loads(pickle.dumps(hook.state_dict())))
    assert fresh.values(5)["sigma_a"] == pytest.approx(0.07) == hook.values(5)["sigma_a"]
    older = build_schedule_hook(every_param_linear(), starts, knobs)
    older.load_state_dict({"fired_at": 3})
    assert older.ceilings == {} and older.values(5)["sigma_a"] == pytest.approx(0.154)


def test_a_cap_on_a_parameter_without_a_knob_is_refused(live):
    agent, clip = live
    hook = build_schedule_hook(ScheduleConfig(), read_knobs(agent, clip), make_knobs(agent, clip))
    with pytest.raises(ValueError, match="'sigma'"):
        hook.cap("sigma", 0.1, current=0.2)


@pytest.mark.parametrize("kind", ["linear", "constant"])
def test_a_value_before_the_trigger_holds_until_it_and_the_schedule_starts_from_the_start(
    live, kind
):
    agent, clip = live
    config = ScheduleConfig(
        stall_reward=60.0,
        horizon=10,
        sigma_a=ParamSchedule(kind=kind, end=0.08, before_trigger=0.3),
    )
    hook = build_schedule_hook(config, read_knobs(agent, clip), make_knobs(agent, clip))
    assert "sigma_a" in config.active()
    assert hook.apply_before_trigger() == {"sigma_a": 0.3}  # the first episode's
    assert agent.exploration.sigma.item() == pytest.approx(0.3)
    hook.on_episode_end(1, clipped_return=10.0)  # no trigger yet
    assert agent.exploration.sigma.item() == pytest.approx(0.3)
    hook.on_episode_end(2, clipped_return=80.0)  # trigger: t = 0, the start value
    assert agent.exploration.sigma.item() == pytest.approx(0.18)
    hook.on_episode_end(7, clipped_return=0.0)  # t = 5
    expected = (0.18 + 0.08) / 2 if kind == "linear" else 0.18
    assert agent.exploration.sigma.item() == pytest.approx(expected)
    fresh = build_schedule_hook(config, {**read_knobs(agent, clip), "sigma_a": 0.18}, hook.knobs)
    fresh.load_state_dict(hook.state_dict())  # a resumed run: fired, so no value before it
    assert fresh.values(7) == pytest.approx(hook.values(7))
