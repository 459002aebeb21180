"""What dynamo's guards cost the compiled update, and what ``compile_loss`` saves of it.

    python scripts/compile_guards.py [--rounds 20] [--updates 100] [--threads 1] [--layer-norm]
    python scripts/compile_guards.py --quick   # smoke test: every variant runs, in seconds

Before each call of a compiled function dynamo checks its guards: that what the graph was
traced through is still what it was. Traced through TorchRL's ``TD3Loss`` and tensordict, a
TD3 loss graph carries about a thousand of them, nearly all on Python objects (modules,
tensordicts, functions, their ids and attributes). And TorchRL wraps every loss method in
one function, the code object on which torch.compile keeps its graphs, so the critic and
the actor loss share one cache and each call may check the other's guards first. The same
update (``TD3Agent``'s, losses compiled with inductor) runs three ways, beside eager plain
PyTorch as the reference:

- TorchRL's shared code, every guard (``compile_loss`` before it gave each loss its own code);
- each loss on its own code (``own_code``), every guard (``guards="all"``);
- each loss on its own code, only the tensor and global-state guards (``guards="tensors"``,
  the pipeline's).

All run in one process, interleaved round by round (``interleaved_rates``); ratios are taken
against the reference round by round. ``--layer-norm`` gives the critics LayerNorm, as
``python train.py`` has them. ``--quick`` times a few updates in one round with aot_eager in
place of inductor: a smoke test, not a measurement.
"""

from __future__ import annotations

from collections.abc import Callable

from walker_rl import compiling
from walker_rl.agent import TD3Agent
from walker_rl.bench.measure import BenchSettings, pipeline_update, plain_update
from walker_rl.bench.variants import (
    interleaved_parser,
    interleaved_settings,
    print_interleaved_rates,
    warm_up,
)

REFERENCE = "plain PyTorch, eager (reference)"
SHARED = "compiled, TorchRL's shared loss code, every guard"
OWN_CODE = "compiled, each loss on its own code, every guard"
PIPELINE = "compiled, own code, tensor and global-state guards (the pipeline's)"


def compiled_update(
    settings: BenchSettings, backend: str, guards: str, shared_code: bool = False
) -> Callable[[], object]:
    """The benchmark's pipeline update, its losses compiled anew with ``guards``; with
    ``shared_code``, on TorchRL's own loss code as ``torch.compile`` alone would."""

    def prepare(agent: TD3Agent, buffer) -> None:
        own_code = compiling.own_code
        if shared_code:
            compiling.own_code = lambda function: function
        try:
            for name, loss in (
                ("_value_loss", agent.loss.value_loss),
                ("_actor_loss", agent.loss.actor_loss),
            ):
                setattr(agent, name, compiling.compile_loss(loss, backend, guards=guards))
        finally:
            compiling.own_code = own_code

    return pipeline_update(settings, settings.batch_size, compile_backend=backend, prepare=prepare)


def main(argv: list[str] | None = None) -> None:
    args = interleaved_parser(__doc__).parse_args(argv)
    backend, settings = interleaved_settings(args)
    updates = {
        REFERENCE: plain_update(settings, settings.batch_size),
        SHARED: compiled_update(settings, backend, "all", shared_code=True),
        OWN_CODE: compiled_update(settings, backend, "all"),
        PIPELINE: compiled_update(settings, backend, "tensors"),
    }
    warm_up(updates)
    print_interleaved_rates(updates, REFERENCE, args)


if __name__ == "__main__":
    main()
