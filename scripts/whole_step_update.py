"""What one compiled graph per gradient step, backward and Adam inside it, buys the update.

    python scripts/whole_step_update.py [--updates 200] [--repeats 3] [--rounds 1] [--threads 1]
    python scripts/whole_step_update.py --quick   # smoke test: every variant and check runs

``TD3Agent``'s compiled update (``compile=true``) compiles the two losses; their backwards
run through the autograd engine and Adam runs eagerly after them. Here each step (critic
step; actor step with the soft target update) is instead one ``fullgraph`` inductor graph:
``torch.func.grad_and_value`` of the loss, then ``torch.optim``'s functional Adam on the
optimiser's own state (foreach and capturable: dynamo refuses to trace the fused kernel,
and a float learning rate would be baked into the graph, so it becomes a 0-dim tensor),
then ``torch._foreach_lerp_`` onto the targets. Two such variants, beside ``TD3Agent``'s
compiled update and the eager plain-PyTorch reference:

- through TorchRL's losses (``FirstCriticTD3Loss``, vmapped critics, the TensorDict
  parameters swapped for the gradient's inputs), on batches from the replay buffer as the
  pipeline samples them; there is no joint forward + backward graph here, so
  ``walker_rl.compiling``'s backward pass does not apply;
- the same maths on plain tensors (``PlainTD3``'s networks through ``functional_call``), on
  rows indexed from a flat store as the plain reference gets them.

Each variant runs in its own process (``walker_rl.bench.variants``). Before timing, each
whole-step variant is checked on a separate copy: four steps (two with the actor) on
batches with terminal rows, with the target-policy noise drawn from the same generator as
the eager update's, must give the eager update's losses and its changes of parameters,
target parameters and Adam moments, to a relative ``CHECK_TOLERANCE``. A child prints the
worst errors, e.g. ``python scripts/whole_step_update.py --variant whole-step --updates 10
--repeats 1``. Not used by the pipeline: see docs/benchmarks.md for what it measured.

``--quick`` runs every variant and check for a few updates, with the whole steps compiled by
``QUICK_BACKEND`` (dynamo's tracing, run eagerly) and ``TD3Agent``'s losses by aot_eager in
place of inductor, whose first compile takes minutes on two cores: a smoke test, not a
measurement.
"""

from __future__ import annotations

import argparse
import copy
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial

import torch
from tensordict import TensorDictBase
from torch import Tensor, nn
from torch.func import functional_call, grad_and_value
from torch.optim.adam import adam
from torch.utils._pytree import tree_flatten, tree_unflatten
from torchrl.data import TensorDictReplayBuffer

from walker_rl.agent import TD3Agent
from walker_rl.bench.measure import BenchSettings, bench_agent, plain_rows, plain_td3
from walker_rl.bench.plain_td3 import PlainTD3
from walker_rl.bench.variants import plain_update_rate, update_rate, variant_main

VARIANTS = {  # ratios are against the first
    "plain PyTorch, eager (reference)": "plain",
    "TD3Agent's compiled update (losses compiled)": "compiled",
    "one graph per step, through TorchRL's losses": "whole-step",
    "one graph per step, plain tensors": "plain-whole-step",
}
HEADER = "update, batch 100, {threads} thread"
BACKEND = "inductor"  # of the whole-step graphs
QUICK_BACKEND = "eager"  # --quick: dynamo traces the whole step (fullgraph), then runs it eagerly


def graph_ready(optimizer: torch.optim.Adam) -> None:
    """Adam's state made now rather than at its first step, and each lr made a 0-dim tensor.

    Replaces any state the optimiser had; afterwards only ``adam_step`` may step it (its
    ``step()`` would run capturable Adam eagerly, which the CPU refuses).
    """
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
    for p, g in zip(params, grads, strict=True):  # the order is the optimiser's
        if p.shape != g.shape:
            raise ValueError(f"gradient of shape {tuple(g.shape)} for a parameter {tuple(p.shape)}")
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


def compiled_step(step: Callable[..., object], backend: str) -> Callable[..., object]:
    """``step`` as one graph (``fullgraph``: a graph break is an error, not a split)."""
    return torch.compile(step, backend=backend, fullgraph=True)


class WholeStepAgentUpdate:
    """``TD3Agent.update`` with each step one graph, through the agent's own TorchRL parts."""

    def __init__(self, agent: TD3Agent, backend: str = BACKEND) -> None:
        self.agent = agent
        for optimizer in agent.optimizers:
            graph_ready(optimizer)
        # grad_and_value rebuilds the parameter TensorDicts through pytree, and the first
        # rebuild of a class adds it to a registry of tensordict's that dynamo guards on
        # (``tensordict._pytree._CONSTRUCTORS``): one eager round trip of each first, or the
        # second critic step recompiles and every later one checks the stale graph's guards
        for params in (agent.loss.qvalue_network_params, agent.loss.actor_network_params):
            tree_unflatten(*tree_flatten(params.data))
        self.critic_step = compiled_step(self._critic_step, backend)
        self.actor_step = compiled_step(self._actor_step, backend)

    def _critic_loss(self, params: TensorDictBase, batch: TensorDictBase) -> tuple[Tensor, Tensor]:
        with shadowed(self.agent.loss, "qvalue_network_params", params):
            value, info = self.agent.loss.value_loss(batch)
        return value, info["pred_value"]

    def _actor_loss(self, params: TensorDictBase, batch: TensorDictBase) -> Tensor:
        with shadowed(self.agent.loss, "actor_network_params", params):
            value, _ = self.agent.loss.actor_loss(batch)
        return value

    def _critic_step(self, batch: TensorDictBase) -> tuple[Tensor, Tensor]:
        params = self.agent.loss.qvalue_network_params.data
        grads, (value, predicted) = grad_and_value(self._critic_loss, has_aux=True)(params, batch)
        adam_step(self.agent.critic_optimizer, list(grads.values(True, True)))
        return value.detach(), predicted.mean()

    def _actor_step(self, batch: TensorDictBase) -> Tensor:
        params = self.agent.loss.actor_network_params.data
        grads, value = grad_and_value(self._actor_loss)(params, batch)
        adam_step(self.agent.actor_optimizer, list(grads.values(True, True)))
        self.agent.target_updater.step()
        return value.detach()

    def __call__(self, batch: TensorDictBase) -> dict[str, Tensor]:
        """One step, as ``TD3Agent.update``: the critics every call, the rest every 2nd."""
        loss_qvalue, q_mean = self.critic_step(batch)
        self.agent.num_updates += 1
        metrics = {"loss_qvalue": loss_qvalue, "q_mean": q_mean}
        if self.agent.num_updates % self.agent.config.policy_delay == 0:
            metrics["loss_actor"] = self.actor_step(batch)
        return metrics


class WholeStepPlainUpdate:
    """``PlainTD3.update`` with each step one graph: the same maths on plain tensors."""

    def __init__(self, td3: PlainTD3, backend: str = BACKEND) -> None:
        self.td3 = td3
        for optimizer in (td3.actor_optimizer, td3.critic_optimizer):
            graph_ready(optimizer)
        self.critic_step = compiled_step(self._critic_step, backend)
        self.actor_step = compiled_step(self._actor_step, backend)

    def _critic_loss(
        self, params: list[dict[str, Tensor]], current: Tensor, target: Tensor
    ) -> Tensor:
        critics = self.td3.critics
        return sum(
            ((functional_call(critic, p, (current,)) - target) ** 2).mean()
            for critic, p in zip(critics, params, strict=True)
        )

    def _actor_loss(self, params: dict[str, Tensor], observation: Tensor) -> Tensor:
        action = functional_call(self.td3.actor, params, (observation,))
        return -self.td3.critics[0](torch.cat([observation, action], dim=-1)).mean()

    def _critic_step(self, *rows: Tensor) -> Tensor:
        observation, action, reward, next_observation, terminated = rows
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

    def _actor_step(self, observation: Tensor) -> Tensor:
        td3 = self.td3
        params = {k: v.detach() for k, v in td3.actor.named_parameters()}
        grads, value = grad_and_value(self._actor_loss)(params, observation)
        adam_step(td3.actor_optimizer, list(grads.values()))
        with torch.no_grad():
            pairs = (td3.actor, td3.actor_target), (td3.critics, td3.critics_target)
            for online, target in pairs:
                torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), td3.tau)
        return value.detach()

    def __call__(self, *rows: Tensor) -> Tensor:
        """One step on ``PlainTD3.update``'s arguments; returns the critic loss."""
        loss = self.critic_step(*rows)
        self.td3.num_updates += 1
        if self.td3.num_updates % self.td3.policy_delay == 0:
            self.actor_step(rows[0])
        return loss


CHECK_STEPS = 4  # two critic-only steps and two critic + actor steps
# worst relative error allowed in what the steps changed: rounding gives up to about 1e-3
# (Adam's first steps magnify it where a gradient is near 0), a wrong step about 1
CHECK_TOLERANCE = 1e-2


def terminating(rows: int, generator: torch.Generator) -> torch.Tensor:
    """A terminated flag per row, about one in five set, shaped ``[rows, 1]``."""
    return torch.rand(rows, 1, generator=generator) < 0.2


def state_of(parameters: dict[str, torch.Tensor], *optimizers: torch.optim.Adam) -> dict:
    """``parameters`` and each optimiser's first moments, cloned, by name."""
    state = {name: value.detach().clone() for name, value in parameters.items()}
    for number, optimizer in enumerate(optimizers):
        for index, p in enumerate(optimizer.param_groups[0]["params"]):
            moment = optimizer.state[p]["exp_avg"] if p in optimizer.state else torch.zeros_like(p)
            state[f"adam{number}.exp_avg.{index}"] = moment.clone()
    return state


def change_error(start: dict, got: dict, want: dict) -> float:
    """Worst, over tensors, of ``|got - want| / |want - start|``: how far the changes differ.

    Relative to the change rather than to the value, so that it also catches a wrong target
    update (targets move by tau times the online change) and a wrong gradient scale (Adam's
    first steps move parameters by about lr times the gradient's sign, but its first moment
    by the gradient itself).
    """
    worst = 0.0
    for name, value in want.items():
        change, miss = (value - start[name]).norm(), (got[name] - value).norm()
        if change > 0:
            worst = max(worst, (miss / change).item())
        elif miss > 0:  # unchanged on the eager side (a constant buffer), changed here
            return float("inf")
    return worst


def compare_steps(what: str, steps: list[tuple[Callable, Callable]], states: Callable) -> None:
    """Runs each ``(whole, eager)`` pair of steps with the same random draws, then compares.

    ``states()`` returns the whole-step side's state and the eager side's (``state_of``).
    Prints the worst relative errors; exits if the losses or the changes differ by more
    than ``CHECK_TOLERANCE``.
    """
    start, _ = states()
    loss_error = 0.0
    # inductor draws its own random numbers unless told to use eager's generator
    with torch._inductor.config.patch(fallback_random=True):
        for step, (whole, eager) in enumerate(steps):
            torch.manual_seed(step)
            got = whole()
            torch.manual_seed(step)
            want = eager()
            loss_error = max(loss_error, ((got - want).abs() / want.abs()).item())
    got, want = states()
    worst = change_error(start, got, want)
    print(
        f"{what}: {len(steps)} steps, worst relative error: losses {loss_error:.1e}, "
        f"changes of parameters, targets and Adam moments {worst:.1e}"
    )
    if max(loss_error, worst) > CHECK_TOLERANCE:
        raise SystemExit(f"{what}: differs from the eager update beyond {CHECK_TOLERANCE}")


def critic_loss(update: Callable[[TensorDictBase], dict], batch: TensorDictBase) -> torch.Tensor:
    return update(batch)["loss_qvalue"]


def check_agent_update(buffer: TensorDictReplayBuffer, backend: str = BACKEND) -> None:
    """``WholeStepAgentUpdate`` against eager ``TD3Agent`` updates, from the same start.

    On a new pair of agents: the compiled graphs of the one that is timed are its own.
    """
    settings = BenchSettings()
    torch.manual_seed(0)
    eager = bench_agent(settings)
    checked = bench_agent(settings, compile_backend="inductor")
    checked.loss.load_state_dict(eager.loss.state_dict())
    whole = WholeStepAgentUpdate(checked, backend)
    generator = torch.Generator().manual_seed(1)
    batches = []
    for _ in range(CHECK_STEPS):
        batch = buffer.sample(settings.batch_size).clone()
        ends = terminating(settings.batch_size, generator)
        batch.set(("next", "terminated"), ends)
        batch.set(("next", "done"), ends)
        batches.append(batch)

    def states() -> tuple[dict, dict]:
        return tuple(
            state_of(agent.loss.state_dict(), *agent.optimizers) for agent in (checked, eager)
        )

    steps = [
        (partial(critic_loss, whole, b), partial(critic_loss, eager.update, b)) for b in batches
    ]
    compare_steps("whole-step", steps, states)


def check_plain_update(backend: str = BACKEND) -> None:
    """``WholeStepPlainUpdate`` against ``PlainTD3.update``, from the same start."""
    torch.manual_seed(0)
    eager = plain_td3(BenchSettings())
    whole = WholeStepPlainUpdate(copy.deepcopy(eager), backend)
    generator = torch.Generator().manual_seed(1)
    batches = []
    for _ in range(CHECK_STEPS):
        rows = plain_rows(100, generator)
        rows[-1] = terminating(100, generator).float()
        batches.append(rows)

    def parameters(td3: PlainTD3) -> dict[str, torch.Tensor]:
        networks = ("actor", "critics", "actor_target", "critics_target")
        return {f"{n}.{k}": v for n in networks for k, v in getattr(td3, n).state_dict().items()}

    def states() -> tuple[dict, dict]:
        return tuple(
            state_of(parameters(td3), td3.actor_optimizer, td3.critic_optimizer)
            for td3 in (whole.td3, eager)
        )

    steps = [(partial(whole, *rows), partial(eager.update, *rows)) for rows in batches]
    compare_steps("plain-whole-step", steps, states)


def use_whole_steps(
    backend: str,
) -> Callable[[TD3Agent, TensorDictReplayBuffer], None]:
    """A ``prepare`` for ``update_rate``: checks the whole steps, then gives them to the agent."""

    def prepare(agent: TD3Agent, buffer: TensorDictReplayBuffer) -> None:
        check_agent_update(buffer, backend)
        agent.update = WholeStepAgentUpdate(agent, backend)

    return prepare


def time_variant(variant: str, args: argparse.Namespace) -> float:
    """Median updates/s of one variant of ``VARIANTS`` (the whole steps checked first)."""
    updates, repeats = args.updates, args.repeats
    backend = QUICK_BACKEND if args.quick else BACKEND
    agent_backend = "aot_eager" if args.quick else "inductor"
    if variant == "compiled":
        return update_rate(updates, repeats, backend=agent_backend)
    if variant == "whole-step":
        # a compiled agent, for its loss's settings (vmapped critics); its update is replaced,
        # so its compiled losses never run
        prepare = use_whole_steps(backend)
        return update_rate(updates, repeats, backend=agent_backend, prepare=prepare)
    if variant == "plain-whole-step":
        check_plain_update(backend)
        return plain_update_rate(updates, repeats, partial(WholeStepPlainUpdate, backend=backend))
    return plain_update_rate(updates, repeats)


if __name__ == "__main__":
    variant_main(__file__, __doc__, VARIANTS, time_variant, HEADER)
