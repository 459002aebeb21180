"""What each rewrite of ``CpuBackwardPass``, and two inductor options, buy the compiled update.

    python scripts/inductor_passes.py [--updates 200] [--repeats 3] [--rounds 1] [--threads 1]

Compiled ``TD3Agent`` updates at the benchmark's sizes (400-300, batch 100), each in its own
process, one after the other, on the same buffer: ``compile_backend=aot_eager``; inductor
with no graph pass (its partitioner saves ReLU bool masks, and the critics' weight gradients
arrive transposed); with ReLU masks recomputed; with both rewrites (``TD3Agent``'s, from
``walker_rl.compiling``); with both rewrites and inductor's C++ wrapper (``cpp_wrapper``: the
generated code calls its kernels from C++ rather than Python); with both rewrites and
``max_autotune`` over inductor's C++ GEMM template and ATen's (in torch 2.13 the template is
a candidate for the critics' batched products only: for ``mm``/``addmm`` it needs constant
weights); and the plain-PyTorch update as the reference. One process each
because torch.compile's cache belongs to the loss's code, which every ``TD3Loss`` shares: in
one process the second inductor agent would run the first one's graphs. Each process also
checks that nothing recompiled while it was timed.
"""

from __future__ import annotations

from functools import partial

from walker_rl.bench.measure import BenchSettings, plain_update_steps_per_second
from walker_rl.bench.variants import recompiled_with, update_rate, variant_main
from walker_rl.compiling import CpuBackwardPass, compile_loss

VARIANTS = {  # ratios are against the first
    "plain PyTorch, eager (reference)": "plain",
    "aot_eager": "aot_eager",
    "inductor, no graph pass": "inductor-none",
    "inductor, ReLU masks recomputed": "inductor-masks",
    "inductor, masks + gradients in parameter layout (TD3Agent's)": "inductor",
    "same, with cpp_wrapper": "inductor-cpp_wrapper",
    "same, with max_autotune (C++ GEMM template or ATen)": "inductor-max_autotune",
}
PASSES = {
    "inductor-none": CpuBackwardPass(False, False),
    "inductor-masks": CpuBackwardPass(True, False),
}
OPTIONS = {  # torch.compile options, with TD3Agent's graph pass
    "inductor-cpp_wrapper": {"cpp_wrapper": True},
    "inductor-max_autotune": {"max_autotune": True, "max_autotune_gemm_backends": "CPP,ATEN"},
}

HEADER = "compiled update (batch 100, {threads} thread)"  # the first column of the printed table


def time_variant(variant: str, updates: int, repeats: int) -> float:
    """Median updates/s of one variant, after a warm-up in which both losses compile."""
    if variant == "plain":
        settings = BenchSettings()
        return plain_update_steps_per_second(settings, settings.batch_size)
    if variant == "aot_eager":
        return update_rate(updates, repeats, backend="aot_eager")
    if variant == "inductor":  # TD3Agent's own compile_loss
        return update_rate(updates, repeats)
    recompile = partial(
        compile_loss,
        backend="inductor",
        options=OPTIONS.get(variant),
        graph_pass=PASSES.get(variant),  # None: both rewrites
    )
    return update_rate(updates, repeats, prepare=recompiled_with(recompile))


def main() -> None:
    description = __doc__.split("\n")[0]
    variant_main(__file__, description, VARIANTS, time_variant, HEADER)


if __name__ == "__main__":
    main()
