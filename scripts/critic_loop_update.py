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
``compile_loss`` gives each compiled loss its own compile cache (``own_code``), so the
variants' graphs stay apart; a recompile while timing raises.

``--layer-norm`` gives the pipeline's critics LayerNorm, as ``python train.py`` has them.
``--quick`` times a few updates in one round with aot_eager in place of inductor: a smoke
test, not a measurement.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase

from walker_rl.agent import TD3Agent
from walker_rl.bench.measure import BenchSettings, filled_buffer, pipeline_update, plain_update
from walker_rl.bench.variants import (
    interleaved_parser,
    interleaved_settings,
    print_interleaved_rates,
    warm_up,
)
from walker_rl.compiling import compile_loss

CHECK_TOLERANCE = 1e-4
REFERENCE = "plain PyTorch, eager (reference)"
VMAPPED = "compiled update, critics vmapped (the pipeline's)"
ONE_BY_ONE = "compiled update, critics one by one"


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


def compiled_update(
    settings: BenchSettings, backend: str, one_by_one: bool
) -> tuple[Callable[[], object], TD3Agent]:
    """The benchmark's pipeline update with its losses compiled anew; the agent too, for the
    check."""
    agents = []

    def prepare(agent: TD3Agent, buffer) -> None:
        if one_by_one:
            critics_one_by_one(agent)
        agent._value_loss = compile_loss(agent.loss.value_loss, backend)
        agent._actor_loss = compile_loss(agent.loss.actor_loss, backend)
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
    args = interleaved_parser(__doc__).parse_args(argv)
    backend, settings = interleaved_settings(args)
    vmapped, vmapped_agent = compiled_update(settings, backend, one_by_one=False)
    one_by_one, one_by_one_agent = compiled_update(settings, backend, one_by_one=True)
    updates = {
        REFERENCE: plain_update(settings, settings.batch_size),
        VMAPPED: vmapped,
        ONE_BY_ONE: one_by_one,
    }
    warm_up(updates)
    batch = filled_buffer("uniform", settings.device).sample(settings.batch_size)
    error = check_same_losses(vmapped_agent, one_by_one_agent, batch)
    print(f"losses checked: one by one against vmapped, worst relative error {error:.1e}")
    print_interleaved_rates(updates, REFERENCE, args)


if __name__ == "__main__":
    main()
