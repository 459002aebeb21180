"""Where one ``buffer.sample`` + ``TD3Agent.update`` spends its time, step by step.

    python scripts/update_steps.py [--compile] [--threads 1] [--updates 600]

Wraps a timer around each step the update makes (the sample, each loss's forward, each
backward, each Adam step, the soft update) without changing the update itself, then prints
microseconds per update for each step, and the plain-PyTorch update's total beside it. At
the benchmark's sizes (400-300, batch 100, uniform sampling from 20,000 of 100,000 slots).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from collections.abc import Callable

import torch

from walker_rl.bench.measure import (
    BenchSettings,
    bench_agent,
    filled_buffer,
    plain_update_steps_per_second,
)

spent: dict[str, float] = defaultdict(float)


def timed(name: str, call: Callable) -> Callable:
    def run(*args, **kwargs):
        start = time.perf_counter()
        try:
            return call(*args, **kwargs)
        finally:
            spent[name] += time.perf_counter() - start

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--compile", action="store_true", help="inductor, as compile=true")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--updates", type=int, default=600)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings = BenchSettings()
    buffer = filled_buffer()
    agent = bench_agent(settings, compile_backend="inductor" if args.compile else None)
    for _ in range(30):  # warm-up: both losses compile
        agent.update(buffer.sample(settings.batch_size))

    sample = timed("buffer.sample", buffer.sample)
    agent._value_loss = timed("critic loss, forward", agent._value_loss)
    agent._actor_loss = timed("actor loss, forward", agent._actor_loss)
    agent.critic_optimizer.step = timed("critic Adam step", agent.critic_optimizer.step)
    agent.actor_optimizer.step = timed("actor Adam step", agent.actor_optimizer.step)
    agent.target_updater.step = timed("soft update", agent.target_updater.step)
    backward = torch.Tensor.backward
    torch.Tensor.backward = timed("backward (both losses)", backward)
    try:
        start = time.perf_counter()
        for _ in range(args.updates):
            agent.update(sample(settings.batch_size))
        total = time.perf_counter() - start
    finally:
        torch.Tensor.backward = backward
    plain = plain_update_steps_per_second(settings, settings.batch_size)

    mode = "compiled (inductor)" if args.compile else "eager"
    print(f"| {mode} update, batch 100, {args.threads} thread | us per update |")
    print("|---|---|")
    for name, seconds in spent.items():
        print(f"| {name} | {seconds / args.updates * 1e6:.0f} |")
    rest = total - sum(spent.values())
    print(f"| the rest of `TD3Agent.update` | {rest / args.updates * 1e6:.0f} |")
    print(f"| **total** | **{total / args.updates * 1e6:.0f}** |")
    print(f"| plain-PyTorch update, with its index and gather (reference) | {1e6 / plain:.0f} |")


if __name__ == "__main__":
    main()
