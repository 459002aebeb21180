"""TD3-FORK (``agent=fork``): the model networks' losses, the forward-looking actor loss (and
that with weight 0 it is TD3Loss's), the adaptive weight, checkpoints and resume, tiny runs
on both terrains, and the one-line errors of its keys."""

import csv

import pytest
import torch
from conftest import DEVICES, TINY, assert_same_optimizer_moments, run_train, whole_and_resumed
from tensordict import TensorDict
from torchrl.objectives import TD3Loss, ValueEstimators

from walker_rl.agent import ForkAgent, TD3Agent, make_agent
from walker_rl.checkpoint import load_checkpoint, save_checkpoint
from walker_rl.compose import compose_config, compose_train_config
from walker_rl.config import AgentConfig, ConfigError, ForkConfig
from walker_rl.envs import make_env
from walker_rl.fork import (
    ForkTD3Loss,
    adaptive_fork_weight,
    make_reward_network,
    make_system_network,
)
from walker_rl.networks import make_actor, make_critic
from walker_rl.training import STORED_KEYS

SMALL_FORK = ForkConfig(system_hidden_sizes=[16, 16], reward_hidden_sizes=[16])
HP = AgentConfig(kind="fork", hidden_sizes=[32, 24], fork=SMALL_FORK)
FORK_TINY = [
    *TINY,
    "agent=fork",
    "agent.fork.system_hidden_sizes=[32]",
    "agent.fork.reward_hidden_sizes=[32]",
    "agent.fork.model_error_threshold=10",  # so the FORK term is used from the first updates
    "logger.update_every=1",
]


@pytest.fixture(scope="module")
def env():
    return make_env("normal", seed=0)


@pytest.fixture(scope="module")
def batch(env):
    agent = TD3Agent(24, env.action_spec, HP)
    with torch.no_grad():
        rollout = env.rollout(256, agent.exploration_policy, break_when_any_done=False)
    return rollout.select(*STORED_KEYS)


def fork_loss(env, horizon=2, weight=0.6, threshold=10.0, **td3_arguments):
    torch.manual_seed(0)
    loss = ForkTD3Loss(
        system_network=make_system_network(24, 4, [16]),
        reward_network=make_reward_network(24, 4, [16]),
        actor_network=make_actor(24, 4, [32]),
        qvalue_network=make_critic(24, 4, [32]),
        action_spec=env.action_spec,
        horizon=horizon,
        weight=weight,
        model_error_threshold=threshold,
        **td3_arguments,
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    return loss


def grads(params):
    return {k: v.grad for k, v in params.items(True, True)}


def zero_grads(loss):
    for p in loss.parameters():
        p.grad = None


def test_networks_have_the_configured_shapes():
    system = make_system_network(24, 4, [40, 30])
    reward = make_reward_network(24, 4, [20])
    td = TensorDict(
        {"observation": torch.randn(5, 24), "action": torch.rand(5, 4), "next": {}}, [5]
    )
    td["next", "observation"] = torch.randn(5, 24)
    assert system(td)["next", "predicted_observation"].shape == (5, 24)
    assert reward(td)["next", "predicted_reward"].shape == (5, 1)
    widths = [
        (m.in_features, m.out_features) for m in reward.modules() if isinstance(m, torch.nn.Linear)
    ]
    assert widths == [(52, 20), (20, 1)]


def test_model_loss_trains_only_the_model_networks(env, batch):
    loss = fork_loss(env)
    total, info = loss.model_loss(batch)
    assert total.shape == info["loss_system"].shape == info["loss_reward"].shape == ()
    assert torch.equal(total, info["loss_system"] + info["loss_reward"])
    total.backward()
    for name in ("system_network_params", "reward_network_params"):
        assert all(g is not None and g.abs().sum() > 0 for g in grads(getattr(loss, name)).values())
    for name in ("actor_network_params", "qvalue_network_params"):
        assert all(g is None for g in grads(getattr(loss, name)).values())
    assert loss.model_error == info["loss_system"]  # the gate's input
    observations = torch.cat([batch["observation"], batch["next", "observation"]])
    assert loss.observation_low == min(observations.min(), 0)
    assert loss.observation_high == max(observations.max(), 0)


@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_actor_loss_reaches_the_actor_only(env, batch, horizon):
    loss = fork_loss(env, horizon=horizon)
    loss.model_loss(batch)
    zero_grads(loss)
    value, info = loss.actor_loss(batch)
    assert value.shape == info["loss_fork"].shape == ()
    assert info["fork_weight"] == pytest.approx(0.6)
    value.backward()
    assert all(g.abs().sum() > 0 for g in grads(loss.actor_network_params).values())
    for name in ("qvalue_network_params", "system_network_params", "reward_network_params"):
        assert all(g is None for g in grads(getattr(loss, name)).values()), name


def test_fork_term_is_the_model_s_discounted_look_ahead(env, batch):
    """horizon 2: F = -mean[R(s, s1, pi(s)) + g R(s1, s2, pi(s1)) + g^2 Q1(s2, pi(s2))]."""
    loss = fork_loss(env, horizon=2)
    loss.model_loss(batch)
    low, high = loss.observation_low, loss.observation_high
    actor, system, reward = loss.actor_network, loss.system_network, loss.reward_network
    critic = loss.qvalue_network
    with torch.no_grad():
        p_actor, p_system = loss.actor_network_params, loss.system_network_params
        p_reward, p_critic = loss.reward_network_params, loss.qvalue_network_params[0]

        def act(s):
            with p_actor.to_module(actor):
                return actor(TensorDict({"observation": s}, [len(s)]))["action"]

        def step(s, a):
            with p_system.to_module(system):
                td = TensorDict({"observation": s, "action": a}, [len(s)])
                return system(td)["next", "predicted_observation"].clamp(low, high)

        def r(s, s_next, a):
            td = TensorDict(
                {"observation": s, "action": a, "next": {"observation": s_next}}, [len(s)]
            )
            with p_reward.to_module(reward):
                return reward(td)["next", "predicted_reward"].squeeze(-1)

        def q(s, a):
            with p_critic.to_module(critic):
                td = TensorDict({"observation": s, "action": a}, [len(s)])
                return critic(td)["state_action_value"].squeeze(-1)

        s0 = batch["observation"]
        a0 = act(s0)
        s1 = step(s0, a0)
        a1 = act(s1)
        s2 = step(s1, a1)
        expected = -(r(s0, s1, a0) + 0.99 * r(s1, s2, a1) + 0.99**2 * q(s2, act(s2))).mean()
        _, info = loss.actor_loss(batch)
    torch.testing.assert_close(info["loss_fork"], expected)


@pytest.mark.parametrize("horizon", [1, 2])
@pytest.mark.parametrize("reason", ["weight 0", "gate closed"])
def test_without_the_fork_term_the_actor_loss_is_td3loss_exactly(env, batch, horizon, reason):
    weight, threshold = (0.0, 10.0) if reason == "weight 0" else (0.6, 1e-9)
    # both loop over the critics, as the eager agent's loss does (vmap rounds differently)
    loss = fork_loss(env, horizon, weight, threshold, deactivate_vmap=True)
    reference = TD3Loss(
        actor_network=make_actor(24, 4, [32]),
        qvalue_network=make_critic(24, 4, [32]),
        action_spec=env.action_spec,
        deactivate_vmap=True,
    )
    reference.load_state_dict(
        {k: v for k, v in loss.state_dict().items() if k in reference.state_dict()}
    )
    loss.model_loss(batch)
    zero_grads(loss)
    ours, info = loss.actor_loss(batch)
    theirs, _ = reference.actor_loss(batch)
    assert info["fork_weight"] == 0.0 and info["loss_fork"] != 0.0
    assert torch.equal(ours, theirs)
    ours.backward()
    theirs.backward()
    mine, reference_grads = grads(loss.actor_network_params), grads(reference.actor_network_params)
    assert all(torch.equal(mine[k], reference_grads[k]) for k in reference_grads)


def test_forward_returns_every_loss_and_the_priorities(env, batch):
    loss = fork_loss(env)
    sample = batch.clone()
    out = loss(sample)
    assert {"loss_actor", "loss_qvalue", "loss_system", "loss_reward", "loss_fork"} <= set(
        out.keys()
    )
    assert sample["td_error"].shape == (len(batch),)


@pytest.mark.parametrize(
    "average,expected", [(-120.0, 0.6), (0.0, 0.6), (75.0, 0.45), (300.0, 0.0), (320.0, 0.0)]
)
def test_adaptive_weight(average, expected):
    assert adaptive_fork_weight(0.6, average, 300.0) == pytest.approx(expected)


@pytest.mark.parametrize("adaptive", [True, False])
def test_the_agent_sets_its_weight_after_each_episode(env, adaptive):
    hp = AgentConfig(kind="fork", hidden_sizes=[8], fork=ForkConfig(adaptive_weight=adaptive))
    agent = make_agent(24, env.action_spec, hp)
    assert isinstance(agent, ForkAgent) and agent.loss.fork_weight == pytest.approx(0.6)
    agent.episode_ended(160.0)  # half of the default weight_return, 320
    assert agent.loss.fork_weight == pytest.approx(0.3 if adaptive else 0.6)


def test_the_model_optimiser_is_not_on_the_lr_schedule(env):
    agent = ForkAgent(24, env.action_spec, HP)
    assert agent.model_optimizer not in agent.optimizers
    assert agent.model_optimizer.param_groups[0]["lr"] == SMALL_FORK.model_lr


def test_a_saved_and_loaded_agent_continues_exactly(env, batch, tmp_path):
    hp = AgentConfig(
        kind="fork",
        hidden_sizes=[32, 24],
        fork=ForkConfig(
            system_hidden_sizes=[16], reward_hidden_sizes=[16], model_error_threshold=10.0
        ),
    )
    first = ForkAgent(24, env.action_spec, hp)
    for i in range(3):
        first.update(batch[i * 32 : (i + 1) * 32])
    first.episode_ended(64.0)  # a fifth of weight_return 320: w = 0.6 * 0.8
    save_checkpoint(tmp_path / "agent.pt", {"agent": first.state_dict()})
    state = load_checkpoint(tmp_path / "agent.pt")  # weights_only: plain data only
    assert state["agent"]["model_optimizer"]["state"]  # Adam moments of the model networks
    second = ForkAgent(24, env.action_spec, hp)
    second.load_state_dict(state["agent"])
    results = []
    for agent in (first, second):
        torch.manual_seed(1)
        results.append([agent.update(batch[i * 32 : (i + 1) * 32]) for i in range(3, 7)])
    for a, b in zip(*results, strict=True):
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    actor_updates = [r for r in results[0] if "loss_fork" in r]
    assert actor_updates and actor_updates[-1]["fork_weight"] == pytest.approx(0.48)
    mine, theirs = first.state_dict(), second.state_dict()
    assert all(torch.equal(v, theirs["loss"][k]) for k, v in mine["loss"].items())
    for i, moments in mine["model_optimizer"]["state"].items():
        for key, value in moments.items():
            assert torch.equal(value, theirs["model_optimizer"]["state"][i][key])


def test_agent_fork_composes_today_s_default_plus_the_kind():
    default, fork = compose_config(), compose_config(["agent=fork"])
    assert default.agent.kind == "td3" and fork.agent.kind == "fork"
    fork.agent.kind = "td3"
    assert fork == default
    config = compose_train_config(["env=hardcore", "agent=fork", "schedule=cosine"])
    assert config.agent.kind == "fork" and config.replay.sampler == "fade"


def updates_rows(run_dir):
    with open(run_dir / "updates.csv", newline="") as file:
        return list(csv.DictReader(file))


@pytest.mark.parametrize("terrain", ["normal", "hardcore"])
def test_a_tiny_fork_run(terrain, tmp_path):
    run_train(*FORK_TINY, f"env={terrain}", run_dir=tmp_path)
    rows = updates_rows(tmp_path)
    assert {"loss_system", "loss_reward", "loss_fork", "fork_weight"} <= set(rows[0])
    actor_rows = [r for r in rows if r["loss_fork"]]
    assert actor_rows and all(float(r["fork_weight"]) > 0 for r in actor_rows)
    state = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert state["config"]["agent"]["kind"] == "fork"
    assert "model_optimizer" in state["agent"]
    assert any(k.startswith("system_network_params.") for k in state["agent"]["loss"])
    assert (tmp_path / "checkpoints" / "best.pt").is_file()


@pytest.mark.parametrize("device", DEVICES)
def test_resume_of_a_fork_run_reaches_the_uninterrupted_state(device, tmp_path):
    small = [*FORK_TINY, "frames_per_batch=1", "total_frames=5000", "checkpoint.save_buffer=true"]
    small.append(f"device={device}")
    whole, split = whole_and_resumed(*small, tmp_path=tmp_path)
    a = load_checkpoint(whole / "checkpoints" / "last.pt")["agent"]
    b = load_checkpoint(split / "checkpoints" / "last.pt")["agent"]
    assert a["num_updates"] == b["num_updates"]
    for key, value in a["loss"].items():  # networks, model networks, weight, observation range
        assert torch.equal(value, b["loss"][key]), key
    assert_same_optimizer_moments(a, b, ("actor_optimizer", "critic_optimizer", "model_optimizer"))


@pytest.mark.parametrize(
    "override,message",
    [
        ("agent.kind=sac", "agent.kind=sac: must be one of td3, fork"),
        ("agent.fork.horizon=0", "agent.fork.horizon=0: must be >= 1"),
        ("agent.fork.weight=-1", "agent.fork.weight=-1: must be >= 0"),
        ("agent.fork.model_lr=0", "agent.fork.model_lr=0: must be a finite number > 0"),
        ("agent.fork.weight_return=0", "agent.fork.weight_return=0: must be a finite number > 0"),
        (
            "agent.fork.model_error_threshold=-0.1",
            "agent.fork.model_error_threshold=-0.1: must be a finite number > 0",
        ),
        (
            "agent.fork.system_hidden_sizes=[]",
            "agent.fork.system_hidden_sizes=[]: must be a non-empty list of positive layer "
            "widths, e.g. [400,300]",
        ),
        ("agent.fork.adaptive_weight=maybe", "agent.fork.adaptive_weight=maybe: must be true or"),
        ("agent.n_steps=3", "agent.n_steps=3: agent=fork needs 1"),
    ],
)
def test_bad_fork_values_are_one_line_errors(override, message):
    with pytest.raises(ConfigError) as error:
        compose_train_config(["agent=fork", override])
    assert str(error.value).startswith(message) and "\n" not in str(error.value)


def test_an_unknown_agent_option_is_one_line_on_the_command_line(tmp_path):
    result = run_train("agent=sac", run_dir=tmp_path, check=False)
    assert result.returncode == 2
    assert result.stderr.strip() == "error: agent=sac: no such option; choose one of fork, td3"


def test_compiled_fork_updates_compute_the_eager_ones(env, batch):
    hp = AgentConfig(
        kind="fork",
        hidden_sizes=[16],
        batch_size=64,
        fork=ForkConfig(
            system_hidden_sizes=[16], reward_hidden_sizes=[16], model_error_threshold=10.0
        ),
    )
    compiled = ForkAgent(24, env.action_spec, hp, compile_losses=True, compile_backend="aot_eager")
    eager = ForkAgent(24, env.action_spec, hp)
    eager.load_state_dict(compiled.state_dict())
    for i in range(2):
        results = []
        for agent in (compiled, eager):
            torch.manual_seed(i)  # the target-policy noise
            results.append(agent.update(batch[i * 64 : (i + 1) * 64]))
        assert results[0].keys() == results[1].keys()
        for key, value in results[0].items():
            torch.testing.assert_close(value, results[1][key], msg=key)
    assert "loss_fork" in results[0] and results[0]["fork_weight"] > 0
