"""Command line of the scripts that time update variants, each variant in its own process.

torch.compile keeps its graphs on the code it compiles, which every ``TD3Loss`` shares, so in
one process a second compiled variant could run the first one's graphs: such scripts time
each variant in a fresh process, one after the other.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Callable

import torch
from torch._dynamo.utils import counters

from walker_rl.bench.measure import BenchSettings, bench_agent, calls_per_second, filled_buffer


def variant_parser(description: str, variants: list[str]) -> argparse.ArgumentParser:
    """``--updates``, ``--repeats``, ``--threads``, and the hidden ``--variant`` of a child."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--variant", choices=variants, help=argparse.SUPPRESS)
    return parser


def rates_in_own_processes(
    script: str, variants: dict[str, str], args: argparse.Namespace
) -> dict[str, float]:
    """Runs ``script --variant V`` for each variant in turn; each prints its rate (JSON) last."""
    rates = {}
    for name, variant in variants.items():
        command = [sys.executable, script, "--variant", variant, "--threads", str(args.threads)]
        command += ["--updates", str(args.updates), "--repeats", str(args.repeats)]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            sys.exit(f"{variant} failed:\n{result.stderr}")
        rates[name] = json.loads(result.stdout.strip().splitlines()[-1])
    return rates


def variant_main(
    script: str,
    description: str,
    variants: dict[str, str],
    time_variant: Callable[[str, int, int], float],
    header: str,
) -> None:
    """A variant script's ``main``: as a child, time ``--variant``; else time all, print a table.

    The table's ratios are against the first variant; ``header`` names the first column and
    may use ``{threads}``.
    """
    args = variant_parser(description, list(variants.values())).parse_args()
    torch.set_num_threads(args.threads)
    if args.variant:
        print(json.dumps(time_variant(args.variant, args.updates, args.repeats)))
        return
    rates = rates_in_own_processes(script, variants, args)
    first = next(iter(variants))
    print(f"| {header.format(threads=args.threads)} | updates/s | vs {first} |")
    print("|---|---|---|")
    for name, value in rates.items():
        print(f"| {name} | {value:.0f} | {value / rates[first]:.2f}x |")


def compiled_update_rate(
    updates: int,
    repeats: int,
    backend: str = "inductor",
    recompile: Callable[[Callable], Callable] | None = None,
) -> float:
    """Median updates/s of the benchmark's agent compiled with ``backend`` (batch 100, uniform).

    ``recompile``, if given, replaces each compiled loss by ``recompile(loss method)``. The
    warm-up (20 updates) compiles both losses; a recompile while timing raises.
    """
    settings = BenchSettings()
    buffer = filled_buffer()
    agent = bench_agent(settings, compile_backend=backend)
    if recompile is not None:
        agent._value_loss = recompile(agent.loss.value_loss)
        agent._actor_loss = recompile(agent.loss.actor_loss)

    def update() -> None:
        agent.update(buffer.sample(settings.batch_size))

    for _ in range(20):
        update()
    graphs = counters["stats"]["unique_graphs"]
    result = calls_per_second(update, updates, repeats, warmup=0)
    if counters["stats"]["unique_graphs"] != graphs:
        raise RuntimeError(f"the {backend} update recompiled while it was timed")
    return result
