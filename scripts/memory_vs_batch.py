"""Resident memory of the update loop at growing batch sizes: does it level off at each?

    python scripts/memory_vs_batch.py [--updates 300]
    python scripts/memory_vs_batch.py --quick   # smoke test: 2 updates per step

Runs ``buffer.sample`` + ``TD3Agent.update`` (400-300 networks) ``--updates`` times per step
over batch sizes 100, 100, 160, 160, 100, 160, 250, 250 and prints the process's resident
memory after each step. A leak grows at a fixed batch size; allocator caching of larger
temporary tensors grows only when the batch does.
"""

from __future__ import annotations

import argparse

import torch

from walker_rl.bench import SMOKE_TEST
from walker_rl.bench.measure import BenchSettings, bench_agent, random_transitions
from walker_rl.replay import make_replay_buffer
from walker_rl.run_log import resident_memory_mb

BATCH_SIZES = (100, 100, 160, 160, 100, 160, 250, 250)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--updates", type=int, default=300, help="updates per step")
    parser.add_argument(
        "--quick", action="store_true", help="a smoke test: 2 updates per step; not a measurement"
    )
    args = parser.parse_args()
    if args.quick:
        args.updates = 2
        print(SMOKE_TEST)
    torch.set_num_threads(1)
    agent = bench_agent(BenchSettings())
    buffer = make_replay_buffer(100_000)
    buffer.extend(random_transitions(50_000, torch.Generator().manual_seed(0)))
    print("| step | batch size | RSS MB |")
    print("|---|---|---|")
    for step, batch_size in enumerate(BATCH_SIZES, 1):
        for _ in range(args.updates):
            agent.update(buffer.sample(batch_size))
        print(f"| {step} | {batch_size} | {resident_memory_mb():.1f} |")
    if args.quick:
        print(SMOKE_TEST)


if __name__ == "__main__":
    main()
