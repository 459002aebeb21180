"""``compile=true``: the compiled TD3 update computes what the eager one does, and scheduled
values change without recompiling."""

import itertools

import pytest
import torch
import torch._dynamo
import torch._inductor.config
from conftest import DEVICES
from torch._dynamo.utils import counters

from walker_rl.agent import TD3Agent
from walker_rl.compiling import compile_loss, compile_or_fall_back, inductor_failure, own_code
from walker_rl.config import (
    COMPILE_BACKENDS,
    AgentConfig,
    ConfigError,
    TrainConfig,
)
from walker_rl.envs import make_env
from walker_rl.knobs import make_knobs
from walker_rl.networks import xavier_reinit_
from walker_rl.replay import make_replay_buffer
from walker_rl.training import STORED_KEYS

HP = AgentConfig(hidden_sizes=[32, 32])
# the default recipe's learner (conf/learner/walker.yaml): LayerNorm critics, LAP's Huber loss
WALKER_HP = AgentConfig(hidden_sizes=[32, 32], critic_layer_norm=True, critic_loss="huber")
BFLOAT16_HP = AgentConfig(hidden_sizes=[32, 32], hidden_matmul_dtype="bfloat16")


@pytest.fixture(scope="module")
def normal_env():
    return make_env("normal", seed=0)


@pytest.fixture(scope="module")
def buffer(normal_env):
    torch.manual_seed(0)  # the same transitions whichever tests ran before
    agent = TD3Agent(24, normal_env.action_spec, HP)
    with torch.no_grad():
        rollout = normal_env.rollout(400, agent.exploration_policy, break_when_any_done=False)
    buffer = make_replay_buffer(1000)
    buffer.extend(rollout.select(*STORED_KEYS))
    return buffer


def flat_parameters(agent: TD3Agent) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in agent.loss.parameters()])


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("hp", [HP, WALKER_HP, BFLOAT16_HP], ids=["td3", "walker", "bfloat16"])
@pytest.mark.parametrize("backend", COMPILE_BACKENDS)
def test_compiled_update_matches_eager(normal_env, buffer, backend, hp, device):
    torch.manual_seed(0)
    eager = TD3Agent(24, normal_env.action_spec, hp, device=device)
    torch.manual_seed(0)
    compiled = TD3Agent(
        24, normal_env.action_spec, hp, device=device, compile_losses=True, compile_backend=backend
    )
    assert torch.equal(flat_parameters(eager), flat_parameters(compiled))
    # inductor draws its own random numbers unless told to use eager's generator
    with torch._inductor.config.patch(fallback_random=True):
        for step in range(4):  # two critic-only and two critic + actor updates
            batch = buffer.sample(64).to(device)
            eager_batch, compiled_batch = batch.clone(), batch.clone()
            torch.manual_seed(step)
            eager_losses = eager.update(eager_batch)
            torch.manual_seed(step)
            compiled_losses = compiled.update(compiled_batch)
            assert eager_losses.keys() == compiled_losses.keys()
            for name, value in eager_losses.items():
                torch.testing.assert_close(compiled_losses[name], value, rtol=1e-5, atol=1e-6)
            # the priorities a LAP buffer is given
            torch.testing.assert_close(
                compiled_batch["td_error"], eager_batch["td_error"], rtol=1e-5, atol=1e-6
            )
    torch.testing.assert_close(
        flat_parameters(compiled), flat_parameters(eager), rtol=1e-5, atol=1e-6
    )
    torch.manual_seed(0)  # the weights both agents started from
    fresh = TD3Agent(24, normal_env.action_spec, hp, device=device)
    assert not torch.equal(flat_parameters(eager), flat_parameters(fresh))


@pytest.mark.parametrize("backend", COMPILE_BACKENDS)
def test_each_compiled_agent_runs_its_own_graphs(normal_env, buffer, backend):
    # TorchRL wraps every loss method in one function, on whose code torch.compile would keep
    # every agent's graphs; noise_clip is a Python float a graph bakes in, and compile_loss
    # keeps no guard on it: only each loss's own code keeps the agents apart
    torch.manual_seed(0)
    batch = buffer.sample(64)
    # without rewards the critic loss is all target critic, through which the clip acts; a fall's
    # -100 would leave the clip's effect near float rounding
    batch["next", "reward"].zero_()
    clips = {0.5: None, 0.01: None}
    for clip in clips:
        hp = AgentConfig(hidden_sizes=[32, 32], sigma_t=1.0, noise_clip=clip)
        torch.manual_seed(0)
        eager = TD3Agent(24, normal_env.action_spec, hp)
        torch.manual_seed(0)
        compiled = TD3Agent(
            24, normal_env.action_spec, hp, compile_losses=True, compile_backend=backend
        )
        with torch._inductor.config.patch(fallback_random=True):
            losses = []
            for agent in (eager, compiled):
                torch.manual_seed(1)
                losses.append(agent.update(batch.clone())["loss_qvalue"])
        torch.testing.assert_close(losses[1], losses[0], rtol=1e-5, atol=1e-6)
        clips[clip] = losses[0]
    # the clip matters to this loss far beyond the tolerance between eager and compiled
    wide, narrow = clips.values()
    assert not torch.allclose(wide, narrow, rtol=1e-3, atol=0)


@pytest.mark.parametrize("backend", COMPILE_BACKENDS)
def test_scheduled_values_do_not_recompile(normal_env, buffer, backend):
    agent = TD3Agent(24, normal_env.action_spec, HP, compile_losses=True, compile_backend=backend)
    for _ in range(2):  # the critic and the actor loss compile once each
        agent.update(buffer.sample(agent.batch_size))
    graphs = counters["stats"]["unique_graphs"]
    knobs = make_knobs(agent, clip=None)
    with torch._dynamo.config.patch(error_on_recompile=True):
        for value in (0.05, 0.3):
            knobs["lr"](value * 1e-3)
            knobs["tau"](value)
            knobs["sigma_a"](value)
            knobs["sigma_t"](value)
            for _ in range(2):
                agent.update(buffer.sample(agent.batch_size))
    assert counters["stats"]["unique_graphs"] == graphs
    assert float(agent.loss.policy_noise) == pytest.approx(0.3)


@pytest.mark.parametrize("backend", COMPILE_BACKENDS)
def test_what_the_losses_do_not_read_does_not_recompile_them(normal_env, buffer, backend):
    # a prioritised sampler's "index" is the first rows of a round of candidates (a view of a
    # tensor whose size varies) when one round fills the batch, and a new tensor when it
    # takes two; the losses never read it, so neither may recompile them
    agent = TD3Agent(24, normal_env.action_spec, HP, compile_losses=True, compile_backend=backend)

    def batch(index: torch.Tensor):
        sample = buffer.sample(agent.batch_size)
        sample.set("index", index)
        return sample

    def first_rows_of(candidates: int) -> torch.Tensor:
        return torch.arange(candidates)[: agent.batch_size]

    for candidates in range(agent.batch_size + 1, agent.batch_size + 5):
        agent.update(batch(first_rows_of(candidates)))
    with torch._dynamo.config.patch(error_on_recompile=True):
        for candidates in range(agent.batch_size + 5, agent.batch_size + 7):
            agent.update(batch(first_rows_of(candidates)))
            agent.update(batch(first_rows_of(candidates).clone()))


@pytest.mark.parametrize("backend", COMPILE_BACKENDS)
def test_the_compiled_update_follows_what_training_changes_in_place(normal_env, buffer, backend):
    # compile_loss keeps only tensor guards: a knob, a re-initialised actor and a loaded
    # checkpoint must reach the compiled graphs through the tensors they change
    agents = []
    for compile_losses in (False, True):
        torch.manual_seed(0)
        agents.append(
            TD3Agent(
                24,
                normal_env.action_spec,
                HP,
                compile_losses=compile_losses,
                compile_backend=backend,
            )
        )
    torch.manual_seed(1)
    other = TD3Agent(24, normal_env.action_spec, HP)

    def changes(agent: TD3Agent, step: int) -> None:
        if step == 2:
            make_knobs(agent, clip=None)["sigma_t"](0.05)
        elif step == 4:
            torch.manual_seed(2)
            xavier_reinit_(agent.actor)
        elif step == 6:
            agent.load_state_dict(other.state_dict())

    with torch._inductor.config.patch(fallback_random=True):
        for step in range(8):
            batch = buffer.sample(64)
            losses = []
            for agent in agents:
                changes(agent, step)
                torch.manual_seed(step)
                losses.append(agent.update(batch.clone()))
            for name, value in losses[0].items():
                torch.testing.assert_close(losses[1][name], value, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(
        flat_parameters(agents[1]), flat_parameters(agents[0]), rtol=1e-5, atol=1e-6
    )


def test_each_compiled_loss_gets_code_of_its_own():
    first, second = own_code(len), own_code(len)
    assert first.__code__ is not second.__code__
    assert first([1, 2]) == second([1, 2]) == 2


def test_compile_loss_refuses_unknown_guards():
    with pytest.raises(ValueError, match="guards='some': must be one of tensors, all"):
        compile_loss(len, "aot_eager", guards="some")


@pytest.mark.parametrize("backend", COMPILE_BACKENDS)
def test_a_padded_compiled_update_matches_the_eager_one_on_the_batch_itself(
    normal_env, buffer, backend
):
    hp = AgentConfig(hidden_sizes=[32, 32], sigma_t=0.0)  # no target noise: no random draws
    torch.manual_seed(0)
    eager = TD3Agent(24, normal_env.action_spec, hp)
    torch.manual_seed(0)
    compiled = TD3Agent(
        24,
        normal_env.action_spec,
        hp,
        compile_losses=True,
        compile_backend=backend,
        compile_batch_step=32,
    )
    for _ in range(2):  # a critic-only and a critic + actor update
        batch = buffer.sample(70)  # padded to 96 rows for the compiled losses
        eager_losses, compiled_losses = eager.update(batch), compiled.update(batch)
        assert eager_losses.keys() == compiled_losses.keys()
        for name, value in eager_losses.items():
            torch.testing.assert_close(compiled_losses[name], value, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(
        flat_parameters(compiled), flat_parameters(eager), rtol=1e-5, atol=1e-6
    )


def test_a_batch_size_schedule_compiles_a_graph_per_step(normal_env, buffer):
    agent = TD3Agent(
        24, normal_env.action_spec, HP, compile_losses=True, compile_backend="aot_eager"
    )
    graphs = []
    torch._dynamo.reset()  # no graphs of these sizes from earlier tests
    try:
        for size in (HP.batch_size, 101, 115, 128, 129, 150):  # steps of 32: 100, 128, 160
            for _ in range(2):  # the critic and the actor loss
                agent.update(buffer.sample(size))
            graphs.append(counters["stats"]["unique_graphs"])
    finally:
        torch._dynamo.reset()
    new_graphs = [later - earlier for earlier, later in itertools.pairwise(graphs)]
    assert new_graphs == [2, 0, 0, 2, 0]


def test_compile_batch_step_must_be_positive(normal_env):
    with pytest.raises(ConfigError, match="compile_batch_step=0"):
        TrainConfig(compile=True, compile_batch_step=0)
    with pytest.raises(ValueError, match="compile_batch_step=0"):
        TD3Agent(24, normal_env.action_spec, HP, compile_losses=True, compile_batch_step=0)


@pytest.fixture
def no_cpp_compiler():
    """Inductor's C++ compiler search finds nothing, as on a machine without one."""
    inductor_failure.cache_clear()
    with torch._inductor.config.patch({"cpp.cxx": ("/nonexistent/c++",)}):
        yield
    inductor_failure.cache_clear()


def test_without_a_cpp_compiler_inductor_falls_back_to_eager_with_one_line(no_cpp_compiler, capsys):
    assert not compile_or_fall_back("inductor")
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("warning: compile=true:") and "running eager" in line
    assert "/nonexistent/c++" in line  # names what was searched
    assert compile_or_fall_back("aot_eager")  # aot_eager needs no C++ compiler
    assert capsys.readouterr().err == ""


def test_with_a_cpp_compiler_compile_stays_on():
    if inductor_failure() is not None:
        pytest.skip(f"no C++ compiler here: {inductor_failure()}")
    assert compile_or_fall_back("inductor")


def test_an_unknown_compile_backend_is_refused():
    with pytest.raises(ConfigError, match="compile_backend=tvm"):
        TrainConfig(compile=True, compile_backend="tvm")


def dtypes_saved_for_backward(loss: torch.Tensor) -> set[torch.dtype]:
    """The dtypes of what the compiled graphs behind ``loss`` keep for their backward."""
    dtypes, stack, seen = set(), [loss.grad_fn], set()
    while stack:
        node = stack.pop()
        if node is None or node in seen:
            continue
        seen.add(node)
        if type(node).__name__ == "CompiledFunctionBackward":
            dtypes |= {tensor.dtype for tensor in node.saved_tensors}
        stack.extend(next_node for next_node, _ in node.next_functions)
    return dtypes


@pytest.mark.parametrize("method", ["value_loss", "actor_loss"])
def test_inductor_losses_save_no_bool_masks(normal_env, buffer, method):
    # a compiling agent's loss (vmap over the critics), compiled with and without compile_loss;
    # the actor loss's critic pass needs no weight gradients, so by default masks are all it saves
    loss = TD3Agent(24, normal_env.action_spec, HP, compile_losses=True).loss
    batch = buffer.sample(64)
    torch._dynamo.reset()  # compile afresh: the cache belongs to TD3Loss's code, not an agent
    try:
        fixed = compile_loss(getattr(loss, method), "inductor")
        assert dtypes_saved_for_backward(fixed(batch)[0]) == {torch.float32}
        torch._dynamo.reset()
        defaults = torch.compile(getattr(loss, method), backend="inductor")
        assert torch.bool in dtypes_saved_for_backward(defaults(batch)[0])
    finally:
        torch._dynamo.reset()


def same_layout(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Equal strides where they matter: on dimensions longer than 1 (as autograd checks)."""
    return all(x == y for x, y, n in zip(a.stride(), b.stride(), a.shape, strict=True) if n > 1)


def gradients_arrive_in_parameter_layout(loss, compiled_value_loss, batch) -> bool:
    """Whether every critic weight's gradient reaches autograd in the weight's own strides."""
    arrived, handles = [], []
    for weight in loss.qvalue_network_params.values(True, True):
        if weight.dim() == 3:  # (critic, out, in)
            check = lambda grad, w=weight: arrived.append(same_layout(grad, w))  # noqa: E731
            handles.append(weight.register_hook(check))
    try:
        compiled_value_loss(batch)[0].backward()
    finally:
        for handle in handles:
            handle.remove()
    return bool(arrived) and all(arrived)


def test_inductor_weight_gradients_need_no_layout_copy(normal_env, buffer):
    loss = TD3Agent(24, normal_env.action_spec, HP, compile_losses=True).loss
    batch = buffer.sample(64)
    torch._dynamo.reset()
    try:
        fixed = compile_loss(loss.value_loss, "inductor")
        assert gradients_arrive_in_parameter_layout(loss, fixed, batch)
        torch._dynamo.reset()
        defaults = torch.compile(loss.value_loss, backend="inductor")
        assert not gradients_arrive_in_parameter_layout(loss, defaults, batch)
    finally:
        torch._dynamo.reset()
