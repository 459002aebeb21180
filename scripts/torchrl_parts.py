"""What walker_rl's TorchRL subclasses buy the compiled update, variant by variant.

    python scripts/torchrl_parts.py [--updates 200] [--repeats 3] [--rounds 1] [--threads 1]

``buffer.sample`` + ``TD3Agent.update`` at the benchmark's sizes (400-300, batch 100,
uniform sampling from 20,000 of 100,000 slots), each variant in its own process, one after
the other: as the pipeline runs them (``FirstCriticTD3Loss``, ``ForeachSoftUpdate``,
``DirectGatherStorage``); with TorchRL's own ``TD3Loss.actor_loss`` (both critics evaluated,
the first used); with TorchRL's own ``SoftUpdate``; with TorchRL's own
``LazyTensorStorage.get``; with two ``config.patch`` contexts around each compiled call, as
``compile_loss`` had them before it set its two settings by hand; with dynamo's guard
evaluation skipped once both losses have compiled (``skip_guard_eval_unsafe``, not used by
the pipeline); and the plain-PyTorch update as the reference. All compiled with inductor,
as ``compile=true``; the eager variants are timed by ``scripts/update_variants.py``, all in
one process.
"""

from __future__ import annotations

import torch
from torchrl.data import TensorDictReplayBuffer

from walker_rl.agent import TD3Agent
from walker_rl.bench.measure import BenchSettings, plain_update_steps_per_second
from walker_rl.bench.variants import (
    update_rate,
    use_torchrl_actor_loss,
    use_torchrl_soft_update,
    use_torchrl_storage,
    variant_main,
)
from walker_rl.compiling import RECOMPILE_LIMIT, CpuBackwardPass

VARIANTS = {  # ratios are against the first
    "compiled (inductor), TD3Agent's": "compiled",
    "compiled, TorchRL's TD3Loss.actor_loss": "compiled-actor",
    "compiled, TorchRL's SoftUpdate": "compiled-soft",
    "compiled, TorchRL's LazyTensorStorage": "compiled-storage",
    "compiled, config.patch around each call": "compiled-patch",
    "compiled, guard evaluation skipped after warm-up": "compiled-guards",
    "plain PyTorch (reference)": "plain",
}
HEADER = "update, batch 100, {threads} thread"  # the first column of the printed table


def patched_around_each_call(agent: TD3Agent, _buffer: TensorDictReplayBuffer) -> None:
    """Wraps each compiled loss in the two ``config.patch`` contexts ``compile_loss`` used."""
    graph_pass = CpuBackwardPass()
    for name in ("_value_loss", "_actor_loss"):
        compiled = getattr(agent, name)

        def call(*args, compiled=compiled, **kwargs):
            with (
                torch._inductor.config.patch(joint_custom_pre_pass=graph_pass),
                torch._dynamo.config.patch(recompile_limit=RECOMPILE_LIMIT),
            ):
                return compiled(*args, **kwargs)

        setattr(agent, name, call)


def guards_skipped_after_warm_up(agent: TD3Agent, _buffer: TensorDictReplayBuffer) -> None:
    """From its 5th call on, runs each compiled loss with ``skip_guard_eval_unsafe``."""
    for name in ("_value_loss", "_actor_loss"):
        compiled, calls = getattr(agent, name), [0]

        def call(*args, compiled=compiled, calls=calls, **kwargs):
            calls[0] += 1
            if calls[0] < 5:  # the first call compiles; guards must run while it may
                return compiled(*args, **kwargs)
            with torch.compiler.set_stance("default", skip_guard_eval_unsafe=True):
                return compiled(*args, **kwargs)

        setattr(agent, name, call)


def time_variant(variant: str, updates: int, repeats: int) -> float:
    """Median updates/s of one variant: ``plain``, or ``MODE[-CHANGE]`` as in ``VARIANTS``."""
    if variant == "plain":
        settings = BenchSettings()
        return plain_update_steps_per_second(settings, settings.batch_size)
    _, _, change = variant.partition("-")
    backend = "inductor"
    prepare = {
        "": None,
        "actor": lambda agent, _buffer: use_torchrl_actor_loss(agent, backend),
        "soft": lambda agent, _buffer: use_torchrl_soft_update(agent),
        "storage": lambda _agent, buffer: use_torchrl_storage(buffer),
        "patch": patched_around_each_call,
        "guards": guards_skipped_after_warm_up,
    }[change]
    return update_rate(updates, repeats, backend=backend, prepare=prepare)


def main() -> None:
    variant_main(__file__, __doc__.split("\n")[0], VARIANTS, time_variant, HEADER)


if __name__ == "__main__":
    main()
