"""What each eager update setting buys: ``buffer.sample`` + ``TD3Agent.update`` variants, in turn.

    python scripts/update_variants.py [--updates 300] [--repeats 5] [--batch-size 100]

All variants live in one process and are timed in rounds, each round in a new random order,
so that the machine's drifts hit every variant alike; the table gives each one's median.
Variants: the pipeline's update (critics in a loop, fused Adam, ``FirstCriticTD3Loss``,
``ForeachSoftUpdate``, ``DirectGatherStorage``, ``walker_rl.tensordict_lookups``); TorchRL's
vmap over the critics; foreach Adam instead of fused; TorchRL's own ``TD3Loss.actor_loss``,
``SoftUpdate`` and ``LazyTensorStorage``; tensordict's ``find_spec`` at every module call.
Same networks, batch size and data for all (20,000 transitions in 100,000 slots). Compiled
variants are timed by ``scripts/torchrl_parts.py`` instead, one process each: beside eager
TD3Loss calls in the same process a compiled loss recompiles at every call.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from collections.abc import Callable

import tensordict.base
import torch
from torchrl.data import TensorDictReplayBuffer

from walker_rl.agent import TD3Agent
from walker_rl.bench.measure import BenchSettings, pipeline_update, round_orders
from walker_rl.bench.variants import (
    use_torchrl_actor_loss,
    use_torchrl_soft_update,
    use_torchrl_storage,
)
from walker_rl.tensordict_lookups import cache_module_lookups

DEFAULT = "the pipeline's"


def make_variant(name: str, settings: BenchSettings) -> Callable[[int], None]:
    """A function making ``n`` updates of variant ``name``, on its own agent and buffer."""

    def prepare(agent: TD3Agent, buffer: TensorDictReplayBuffer) -> None:
        if name == "TorchRL's vmap over the critics":
            agent.loss.deactivate_vmap = False
            agent.loss._make_vmap()
        elif name == "foreach Adam instead of fused":
            for optimizer in agent.optimizers:
                for group in optimizer.param_groups:
                    group["fused"], group["foreach"] = False, True
        elif name == "TorchRL's TD3Loss.actor_loss":
            use_torchrl_actor_loss(agent)
        elif name == "TorchRL's SoftUpdate":
            use_torchrl_soft_update(agent)
        elif name == "TorchRL's LazyTensorStorage":
            use_torchrl_storage(buffer)

    update = pipeline_update(settings, settings.batch_size, prepare=prepare)
    uncached = name == "tensordict's find_spec at every call"

    def updates(n: int) -> None:
        if uncached:
            tensordict.base.importlib = importlib
        try:
            for _ in range(n):
                update()
        finally:
            cache_module_lookups()

    return updates


NAMES = [
    DEFAULT,
    "TorchRL's vmap over the critics",
    "foreach Adam instead of fused",
    "TorchRL's TD3Loss.actor_loss",
    "TorchRL's SoftUpdate",
    "TorchRL's LazyTensorStorage",
    "tensordict's find_spec at every call",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batch-size", type=int, default=100)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings = BenchSettings(batch_size=args.batch_size)
    variants = {name: make_variant(name, settings) for name in NAMES}
    for updates in variants.values():
        updates(20)
    rates: dict[str, list[float]] = {name: [] for name in NAMES}
    for names in round_orders(NAMES, args.repeats, keep_first=False):
        for name in names:
            start = time.perf_counter()
            variants[name](args.updates)
            rates[name].append(args.updates / (time.perf_counter() - start))
    base = statistics.median(rates[DEFAULT])
    header = f"eager update, batch {args.batch_size}, {args.threads} thread"
    print(f"| {header} | updates/s | vs first |")
    print("|---|---|---|")
    for name in NAMES:
        value = statistics.median(rates[name])
        print(f"| {name} | {value:.0f} | {value / base:.2f}x |")


if __name__ == "__main__":
    main()
