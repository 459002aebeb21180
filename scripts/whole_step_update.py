"""What one compiled graph per gradient step, backward and Adam inside it, buys the update.

    python scripts/whole_step_update.py [--updates 200] [--repeats 3] [--rounds 1] [--threads 1]

``TD3Agent``'s compiled update (``compile=true``) compiles the two losses; their backwards
run through the autograd engine and Adam runs eagerly after them. Here each step (critic
step; actor step with the soft target update) is instead one ``fullgraph`` inductor graph:
``torch.func.grad_and_value`` of the loss, then ``torch.optim``'s functional Adam on the
optimiser's own state (foreach and capturable: dynamo does not trace the fused kernel, and
the learning rate becomes a tensor so that a schedule would not recompile), then
``torch._foreach_lerp_`` onto the targets. Two such variants, beside ``TD3Agent``'s compiled
update and the eager plain-PyTorch reference:

- through TorchRL's losses (``FirstCriticTD3Loss``, vmapped critics, the TensorDict
  parameters swapped for the gradient's inputs), sampled from the replay buffer as the
  pipeline does;
- the same maths on plain tensors (``PlainTD3``'s networks through ``functional_call``),
  rows indexed from a flat store as the plain reference does.

Each variant runs in its own process (``walker_rl.bench.variants``). Before timing, each
whole-step variant makes two steps on one batch with zero target-policy noise (inductor
draws that noise from its own generator) and checks that its parameters match the eager
update's from the same start to float tolerance; it exits otherwise. Not used by the
pipeline: see docs/benchmarks.md for what it measured.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import torch
from tensordict import TensorDictBase
from torch import nn
from torch.func import functional_call, grad_and_value
from torch.optim.adam import adam
from torchrl.data import TensorDictReplayBuffer

from walker_rl.agent import TD3Agent
from walker_rl.bench.measure import BenchSettings, bench_agent, calls_per_second, plain_update
from walker_rl.bench.plain_td3 import PlainTD3
from walker_rl.bench.variants import no_recompiles, update_rate, variant_main
from walker_rl.knobs import set_target_noise

VARIANTS = {  # ratios are against the first
    "plain PyTorch, eager (reference)": "plain",
    "TD3Agent's compiled update (losses compiled)": "compiled",
    "one graph per step, through TorchRL's losses": "whole-step",
    "one graph per step, plain tensors": "plain-whole-step",
}
HEADER = "update, batch 100, {threads} thread"
TOLERANCE = 1e-4  # largest parameter difference from the eager update after two steps


def graph_ready(optimizer: torch.optim.Adam) -> None:
    """Adam's state made now rather than at its first step, and each lr made a 0-dim tensor."""
    for group in optimizer.param_groups:
        group["lr"] = torch.tensor(float(group["lr"]))
        group.update(foreach=True, fused=None, capturable=True)
        for p in group["params"]:
            optimizer.state[p] = {
                "step": torch.tensor(0.0),
                "exp_avg": torch.zeros_like(p),
                "exp_avg_sq": torch.zeros_like(p),
            }


def adam_step(optimizer: torch.optim.Adam, grads: list[torch.Tensor]) -> None:
    """``optimizer``'s update with ``grads`` for its one group's parameters, traceable."""
    (group,) = optimizer.param_groups
    params = group["params"]
    states = [optimizer.state[p] for p in params]
    with torch.no_grad():
        adam(
            params,
            grads,
            [state["exp_avg"] for state in states],
            [state["exp_avg_sq"] for state in states],
            [],
            [state["step"] for state in states],
            foreach=True,
            capturable=True,
            differentiable=False,
            fused=None,
            grad_scale=None,
            found_inf=None,
            has_complex=False,
            decoupled_weight_decay=False,
            amsgrad=False,
            beta1=group["betas"][0],
            beta2=group["betas"][1],
            lr=group["lr"],
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=False,
        )


@contextmanager
def shadowed(module: nn.Module, name: str, value: object) -> Iterator[None]:
    """``module.name`` reads ``value`` inside (an instance attribute hides a submodule)."""
    module.__dict__[name] = value
    try:
        yield
    finally:
        del module.__dict__[name]


def compiled_step(step: Callable) -> Callable:
    return torch.compile(step, backend="inductor", fullgraph=True)


class WholeStepAgentUpdate:
    """``TD3Agent.update`` with each step one graph, through the agent's own TorchRL parts."""

    def __init__(self, agent: TD3Agent) -> None:
        self.agent = agent
        for optimizer in agent.optimizers:
            graph_ready(optimizer)
        self.critic_step = compiled_step(self._critic_step)
        self.actor_step = compiled_step(self._actor_step)

    def _critic_loss(self, params: TensorDictBase, batch: TensorDictBase):
        with shadowed(self.agent.loss, "qvalue_network_params", params):
            value, info = self.agent.loss.value_loss(batch)
        return value, info["pred_value"]

    def _actor_loss(self, params: TensorDictBase, batch: TensorDictBase):
        with shadowed(self.agent.loss, "actor_network_params", params):
            value, _ = self.agent.loss.actor_loss(batch)
        return value

    def _critic_step(self, batch: TensorDictBase):
        params = self.agent.loss.qvalue_network_params.data
        grads, (value, predicted) = grad_and_value(self._critic_loss, has_aux=True)(params, batch)
        adam_step(self.agent.critic_optimizer, list(grads.values(True, True)))
        return value.detach(), predicted.mean()

    def _actor_step(self, batch: TensorDictBase):
        params = self.agent.loss.actor_network_params.data
        grads, value = grad_and_value(self._actor_loss)(params, batch)
        adam_step(self.agent.actor_optimizer, list(grads.values(True, True)))
        self.agent.target_updater.step()
        return value.detach()

    def __call__(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        loss_qvalue, q_mean = self.critic_step(batch)
        self.agent.num_updates += 1
        metrics = {"loss_qvalue": loss_qvalue, "q_mean": q_mean}
        if self.agent.num_updates % self.agent.hp.policy_delay == 0:
            metrics["loss_actor"] = self.actor_step(batch)
        return metrics


class WholeStepPlainUpdate:
    """``PlainTD3.update`` with each step one graph: the same maths on plain tensors."""

    def __init__(self, td3: PlainTD3) -> None:
        self.td3 = td3
        for optimizer in (td3.actor_optimizer, td3.critic_optimizer):
            graph_ready(optimizer)
        self.critic_step = compiled_step(self._critic_step)
        self.actor_step = compiled_step(self._actor_step)

    def _critic_loss(self, params: list[dict], current: torch.Tensor, target: torch.Tensor):
        critics = self.td3.critics
        return sum(
            ((functional_call(critic, p, (current,)) - target) ** 2).mean()
            for critic, p in zip(critics, params, strict=True)
        )

    def _actor_loss(self, params: dict, observation: torch.Tensor):
        action = functional_call(self.td3.actor, params, (observation,))
        return -self.td3.critics[0](torch.cat([observation, action], dim=-1)).mean()

    def _critic_step(self, observation, action, reward, next_observation, terminated):
        td3 = self.td3
        with torch.no_grad():
            noise = (torch.randn_like(action) * td3.policy_noise).clamp(
                -td3.noise_clip, td3.noise_clip
            )
            next_action = (td3.actor_target(next_observation) + noise).clamp(-1.0, 1.0)
            next_input = torch.cat([next_observation, next_action], dim=-1)
            next_q = torch.min(*(critic(next_input) for critic in td3.critics_target))
            target = reward + td3.gamma * (1.0 - terminated) * next_q
        params = [{k: v.detach() for k, v in c.named_parameters()} for c in td3.critics]
        current = torch.cat([observation, action], dim=-1)
        grads, value = grad_and_value(self._critic_loss)(params, current, target)
        adam_step(td3.critic_optimizer, [g for critic in grads for g in critic.values()])
        return value.detach()

    def _actor_step(self, observation):
        td3 = self.td3
        params = {k: v.detach() for k, v in td3.actor.named_parameters()}
        grads, value = grad_and_value(self._actor_loss)(params, observation)
        adam_step(td3.actor_optimizer, list(grads.values()))
        with torch.no_grad():
            pairs = (td3.actor, td3.actor_target), (td3.critics, td3.critics_target)
            for online, target in pairs:
                torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), td3.tau)
        return value.detach()

    def __call__(self, observation, action, reward, next_observation, terminated) -> torch.Tensor:
        loss = self.critic_step(observation, action, reward, next_observation, terminated)
        self.td3.num_updates += 1
        if self.td3.num_updates % self.td3.policy_delay == 0:
            self.actor_step(observation)
        return loss


def check_close(what: str, got: dict[str, torch.Tensor], want: dict[str, torch.Tensor]) -> None:
    worst = max((got[name] - want[name]).abs().max().item() for name in want)
    if worst > TOLERANCE:
        raise SystemExit(f"{what}: parameters differ from the eager update's by {worst:.2e}")


def check_agent_update(agent: TD3Agent, buffer: TensorDictReplayBuffer) -> None:
    """Two whole steps vs two eager ``TD3Agent`` updates from the same start, no target noise."""
    reference = bench_agent(BenchSettings())
    reference.loss.load_state_dict(agent.loss.state_dict())
    batch = buffer.sample(agent.batch_size)
    for each in (agent, reference):
        set_target_noise(each.loss, 0.0)
    for _ in range(2):
        agent.update(batch)
        reference.update(batch)
    check_close("whole-step", agent.loss.state_dict(), reference.loss.state_dict())
    set_target_noise(agent.loss, agent.hp.sigma_t)


def check_plain_update(whole: WholeStepPlainUpdate, rows: list[torch.Tensor]) -> None:
    """Two whole steps vs two ``PlainTD3.update`` calls from the same start, no target noise."""
    reference = copy.deepcopy(whole.td3)
    lr = float(whole.td3.actor_optimizer.param_groups[0]["lr"])
    reference.actor_optimizer = torch.optim.Adam(reference.actor.parameters(), lr, fused=True)
    reference.critic_optimizer = torch.optim.Adam(reference.critics.parameters(), lr, fused=True)
    noise, whole.td3.policy_noise = whole.td3.policy_noise, 0.0
    reference.policy_noise = 0.0
    for _ in range(2):
        whole(*rows)
        reference.update(*rows)
    got = {**whole.td3.actor.state_dict(), **whole.td3.critics.state_dict()}
    want = {**reference.actor.state_dict(), **reference.critics.state_dict()}
    check_close("plain-whole-step", got, want)
    whole.td3.policy_noise = noise


def use_whole_steps(agent: TD3Agent, buffer: TensorDictReplayBuffer) -> None:
    agent.update = WholeStepAgentUpdate(agent)
    check_agent_update(agent, buffer)


def plain_whole_steps(td3: PlainTD3) -> Callable[..., torch.Tensor]:
    whole = WholeStepPlainUpdate(td3)
    generator = torch.Generator().manual_seed(1)
    rows = [torch.randn(100, n, generator=generator) for n in (24, 4, 1, 24)]
    check_plain_update(whole, [*rows, torch.zeros(100, 1)])
    return whole


def time_variant(variant: str, updates: int, repeats: int) -> float:
    settings = BenchSettings()
    if variant == "compiled":
        return update_rate(updates, repeats)
    if variant == "whole-step":
        return update_rate(updates, repeats, prepare=use_whole_steps)
    step = plain_whole_steps if variant == "plain-whole-step" else None
    update = plain_update(settings, settings.batch_size, step)
    for _ in range(20):
        update()
    with no_recompiles(variant):
        return calls_per_second(update, updates, repeats, warmup=0)


if __name__ == "__main__":
    variant_main(__file__, __doc__, VARIANTS, time_variant, HEADER)
