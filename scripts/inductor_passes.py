"""What each rewrite of ``CpuBackwardPass`` buys the inductor-compiled update, variant by variant.

    python scripts/inductor_passes.py [--updates 200] [--repeats 3] [--threads 1]

Compiled ``TD3Agent`` updates at the benchmark's sizes (400-300, batch 100), each in its own
process, one after the other, on the same buffer: ``compile_backend=aot_eager``; inductor
with no graph pass (its partitioner saves ReLU bool masks, and the critics' weight gradients
arrive transposed); with ReLU masks recomputed; with both rewrites (``TD3Agent``'s, from
``walker_rl.compiling``); and the plain-PyTorch update as the reference. One process each
because torch.compile's cache belongs to the loss's code, which every ``TD3Loss`` shares: in
one process the second inductor agent would run the first one's graphs. Each process also
checks that nothing recompiled while it was timed.
"""

from __future__ import annotations

from torch._dynamo.utils import counters

from walker_rl.bench.measure import (
    BenchSettings,
    bench_agent,
    calls_per_second,
    filled_buffer,
    plain_update_steps_per_second,
)
from walker_rl.bench.variants import variant_main
from walker_rl.compiling import CpuBackwardPass, compile_loss

VARIANTS = {  # ratios are against the first
    "plain PyTorch, eager (reference)": "plain",
    "aot_eager": "aot_eager",
    "inductor, no graph pass": "inductor-none",
    "inductor, ReLU masks recomputed": "inductor-masks",
    "inductor, masks + gradients in parameter layout (TD3Agent's)": "inductor",
}
PASSES = {
    "inductor-none": CpuBackwardPass(False, False),
    "inductor-masks": CpuBackwardPass(True, False),
}

HEADER = "compiled update (batch 100, {threads} thread)"  # the first column of the printed table


def time_variant(variant: str, updates: int, repeats: int) -> float:
    """Median updates/s of one variant, after a warm-up in which both losses compile."""
    settings = BenchSettings()
    if variant == "plain":
        return plain_update_steps_per_second(settings, settings.batch_size)
    buffer = filled_buffer()
    agent = bench_agent(
        settings, compile_backend="aot_eager" if variant == "aot_eager" else "inductor"
    )
    if variant in PASSES:
        agent._value_loss = compile_loss(
            agent.loss.value_loss, "inductor", graph_pass=PASSES[variant]
        )
        agent._actor_loss = compile_loss(
            agent.loss.actor_loss, "inductor", graph_pass=PASSES[variant]
        )

    def update() -> None:
        agent.update(buffer.sample(settings.batch_size))

    for _ in range(20):
        update()
    graphs = counters["stats"]["unique_graphs"]
    result = calls_per_second(update, updates, repeats, warmup=0)
    if counters["stats"]["unique_graphs"] != graphs:
        raise RuntimeError(f"{variant} recompiled while it was timed")
    return result


def main() -> None:
    description = __doc__.split("\n")[0]
    variant_main(__file__, description, VARIANTS, time_variant, HEADER)


if __name__ == "__main__":
    main()
