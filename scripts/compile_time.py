"""Where a compiled run's start-up goes: dynamo's tracing against the backend's compiling.

    python scripts/compile_time.py [--threads 1]  # an empty inductor cache, then the filled one
    python scripts/compile_time.py --quick        # smoke test: tiny, aot_eager, one process

Builds ``python train.py``'s agent (conf/'s defaults: LayerNorm critics, Huber critic loss,
compiled losses) at the benchmark's sizes and times its first two updates, which compile the
critic loss and then the actor loss, and a few updates after them. It does so twice, each in a fresh
process: with an empty inductor cache (``TORCHINDUCTOR_CACHE_DIR``), as on a machine's first
compiled run, and with the cache that run filled, as on every later one. For each compiled
graph the table gives dynamo's bytecode tracing (Python, paid on every run: nothing caches
it) and the backend's part (AOTAutograd and inductor's code generation and C++ build, which
inductor's caches skip on a later run), from ``torch._dynamo.utils.compile_times``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import torch

from walker_rl.bench import SMOKE_TEST
from walker_rl.bench.end_to_end import default_recipe_overrides
from walker_rl.bench.measure import BenchSettings
from walker_rl.compose import compose_train_config

TRACING = "bytecode_tracing"
BACKEND = "OutputGraph.call_user_compiler"
UPDATES = 8  # timed per process: the two that compile, then the rest


def measure(quick: bool) -> dict[str, object]:
    """One process's figures: seconds of each first update, and dynamo's per-graph times."""
    from walker_rl.agent import TD3Agent
    from walker_rl.envs import make_env

    settings = BenchSettings(hidden_sizes=(16, 16), batch_size=8) if quick else BenchSettings()
    # python train.py's own agent (conf/'s defaults) at the benchmark's sizes
    hp = compose_train_config(default_recipe_overrides(settings)).agent
    env = make_env("normal", seed=0)
    agent = TD3Agent(
        env.observation_spec["observation"].shape[-1],
        env.action_spec,
        hp,
        compile_losses=True,
        compile_backend="aot_eager" if quick else "inductor",
    )
    with torch.no_grad():
        rollout = env.rollout(hp.batch_size, agent.exploration_policy, break_when_any_done=False)
    # a fresh batch per update, as the buffer hands out: update() adds "td_error" to its batch
    batches = [rollout.clone() for _ in range(UPDATES)]
    seconds = []
    for batch in batches:
        start = time.perf_counter()
        agent.update(batch)
        seconds.append(time.perf_counter() - start)
    names, values = torch._dynamo.utils.compile_times(repr="csv")
    per_graph = dict(zip(names, values, strict=True))
    return {
        "first_update_s": seconds[0],
        "second_update_s": seconds[1],
        "later_updates_s": sum(seconds[2:]),
        "tracing_s": [float(x) for x in per_graph.get(TRACING, "").split(",") if x],
        "backend_s": [float(x) for x in per_graph.get(BACKEND, "").split(",") if x],
    }


def run_child(args: argparse.Namespace, cache_dir: str) -> dict[str, object]:
    environment = dict(os.environ, TORCHINDUCTOR_CACHE_DIR=cache_dir)
    command = [sys.executable, __file__, "--child", "--threads", str(args.threads)]
    if args.quick:
        command.append("--quick")
    done = subprocess.run(command, env=environment, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--quick", action="store_true", help="smoke test: tiny, aot_eager")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.child:
        print(json.dumps(measure(args.quick)))
        return
    if args.quick:
        print(SMOKE_TEST)
    print(
        "| inductor cache | first update (critic loss compiles) | second update (actor loss "
        f"compiles) | dynamo tracing per graph | backend per graph | {UPDATES - 2} updates after |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache_dir:
        for cache in ("empty",) if args.quick else ("empty", "filled"):
            f = run_child(args, cache_dir)
            tracing = " + ".join(f"{x:.1f}" for x in f["tracing_s"])
            backend = " + ".join(f"{x:.1f}" for x in f["backend_s"])
            print(
                f"| {cache} | {f['first_update_s']:.1f} s | {f['second_update_s']:.1f} s | "
                f"{tracing} s | {backend} s | {f['later_updates_s']:.3f} s |"
            )
    if args.quick:
        print(SMOKE_TEST)


if __name__ == "__main__":
    main()
