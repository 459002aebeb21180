"""The TD3 parts: network shapes, Xavier re-initialisation, policy delay, bootstrapping, the
per-row TD errors for prioritised replay, the Huber critic loss and the LayerNorm options."""

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

import walker_rl.devices
from walker_rl.agent import TD3Agent
from walker_rl.checkpoint import CheckpointError
from walker_rl.config import AgentConfig
from walker_rl.devices import cpu_has_bfloat16, resolve_hidden_matmul_dtype
from walker_rl.envs import make_env
from walker_rl.evaluation import actor_from_checkpoint
from walker_rl.losses import FirstCriticTD3Loss
from walker_rl.networks import BFloat16Linear, make_actor, make_critic, xavier_reinit_
from walker_rl.target_update import ForeachSoftUpdate, make_soft_update
from walker_rl.training import STORED_KEYS

HP = AgentConfig(hidden_sizes=[32, 24])


@pytest.fixture
def env():
    return make_env("normal", seed=0)


@pytest.fixture
def batch(env):
    agent = TD3Agent(24, env.action_spec, HP)
    with torch.no_grad():
        return env.rollout(256, agent.exploration_policy, break_when_any_done=False).select(
            *STORED_KEYS
        )


def test_actor_and_critics_have_the_configured_shape(env):
    agent = TD3Agent(24, env.action_spec, HP)
    linears = [m for m in agent.actor.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(24, 32), (32, 24), (24, 4)]
    assert isinstance(agent.loss, TD3Loss) and agent.loss.num_qvalue_nets == 2
    out = agent.actor(TensorDict({"observation": torch.randn(5, 24) * 100}, [5]))
    assert out["action"].abs().max() <= 1.0  # tanh output


def test_twin_critics_start_different(env):
    params = TD3Agent(24, env.action_spec, HP).loss.qvalue_network_params
    first = params.flatten_keys().values()
    assert any(not torch.equal(p[0], p[1]) for p in first)


def test_xavier_reinit_redraws_weights_and_zeroes_biases(env):
    agent = TD3Agent(24, env.action_spec, HP)
    before = [p.clone() for p in agent.actor.parameters()]
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.add_(1.0)
    xavier_reinit_(agent.actor)
    for module in agent.actor.modules():
        if isinstance(module, torch.nn.Linear):
            assert torch.all(module.bias == 0)
            bound = (6 / (module.in_features + module.out_features)) ** 0.5
            assert module.weight.abs().max() <= bound
    assert not any(torch.equal(a, b) for a, b in zip(before, agent.actor.parameters(), strict=True))


def test_collector_acts_with_the_reinitialised_weights(env):
    """The collector must use the agent's actor itself, not a copy of it."""
    agent = TD3Agent(24, env.action_spec, HP)
    agent.exploration.sigma.fill_(0.0)
    collector = Collector(
        env,
        agent.exploration_policy,
        frames_per_batch=4,
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
    batches = iter(collector)
    first = next(batches)
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.zero_()
    second = next(batches)
    collector.shutdown()
    assert first["action"].abs().sum() > 0
    assert torch.all(second["action"] == 0)  # tanh(0): the zeroed weights were used


def test_policy_delay_updates_the_actor_every_second_step(env, batch):
    agent = TD3Agent(24, env.action_spec, HP)
    actor_before = [p.clone() for p in agent.actor.parameters()]
    target_before = agent.loss.target_actor_network_params.clone()
    critic_before = agent.loss.qvalue_network_params.clone()

    def actor_unchanged():
        pairs = zip(actor_before, agent.actor.parameters(), strict=True)
        return all(torch.equal(a, b) for a, b in pairs)

    first = agent.update(batch)
    assert "loss_actor" not in first
    assert actor_unchanged()
    assert (agent.loss.target_actor_network_params == target_before).all()
    assert not (agent.loss.qvalue_network_params == critic_before).all()
    second = agent.update(batch)
    assert "loss_actor" in second
    assert not actor_unchanged()
    assert not (agent.loss.target_actor_network_params == target_before).all()


def test_soft_update_moves_targets_by_tau(env, batch):
    agent = TD3Agent(24, env.action_spec, AgentConfig(hidden_sizes=[8], tau=0.25))
    target = agent.loss.target_qvalue_network_params.clone()
    agent.update(batch)
    agent.update(batch)  # second update: actor step, then the soft update
    online = agent.loss.qvalue_network_params
    expected = target.apply(lambda t, o: 0.75 * t + 0.25 * o, online)
    got = agent.loss.target_qvalue_network_params
    for key, value in expected.items(True, True):
        assert torch.allclose(got[key], value, atol=1e-6), key


def test_truncation_bootstraps_and_a_fall_does_not(env, batch):
    """TD0 target = r + gamma * (1 - terminated) * Q': a time limit is not the end of value."""
    agent = TD3Agent(24, env.action_spec, HP)
    agent.loss.policy_noise = 0.0
    sample = batch[:2].clone()
    sample["next", "reward"] = torch.zeros(2, 1)
    sample["next", "done"] = torch.ones(2, 1, dtype=torch.bool)
    sample["next", "terminated"] = torch.tensor([[False], [True]])  # truncated, then a fall
    target = agent.loss.value_loss(sample)[1]["target_value"]
    assert target[0] != 0 and target[1] == 0


def test_n_step_transitions_discount_the_bootstrap_by_gamma_to_their_steps(env, batch):
    """NStepReturn's steps_to_next_obs reaches TD0: target = r + gamma^k (1 - terminated) Q'."""
    agent = TD3Agent(24, env.action_spec, HP)
    agent.loss.policy_noise = 0.0
    sample = batch[:3].clone()
    sample["next", "terminated"] = torch.zeros(3, 1, dtype=torch.bool)
    one_step = agent.loss.value_loss(sample)[1]["target_value"]
    sample["steps_to_next_obs"] = torch.tensor([[1], [2], [5]])
    n_step = agent.loss.value_loss(sample)[1]["target_value"]
    reward = sample["next", "reward"].flatten()
    bootstrap = (one_step - reward) / HP.gamma
    assert torch.allclose(n_step, reward + HP.gamma ** torch.tensor([1.0, 2.0, 5.0]) * bootstrap)
    assert not torch.allclose(n_step, one_step)


def _torchrl_parts_agent(env, hp):
    """A TD3Agent with TorchRL's own TD3Loss.actor_loss (both critics) and SoftUpdate, for
    comparisons. The loss object stays (its parameters and state); only its class changes."""
    agent = TD3Agent(24, env.action_spec, hp)
    agent.loss.__class__ = TD3Loss
    agent._actor_loss = agent.loss.actor_loss
    agent.target_updater = make_soft_update(agent.loss, 1.0 - agent.target_updater.eps, SoftUpdate)
    return agent


def test_updates_match_torchrl_td3loss_and_softupdate_exactly(env, batch):
    """FirstCriticTD3Loss and ForeachSoftUpdate are faster, not different: same numbers."""
    ours, theirs = TD3Agent(24, env.action_spec, HP), _torchrl_parts_agent(env, HP)
    assert isinstance(ours.loss, FirstCriticTD3Loss)
    assert isinstance(ours.target_updater, ForeachSoftUpdate)
    assert type(theirs.loss) is TD3Loss and type(theirs.target_updater) is SoftUpdate
    theirs.loss.load_state_dict(ours.loss.state_dict())
    losses = {}
    for name, agent in (("ours", ours), ("theirs", theirs)):
        torch.manual_seed(0)  # the target-policy noise
        losses[name] = [agent.update(batch[i * 64 : (i + 1) * 64]) for i in range(4)]
    for a, b in zip(losses["ours"], losses["theirs"], strict=True):
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert "loss_actor" in losses["ours"][-1]
    mine, reference = ours.loss.state_dict(), theirs.loss.state_dict()
    assert all(torch.equal(mine[k], reference[k]) for k in reference)


def test_soft_update_still_reaches_the_targets_after_loading_a_state(env, batch):
    """ForeachSoftUpdate keeps the loss's tensors from its first step; loading is in place."""
    agent = TD3Agent(24, env.action_spec, AgentConfig(hidden_sizes=[8], tau=0.25))
    agent.update(batch)
    agent.update(batch)  # first soft update: the tensor lists are collected
    agent.load_state_dict(TD3Agent(24, env.action_spec, AgentConfig(hidden_sizes=[8])).state_dict())
    target = agent.loss.target_actor_network_params.clone()
    agent.update(batch)
    agent.update(batch)
    expected = target.apply(lambda t, o: 0.75 * t + 0.25 * o, agent.loss.actor_network_params)
    got = agent.loss.target_actor_network_params
    assert all(torch.allclose(got[k], v, atol=1e-6) for k, v in expected.items(True, True))


def _torchrl_td3loss(env, hp, loss_function):
    """TorchRL's own TD3Loss (vmapped critics) as the agent builds it, for comparisons."""
    reference = TD3Loss(
        actor_network=make_actor(24, 4, hp.hidden_sizes, layer_norm=hp.actor_layer_norm),
        qvalue_network=make_critic(24, 4, hp.hidden_sizes, layer_norm=hp.critic_layer_norm),
        action_spec=env.action_spec,
        num_qvalue_nets=2,
        policy_noise=hp.sigma_t,
        noise_clip=hp.noise_clip,
        loss_function=loss_function,
        delay_actor=True,
        delay_qvalue=True,
    )
    reference.make_value_estimator(ValueEstimators.TD0, gamma=hp.gamma)
    return reference


@pytest.mark.parametrize("layer_norm", [False, True], ids=["plain", "layer-norm"])
@pytest.mark.parametrize(
    ("critic_loss", "loss_function"), [("l2", "l2"), ("huber", "smooth_l1")], ids=["l2", "huber"]
)
def test_update_writes_td_error_and_the_configured_critic_loss(
    env, batch, critic_loss, loss_function, layer_norm
):
    hp = AgentConfig(
        hidden_sizes=[32, 24],
        critic_loss=critic_loss,
        critic_layer_norm=layer_norm,
        actor_layer_norm=layer_norm,
    )
    agent = TD3Agent(24, env.action_spec, hp)
    reference = _torchrl_td3loss(env, hp, loss_function)
    reference.load_state_dict(agent.loss.state_dict())
    other = _torchrl_td3loss(env, hp, {"l2": "smooth_l1", "smooth_l1": "l2"}[loss_function])
    other.load_state_dict(agent.loss.state_dict())
    rows = batch[:64].clone()

    torch.manual_seed(0)  # the target-policy noise
    expected_loss, info = reference.value_loss(rows.clone())
    torch.manual_seed(0)
    forward = rows.clone()
    reference(forward)  # TD3Loss.forward: max over critics of the squared errors, per row
    torch.manual_seed(0)
    other_loss, _ = other.value_loss(rows.clone())
    torch.manual_seed(0)
    sample = rows.clone()
    losses = agent.update(sample)

    assert info["td_error"].shape == (2, 64)
    td_error = sample["td_error"]
    assert td_error.shape == (64,) and not td_error.requires_grad
    torch.testing.assert_close(td_error, info["td_error"].max(0).values.sqrt())
    torch.testing.assert_close(td_error**2, forward["td_error"])
    delta = (info["pred_value"] - info["target_value"]).abs()  # [critics, rows]
    torch.testing.assert_close(td_error, delta.max(0).values)
    torch.testing.assert_close(losses["loss_qvalue"], expected_loss.detach())
    assert not torch.allclose(losses["loss_qvalue"], other_loss.detach())  # l2 != smooth_l1


def test_huber_loss_is_linear_beyond_an_error_of_one(env, batch):
    """Huber: 0.5 delta ** 2 below |delta| = 1, |delta| - 0.5 above, summed over the critics."""
    agent = TD3Agent(24, env.action_spec, AgentConfig(hidden_sizes=[32, 24], critic_loss="huber"))
    rows = batch[:64].clone()
    rows["next", "reward"] = rows["next", "reward"] + 5 * torch.randn(64, 1)  # big errors too
    torch.manual_seed(0)
    _, info = agent.loss.value_loss(rows.clone())
    torch.manual_seed(0)
    losses = agent.update(rows)
    delta = (info["pred_value"] - info["target_value"]).abs()
    assert (delta > 1).any() and (delta < 1).any()
    huber = torch.where(delta < 1, 0.5 * delta**2, delta - 0.5)
    torch.testing.assert_close(losses["loss_qvalue"], huber.sum(0).mean())


def _layer_norms(module):
    return [m for m in module.modules() if isinstance(m, torch.nn.LayerNorm)]


@pytest.mark.parametrize(
    ("critic_layer_norm", "actor_layer_norm"), [(False, False), (True, False), (False, True)]
)
def test_layer_norm_options_add_layer_norms(env, critic_layer_norm, actor_layer_norm):
    hp = AgentConfig(
        hidden_sizes=[32, 24],
        critic_layer_norm=critic_layer_norm,
        actor_layer_norm=actor_layer_norm,
    )
    agent = TD3Agent(24, env.action_spec, hp)
    actor_norms = _layer_norms(agent.actor)
    critic_norms = _layer_norms(agent.loss.qvalue_network)
    assert len(actor_norms) == (2 if actor_layer_norm else 0)
    assert len(critic_norms) == (2 if critic_layer_norm else 0)
    assert [m.normalized_shape for m in actor_norms + critic_norms] == [(32,), (24,)] * (
        actor_layer_norm + critic_layer_norm
    )
    if critic_layer_norm:  # one normalisation per hidden layer, between Linear and ReLU
        layers = list(agent.loss.qvalue_network.module.children())
        kinds = [type(m).__name__ for m in layers]
        assert kinds == ["Linear", "LayerNorm", "ReLU", "Linear", "LayerNorm", "ReLU", "Linear"]
        # both critics have their own LayerNorm parameters, and the critic loss trains them
        norm_params = {
            k: v.clone()
            for k, v in agent.loss.qvalue_network_params.flatten_keys().items()
            if k.startswith(("module.1.", "module.4."))
        }
        assert len(norm_params) == 4 and all(v.shape[0] == 2 for v in norm_params.values())
        with torch.no_grad():
            rows = env.rollout(64, agent.exploration_policy, break_when_any_done=False)
        agent.update(rows.select(*STORED_KEYS))
        after = agent.loss.qvalue_network_params.flatten_keys()
        assert any(not torch.equal(after[k], v) for k, v in norm_params.items())


def test_xavier_reinit_resets_layer_norms():
    actor = make_actor(24, 4, [32, 24], layer_norm=True)
    critic = make_critic(24, 4, [32, 24], layer_norm=True)
    for module in (actor, critic):
        norms = _layer_norms(module)
        assert len(norms) == 2
        with torch.no_grad():
            for norm in norms:
                norm.weight.uniform_(2.0, 3.0)
                norm.bias.uniform_(0.5, 1.0)
        xavier_reinit_(module)
        for norm in norms:
            assert torch.all(norm.weight == 1) and torch.all(norm.bias == 0)


@pytest.mark.parametrize("actor_layer_norm", [False, True])
def test_actor_from_checkpoint_rebuilds_the_layer_norm_actor(env, actor_layer_norm):
    hp = AgentConfig(hidden_sizes=[32, 24], actor_layer_norm=actor_layer_norm)
    agent = TD3Agent(24, env.action_spec, hp)
    with torch.no_grad():
        for norm in _layer_norms(agent.actor):
            norm.weight.uniform_(0.5, 2.0)  # not the initial values, so loading must happen
            norm.bias.uniform_(-1.0, 1.0)
    state = {
        "observation_size": 24,
        "action_size": 4,
        "config": {"agent": {"hidden_sizes": [32, 24], "actor_layer_norm": actor_layer_norm}},
        "agent": agent.state_dict(),
    }
    actor = actor_from_checkpoint(state)
    assert len(_layer_norms(actor)) == (2 if actor_layer_norm else 0)
    observations = TensorDict({"observation": torch.randn(16, 24)}, [16])
    with torch.no_grad():
        expected = agent.actor(observations.clone())["action"]
        torch.testing.assert_close(actor(observations.clone())["action"], expected)
    # a checkpoint whose config does not say how its actor was built is refused, not misread
    state["config"]["agent"]["actor_layer_norm"] = not actor_layer_norm
    with pytest.raises(CheckpointError, match="usable actor"):
        actor_from_checkpoint(state)


def test_bfloat16_linear_rounds_only_its_product():
    torch.manual_seed(0)
    dense = torch.nn.Linear(64, 48)
    rounded = BFloat16Linear(64, 48)
    rounded.load_state_dict(dense.state_dict())
    assert rounded.state_dict().keys() == dense.state_dict().keys()
    inputs = torch.randn(32, 64, requires_grad=True)
    out = rounded(inputs)
    expected = dense(inputs)
    assert out.dtype == torch.float32
    assert not torch.equal(out, expected)  # the product really was rounded
    torch.testing.assert_close(out, expected, rtol=0.02, atol=0.02)
    out.square().sum().backward()
    expected.square().sum().backward()
    assert rounded.weight.grad.dtype == torch.float32 and inputs.grad.dtype == torch.float32
    torch.testing.assert_close(rounded.weight.grad, dense.weight.grad, rtol=0.05, atol=0.05)


@pytest.mark.parametrize("layer_norm", [False, True])
@pytest.mark.parametrize(
    ("hidden_sizes", "between_hidden"), [([32], 0), ([32, 24], 1), ([32, 24, 16], 2)]
)
def test_bfloat16_rounds_only_the_products_between_hidden_layers(
    hidden_sizes, between_hidden, layer_norm
):
    for make in (make_actor, make_critic):
        net = make(24, 4, hidden_sizes, layer_norm=layer_norm, hidden_matmul_dtype="bfloat16")
        linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
        rounded = [isinstance(m, BFloat16Linear) for m in linears]
        assert rounded == [False] + [True] * between_hidden + [False]
        assert not any(isinstance(m, BFloat16Linear) for m in make(24, 4, hidden_sizes).modules())


@pytest.mark.parametrize("native", [False, True])
@pytest.mark.parametrize("dtype", ["float32", "bfloat16", "auto"])
def test_auto_rounds_to_bfloat16_only_on_a_cpu_with_bfloat16_instructions(
    env, dtype, native, monkeypatch
):
    monkeypatch.setattr(walker_rl.devices, "cpu_has_bfloat16", lambda: native)
    on_cpu = {"auto": "bfloat16" if native else "float32"}.get(dtype, dtype)
    assert resolve_hidden_matmul_dtype(dtype, "cpu") == on_cpu
    assert resolve_hidden_matmul_dtype(dtype, "cuda:0") == ("float32" if dtype == "auto" else dtype)
    agent = TD3Agent(
        24, env.action_spec, AgentConfig(hidden_sizes=[32, 24], hidden_matmul_dtype=dtype)
    )
    assert agent.hidden_matmul_dtype == on_cpu
    for net in (agent.actor, agent.loss.qvalue_network):
        rounded = any(isinstance(m, BFloat16Linear) for m in net.modules())
        assert rounded == (on_cpu == "bfloat16")


@pytest.mark.skipif(not Path("/proc/cpuinfo").exists(), reason="reads Linux's /proc/cpuinfo")
def test_bfloat16_instructions_are_those_the_cpu_lists():
    flags = set(Path("/proc/cpuinfo").read_text().split())
    assert cpu_has_bfloat16() == bool({"avx512_bf16", "amx_tile"} & flags)


def test_a_bfloat16_agent_updates_and_its_checkpoint_plays_the_same_actor(env, batch):
    hp = AgentConfig(hidden_sizes=[32, 24], hidden_matmul_dtype="bfloat16", policy_delay=1)
    agent = TD3Agent(24, env.action_spec, hp)
    before = [p.detach().clone() for p in agent.loss.parameters()]
    losses = agent.update(batch[:64].clone())
    assert all(torch.isfinite(v).all() for v in losses.values())
    after = list(agent.loss.parameters())
    assert all(p.dtype == torch.float32 for p in after)
    assert any(not torch.equal(b, a) for b, a in zip(before, after, strict=True))
    state = {
        "observation_size": 24,
        "action_size": 4,
        "config": {"agent": {"hidden_sizes": [32, 24], "hidden_matmul_dtype": "bfloat16"}},
        "agent": agent.state_dict(),
    }
    actor = actor_from_checkpoint(state)
    assert any(isinstance(m, BFloat16Linear) for m in actor.modules())
    observations = TensorDict({"observation": torch.randn(16, 24)}, [16])
    with torch.no_grad():
        expected = agent.actor(observations.clone())["action"]
        assert torch.equal(actor(observations.clone())["action"], expected)
    state["config"]["agent"]["hidden_matmul_dtype"] = "float16"
    with pytest.raises(CheckpointError, match="usable actor"):
        actor_from_checkpoint(state)


AVERAGES = ["acting_average", "candidate_average"]


def averaged(average: str) -> AgentConfig:
    """Small networks, one actor update per update, and ``average`` over 50 env steps."""
    return AgentConfig(hidden_sizes=[32, 24], policy_delay=1, **{f"{average}_frames": 50})


def test_the_collector_acts_with_the_acting_average(env):
    agent = TD3Agent(24, env.action_spec, averaged("acting_average"))
    acting = agent.exploration_policy[0]
    assert acting is agent.acting_average.module and acting is not agent.actor
    assert agent.candidate_actor is agent.actor


def test_best_pt_scores_the_candidate_average_and_the_collector_the_actor(env):
    agent = TD3Agent(24, env.action_spec, averaged("candidate_average"))
    assert agent.exploration_policy[0] is agent.actor
    assert agent.candidate_actor is agent.candidate_average.module
    assert agent.candidate_actor is not agent.actor


@pytest.mark.parametrize("average", AVERAGES)
def test_the_average_follows_the_actor(env, batch, average):
    agent = TD3Agent(24, env.action_spec, averaged(average))
    module = getattr(agent, average).module
    start = [p.clone() for p in module.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(start, agent.actor.parameters(), strict=True))
    agent.update(batch)  # one actor update: the average moves 1/50 of the way
    for before, online, moved in zip(
        start, agent.actor.parameters(), module.parameters(), strict=True
    ):
        assert not torch.equal(online, before)
        assert torch.allclose(moved, before + (online - before) / 50, atol=1e-7)
    assert not any(p.requires_grad for p in module.parameters())


@pytest.mark.parametrize("average", AVERAGES)
def test_reinit_actor_restarts_the_average_from_the_new_draw(env, batch, average):
    agent = TD3Agent(24, env.action_spec, averaged(average))
    agent.update(batch)
    agent.reinit_actor()
    module = getattr(agent, average).module
    pairs = zip(agent.actor.parameters(), module.parameters(), strict=True)
    assert all(torch.equal(online, moved) for online, moved in pairs)


@pytest.mark.parametrize("average", AVERAGES)
def test_the_average_is_saved_and_restored_with_the_agent(env, batch, average):
    agent = TD3Agent(24, env.action_spec, averaged(average))
    for _ in range(3):
        agent.update(batch)
    restored = TD3Agent(24, env.action_spec, averaged(average))
    restored.load_state_dict(agent.state_dict())
    pairs = zip(
        getattr(agent, average).module.parameters(),
        getattr(restored, average).module.parameters(),
        strict=True,
    )
    assert all(torch.equal(a, b) for a, b in pairs)
    # a checkpoint of a run without the average starts it from the restored actor
    plain = TD3Agent(24, env.action_spec, HP)
    plain.update(batch)
    late = TD3Agent(24, env.action_spec, averaged(average))
    late.load_state_dict(plain.state_dict())
    pairs = zip(plain.actor.parameters(), getattr(late, average).module.parameters(), strict=True)
    assert all(torch.equal(a, b) for a, b in pairs)
    assert average not in plain.state_dict()
