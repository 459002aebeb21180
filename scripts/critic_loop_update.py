"""Whether the compiled update loses its time to the vmap over the two critics.

    python scripts/critic_loop_update.py [--rounds 20] [--updates 100] [--threads 1] [--layer-norm]
    python scripts/critic_loop_update.py --quick   # smoke test: every variant runs, in seconds

Through TorchRL's ``TD3Loss`` the compiled critics are vmapped: each critic layer becomes one
batched product (``bmm``) over both critics' stacked weights, its inputs expanded to both
critics and its bias added apart (``scripts/whole_step_ops.py``), where a plain TD3 step runs
each layer as its own ``addmm``. Here the same compiled update (``TD3Agent``'s, losses
compiled by ``compile_loss`` with inductor) runs two ways: critics vmapped, as the pipeline
runs them, and critics one by one, each critic on its own slice of the inputs with its own
slice of the stacked parameters (plain ``addmm`` layers), beside the eager plain-PyTorch
reference. Before timing, the one-by-one losses are checked against the vmapped ones on the
same batch (relative error at most ``CHECK_TOLERANCE``).

All variants run in one process, interleaved: each round times every variant once
(``--updates`` updates each), in a new random order (``round_orders``), and the ratios are
taken round by round against the reference, so that the machine's drift between rounds
cancels (on a shared virtual machine it moves rates by a factor of two within minutes).
torch.compile keeps its graphs on the code it compiles, which every ``TD3Loss`` shares, so
each compiled variant's losses are compiled through a function of their own
(``own_code``); a recompile while timing raises.

``--layer-norm`` gives the pipeline's critics LayerNorm, as ``python train.py`` has them.
``--quick`` times a few updates in one round with aot_eager in place of inductor: a smoke
test, not a measurement.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase

from walker_rl.agent import TD3Agent
from walker_rl.bench import SMOKE_TEST
from walker_rl.bench.measure import (
    BenchSettings,
    calls_per_second,
    filled_buffer,
    pipeline_update,
    plain_update,
    round_orders,
)
from walker_rl.bench.variants import no_recompiles
from walker_rl.compiling import compile_loss
from walker_rl.config import AgentConfig

CHECK_TOLERANCE = 1e-4
REFERENCE = "plain PyTorch, eager (reference)"
VMAPPED = "compiled update, critics vmapped (the pipeline's)"
ONE_BY_ONE = "compiled update, critics one by one"


@dataclasses.dataclass(frozen=True)
class Settings(BenchSettings):
    critic_layer_norm: bool = False

    def agent_config(self, kind: str = "td3") -> AgentConfig:
        return dataclasses.replace(
            super().agent_config(kind), critic_layer_norm=self.critic_layer_norm
        )


def critics_one_by_one(agent: TD3Agent) -> None:
    """Makes ``agent``'s ``TD3Loss`` run each critic on its own, in place of its vmap."""
    loss = agent.loss
    key = loss.tensor_keys.state_action_value

    def each_critic(inputs: TensorDictBase, params: TensorDictBase) -> TensorDictBase:
        values = []
        for critic in range(loss.num_qvalue_nets):
            with params[critic].to_module(loss.qvalue_network, preserve_module_state=False):
                values.append(loss.qvalue_network(inputs[critic]).get(key))
        return TensorDict({key: torch.stack(values)}, batch_size=inputs.batch_size)

    loss._vmap_qvalue_network00 = each_critic


def own_code(name: str, method: Callable) -> Callable:
    """``method`` behind a function with a code object of its own, for torch.compile."""
    namespace: dict = {}
    exec(f"def {name}(batch):\n    return method(batch)", {"method": method}, namespace)
    return namespace[name]


def compiled_update(
    settings: Settings, name: str, backend: str, one_by_one: bool
) -> tuple[Callable[[], object], TD3Agent]:
    """The benchmark's pipeline update with its losses compiled through functions of their
    own; the agent too, for the check."""
    agents = []

    def prepare(agent: TD3Agent, buffer) -> None:
        if one_by_one:
            critics_one_by_one(agent)
        agent._value_loss = compile_loss(own_code(f"{name}_value", agent.loss.value_loss), backend)
        agent._actor_loss = compile_loss(own_code(f"{name}_actor", agent.loss.actor_loss), backend)
        agents.append(agent)

    update = pipeline_update(
        settings, settings.batch_size, compile_backend=backend, prepare=prepare
    )
    return update, agents[0]


def check_same_losses(vmapped: TD3Agent, one_by_one: TD3Agent, batch: TensorDictBase) -> float:
    """The worst relative error between the two agents' losses on ``batch``, with the same
    parameters and target-policy noise; raises above ``CHECK_TOLERANCE``."""
    one_by_one.loss.load_state_dict(vmapped.loss.state_dict())
    errors = []
    for method in ("_value_loss", "_actor_loss"):
        torch.manual_seed(0)
        want = getattr(vmapped, method)(batch.clone())[0].detach()
        torch.manual_seed(0)
        got = getattr(one_by_one, method)(batch.clone())[0].detach()
        errors.append(((got - want).abs() / want.abs().clamp_min(1e-12)).item())
    if max(errors) > CHECK_TOLERANCE:
        raise SystemExit(f"critics one by one differ from vmapped: relative errors {errors}")
    return max(errors)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rounds", type=int, default=20, help="timed rounds, each variant once")
    parser.add_argument("--updates", type=int, default=100, help="updates per variant per round")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--layer-norm", action="store_true", help="LayerNorm in the critics")
    parser.add_argument("--quick", action="store_true", help="a smoke test, not a measurement")
    args = parser.parse_args(argv)
    if args.quick:
        args.rounds, args.updates = 1, 3
        print(SMOKE_TEST, flush=True)
    backend = "aot_eager" if args.quick else "inductor"
    torch.set_num_threads(args.threads)
    settings = Settings(critic_layer_norm=args.layer_norm)

    vmapped, vmapped_agent = compiled_update(settings, "vmapped", backend, one_by_one=False)
    one_by_one, one_by_one_agent = compiled_update(settings, "one_by_one", backend, one_by_one=True)
    updates = {
        REFERENCE: plain_update(settings, settings.batch_size),
        VMAPPED: vmapped,
        ONE_BY_ONE: one_by_one,
    }
    for update in updates.values():  # both losses compile here
        for _ in range(20):
            update()
    batch = filled_buffer("uniform", settings.device).sample(settings.batch_size)
    error = check_same_losses(vmapped_agent, one_by_one_agent, batch)

    rates: dict[str, list[float]] = {name: [] for name in updates}
    with no_recompiles("a compiled variant"):
        for order in round_orders(list(updates), args.rounds, keep_first=False):
            for name in order:
                rates[name].append(calls_per_second(updates[name], args.updates, 1, warmup=0))

    print(f"losses checked: one by one against vmapped, worst relative error {error:.1e}")
    critics = "LayerNorm critics" if args.layer_norm else "critics without LayerNorm"
    print(
        f"| update, batch 100, {critics}, {args.threads} thread(s) | updates/s (median of "
        f"{args.rounds} rounds) | vs reference, round by round: median [min, max] |"
    )
    print("|---|---|---|")
    for name, values in rates.items():
        ratios = [a / b for a, b in zip(values, rates[REFERENCE], strict=True)]
        print(
            f"| {name} | {statistics.median(values):.0f} | {statistics.median(ratios):.3f} "
            f"[{min(ratios):.3f}, {max(ratios):.3f}] |"
        )
    if args.quick:
        print(SMOKE_TEST)


if __name__ == "__main__":
    main()
