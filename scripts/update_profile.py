"""How much of each TD3 update is matrix products, and what that leaves as a ceiling.

    python scripts/update_profile.py [--threads 1] [--updates 200] [--no-sb3] [--whole-step]
    python scripts/update_profile.py --walker   # python train.py's learner, 4 updates per frame
    python scripts/update_profile.py --quick   # smoke test: every part runs, in seconds

Runs ``torch.profiler`` over the plain-PyTorch update, the pipeline's eager update and its
compiled (inductor) update, at the benchmark's sizes (400-300, batch 100, uniform sampling
from 20,000 of 100,000 slots), and splits each update's operator self time into matrix
products (``mm``, ``addmm``, ``bmm``), the fused Adam kernel, dynamo's guard check, the
inductor kernels (each compiled graph's own time beside the products it calls), replay
sampling's gathers and draws (``index``, ``randint``, ``random_``), and everything else
(Python, TensorDict, autograd, eager element-wise kernels). The
profiler slows the small operators; the matrix products, a few large kernels, hardly, so
their time is taken from the profile and each update's total from the same update timed
without it ("everything else" is that total less the profiled parts; the profiled total is
printed too, to show how much the profiler added).

Then the ceiling: a loop whose update were its matrix products alone (the fewest of the
three's), and whose collection were the raw env step alone, against Stable-Baselines3's
TD3 with the same settings, timed in the same command; and each update with the raw env
step, a loop whose collection cost nothing more than the env.

``--walker`` profiles ``python train.py``'s learner instead: LayerNorm critics and LAP replay
(the plain-PyTorch update has neither), with four updates per frame in the ceiling and in
Stable-Baselines3's loop (four gradient steps per env step).

``--whole-step`` adds the two one-graph-per-step updates of ``scripts/whole_step_update.py``
(through TorchRL's losses and replay buffer; the same maths on plain tensors), to compare
what each part costs in the same arithmetic compiled through TorchRL or around plain tensors.

``--quick`` profiles a few updates, compiles with aot_eager in place of inductor (whose first
compile takes minutes on two cores) and runs Stable-Baselines3 for 200 frames: a smoke test
of every part, not a measurement.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

from walker_rl.bench import SMOKE_TEST
from walker_rl.bench.end_to_end import sb3_frames_per_second
from walker_rl.bench.measure import (
    BenchSettings,
    calls_per_second,
    env_steps_per_second,
    flops_per_update,
    pipeline_update,
    plain_update,
)
from walker_rl.bench.variants import no_recompiles

WALKER_UPDATES_PER_FRAME = 4  # conf/learner/walker.yaml
MATRIX_PRODUCTS = {"aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm"}
SAMPLING = {"aten::index", "aten::randint", "aten::random_"}
PARTS = {"aten::_fused_adam_": "fused Adam kernel", "TorchDynamo Cache Lookup": "guard check"}
COMPILED_GRAPH = "## Call CompiledFxGraph"  # the profiler's name of a compiled graph's call
ROWS = [
    "matrix products",
    "fused Adam kernel",
    "guard check",
    "inductor kernels",
    "sampling",
    "everything else",
    "total",
    "total, profiled",
]


def part_of(event_name: str) -> str | None:
    """The row of ``ROWS`` an operator's self time counts in, or None (everything else)."""
    if event_name in MATRIX_PRODUCTS:
        return "matrix products"
    if event_name in SAMPLING:
        return "sampling"
    if event_name.startswith(COMPILED_GRAPH):
        return "inductor kernels"
    return PARTS.get(event_name)


def split(update: Callable[[], object], updates: int, repeats: int = 3) -> dict[str, float]:
    """Milliseconds per update: the unprofiled total (median of ``repeats`` runs), each part's
    profiled self time, and the profiled total (how much the profiler slowed the update)."""
    for _ in range(30):  # warm-up: compiled losses compile here
        update()
    with no_recompiles("the update"):
        total_ms = 1e3 / calls_per_second(update, updates, repeats=repeats, warmup=0)
        start = time.perf_counter()
        with profile(activities=[ProfilerActivity.CPU]) as profiler:
            for _ in range(updates):
                update()
        profiled_ms = (time.perf_counter() - start) * 1e3 / updates
    parts: dict[str, float] = defaultdict(float)
    for event in profiler.key_averages():
        name = part_of(event.key)
        if name is not None:
            parts[name] += event.self_cpu_time_total / 1e3 / updates
    parts["everything else"] = total_ms - sum(parts.values())
    return {"total": total_ms, **parts, "total, profiled": profiled_ms}


def whole_step_splits(
    settings: BenchSettings, updates: int, repeats: int, backend: str, quick: bool
) -> dict[str, dict[str, float]]:
    """``split`` of ``scripts/whole_step_update.py``'s two whole-step updates, each checked
    against its eager update first (the script's checks)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import whole_step_update as whole

    step_backend = whole.QUICK_BACKEND if quick else whole.BACKEND
    whole.check_plain_update(step_backend)
    through_torchrl = pipeline_update(
        settings,
        settings.batch_size,
        compile_backend=backend,  # for the loss's settings; its compiled losses never run
        prepare=whole.use_whole_steps(step_backend),
    )
    plain = plain_update(
        settings, settings.batch_size, partial(whole.WholeStepPlainUpdate, backend=step_backend)
    )
    return {
        "one graph per step, through TorchRL": split(through_torchrl, updates, repeats),
        "one graph per step, plain tensors": split(plain, updates, repeats),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--updates", type=int, default=200, help="updates per timed run")
    parser.add_argument("--no-sb3", action="store_true", help="skip the Stable-Baselines3 run")
    parser.add_argument(
        "--whole-step",
        action="store_true",
        help="also profile scripts/whole_step_update.py's one-graph-per-step updates",
    )
    parser.add_argument(
        "--walker",
        action="store_true",
        help="python train.py's learner: LayerNorm critics, LAP replay, 4 updates per frame",
    )
    parser.add_argument(
        "--quick", action="store_true", help="a smoke test at tiny sizes, not a measurement"
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings, repeats, backend = BenchSettings(critic_layer_norm=args.walker), 3, "inductor"
    sampler, updates_per_frame = (
        ("lap", WALKER_UPDATES_PER_FRAME) if args.walker else ("uniform", 1)
    )
    if args.quick:
        print(SMOKE_TEST)
        settings = replace(settings, repeats=1, env_steps=200, e2e_frames=200)
        args.updates, repeats, backend = 3, 1, "aot_eager"
    batch = settings.batch_size

    splits = {
        "plain PyTorch": split(plain_update(settings, batch), args.updates, repeats),
        "pipeline, eager": split(pipeline_update(settings, batch, sampler), args.updates, repeats),
        f"pipeline, compiled ({backend})": split(
            pipeline_update(settings, batch, sampler, compile_backend=backend),
            args.updates,
            repeats,
        ),
    }
    if args.whole_step:
        splits.update(whole_step_splits(settings, args.updates, repeats, backend, args.quick))
    print(f"| ms per update, batch 100, {args.threads} thread | " + " | ".join(splits) + " |")
    print("|---" * (len(splits) + 1) + "|")
    for row in ROWS:
        cells = []
        for parts in splits.values():
            value = parts.get(row, 0.0)
            cells.append(f"{value:.2f} ({value / parts['total']:.0%})")
        print(f"| {row} | " + " | ".join(cells) + " |")

    flops = flops_per_update(settings, batch)
    print()
    for name, parts in splits.items():
        gflops = flops / (parts["matrix products"] / 1e3) / 1e9
        print(f"{name}: {flops / 1e9:.3f} GFLOP per update, products at {gflops:.0f} GFLOP/s")
    fewest = min(splits, key=lambda name: splits[name]["matrix products"])
    gemm_ms = splits[fewest]["matrix products"]
    env_ms = 1e3 / env_steps_per_second(settings)
    ceiling = 1e3 / (updates_per_frame * gemm_ms + env_ms)
    print(f"fewest matrix-product time ({fewest}): {gemm_ms:.2f} ms")
    print(f"raw env step: {env_ms:.2f} ms")
    print(
        f"ceiling, {updates_per_frame} update(s)' matrix products + env step per frame: "
        f"{ceiling:.0f} frames/s"
    )
    sb3 = None if args.no_sb3 else sb3_frames_per_second(settings, updates_per_frame)
    if sb3 is not None:
        print(f"Stable-Baselines3 TD3, end to end: {sb3:.0f} frames/s")
        print(f"ceiling / Stable-Baselines3: {ceiling / sb3:.2f}")
        print(f"2x Stable-Baselines3 allows {1e3 / (2 * sb3):.2f} ms per frame")
        for name, parts in splits.items():
            loop = 1e3 / (updates_per_frame * parts["total"] + env_ms)
            print(f"{name} update + raw env step: {loop:.0f} frames/s, {loop / sb3:.2f}x SB3")
    if args.quick:
        print(SMOKE_TEST)


if __name__ == "__main__":
    main()
