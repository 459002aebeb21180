"""Timing update variants, each in its own process.

torch.compile keeps its graphs on the code it compiles, so in one process a second compiled
variant that is not compiled by ``compile_loss`` (which gives each loss code of its own)
could run the first one's graphs: a script built on ``variant_main``
(``scripts/whole_step_update.py``) times each variant in a fresh process, one after the
other.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import torch
from torch._dynamo.utils import counters
from torchrl.data import TensorDictReplayBuffer

from walker_rl.agent import TD3Agent
from walker_rl.bench import SMOKE_TEST
from walker_rl.bench.measure import (
    BenchSettings,
    calls_per_second,
    interleaved_rates,
    pipeline_update,
    plain_update,
    round_orders,
    round_ratios,
)
from walker_rl.bench.plain_td3 import PlainTD3

QUICK_UPDATES = 3  # --quick: updates per timed run (one run, one round)


def variant_parser(description: str, variants: list[str]) -> argparse.ArgumentParser:
    """``--updates``, ``--repeats``, ``--rounds``, ``--threads``, ``--quick``, and a child's
    ``--variant``."""
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--updates", type=int, default=200, help="timed updates per run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per process (median)")
    parser.add_argument(
        "--rounds", type=int, default=1, help="processes per variant, in shuffled rounds"
    )
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"a smoke test: {QUICK_UPDATES} updates, one run, one round, the cheapest "
        "compiler backends; checks that every variant runs (not a measurement)",
    )
    parser.add_argument("--variant", choices=variants, help=argparse.SUPPRESS)
    return parser


def rates_in_own_processes(
    script: str, variants: dict[str, str], args: argparse.Namespace
) -> dict[str, float]:
    """Median rate of ``script --variant V`` per variant, over ``args.rounds`` rounds.

    Each child prints its rate (JSON) last. Each round runs every variant once, in a new
    random order after the first, so that neither the machine's drifts nor a variant's place
    in the round favour one variant.
    """
    rates: dict[str, list[float]] = {name: [] for name in variants}
    for names in round_orders(list(variants), args.rounds):
        for name in names:
            variant = variants[name]
            command = [sys.executable, script, "--variant", variant]
            command += ["--threads", str(args.threads), "--updates", str(args.updates)]
            command += ["--repeats", str(args.repeats)] + (["--quick"] if args.quick else [])
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                sys.exit(f"{variant} failed:\n{result.stderr}")
            rates[name].append(json.loads(result.stdout.strip().splitlines()[-1]))
    return {name: statistics.median(values) for name, values in rates.items()}


def variant_main(
    script: str,
    description: str,
    variants: dict[str, str],
    time_variant: Callable[[str, argparse.Namespace], float],
    header: str,
    argv: list[str] | None = None,
) -> None:
    """A variant script's ``main``: as a child, time ``--variant``; else time all, print a table.

    ``time_variant(variant, args)`` reads ``args.updates``, ``args.repeats`` and
    ``args.quick``. The table's ratios are against the first variant; ``header`` names the
    first column and may use ``{threads}``.
    """
    args = variant_parser(description, list(variants.values())).parse_args(argv)
    if args.quick:
        args.updates, args.repeats, args.rounds = QUICK_UPDATES, 1, 1
    torch.set_num_threads(args.threads)
    if args.variant:
        print(json.dumps(time_variant(args.variant, args)))
        return
    if args.quick:
        print(SMOKE_TEST)
    rates = rates_in_own_processes(script, variants, args)
    first = next(iter(variants))
    print(f"| {header.format(threads=args.threads)} | updates/s | vs {first} |")
    print("|---|---|---|")
    for name, value in rates.items():
        print(f"| {name} | {value:.0f} | {value / rates[first]:.2f}x |")
    if args.quick:
        print(SMOKE_TEST)


def interleaved_parser(description: str) -> argparse.ArgumentParser:
    """The options of a script that times update variants interleaved in one process:
    ``--rounds``, ``--updates``, ``--threads``, ``--layer-norm``, ``--quick``."""
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rounds", type=int, default=20, help="timed rounds, each variant once")
    parser.add_argument("--updates", type=int, default=100, help="updates per variant per round")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--layer-norm", action="store_true", help="LayerNorm in the critics")
    parser.add_argument("--quick", action="store_true", help="a smoke test, not a measurement")
    return parser


def interleaved_settings(args: argparse.Namespace) -> tuple[str, BenchSettings]:
    """The compiler backend and settings ``interleaved_parser``'s ``args`` ask for; sets the
    thread count. ``--quick``: one round of a few updates, with aot_eager for inductor."""
    if args.quick:
        args.rounds, args.updates = 1, QUICK_UPDATES
        print(SMOKE_TEST, flush=True)
    torch.set_num_threads(args.threads)
    backend = "aot_eager" if args.quick else "inductor"
    return backend, BenchSettings(critic_layer_norm=args.layer_norm)


def warm_up(updates: dict[str, Callable[[], object]], calls: int = 20) -> None:
    """Calls each update ``calls`` times, untimed: compiled losses compile here."""
    for update in updates.values():
        for _ in range(calls):
            update()


def print_interleaved_rates(
    updates: dict[str, Callable[[], object]], reference: str, args: argparse.Namespace
) -> None:
    """Times ``updates`` interleaved (``interleaved_rates``; a recompile raises) and prints
    each one's median rate and its ratios to ``reference``, round by round, as a table."""
    with no_recompiles("a compiled variant"):
        rates = interleaved_rates(updates, args.rounds, args.updates)
    critics = "LayerNorm critics" if args.layer_norm else "critics without LayerNorm"
    print(
        f"| update, batch 100, {critics}, {args.threads} thread(s) | updates/s (median of "
        f"{args.rounds} rounds) | vs reference, round by round: median [min, max] |"
    )
    print("|---|---|---|")
    for name, ratios in round_ratios(rates, reference).items():
        print(
            f"| {name} | {statistics.median(rates[name]):.0f} | {statistics.median(ratios):.3f} "
            f"[{min(ratios):.3f}, {max(ratios):.3f}] |"
        )
    if args.quick:
        print(SMOKE_TEST)


@contextmanager
def no_recompiles(what: str) -> Iterator[None]:
    """Raises on leaving if torch.compile made a new graph inside: ``what`` recompiled."""
    graphs = counters["stats"]["unique_graphs"]
    yield
    if counters["stats"]["unique_graphs"] != graphs:
        raise RuntimeError(f"{what} recompiled while it was timed")


def update_rate(
    updates: int,
    repeats: int,
    backend: str | None = "inductor",
    prepare: Callable[[TD3Agent, TensorDictReplayBuffer], None] | None = None,
) -> float:
    """Median updates/s of the benchmark's agent (batch 100, uniform), compiled with ``backend``.

    ``backend=None`` times eager updates. ``prepare(agent, buffer)``, if given, changes them
    before the warm-up (20 updates, in which both losses compile); a recompile while timing
    raises.
    """
    settings = BenchSettings()
    update = pipeline_update(
        settings, settings.batch_size, compile_backend=backend, prepare=prepare
    )
    return rate_after_warm_up(update, updates, repeats, f"the {backend} update")


def plain_update_rate(
    updates: int,
    repeats: int,
    make_step: Callable[[PlainTD3], Callable[..., object]] | None = None,
) -> float:
    """Median updates/s of the plain-PyTorch reference (``measure.plain_update``), batch 100.

    ``make_step`` as for ``plain_update``; after a warm-up of 20 updates, a recompile while
    timing raises.
    """
    settings = BenchSettings()
    update = plain_update(settings, settings.batch_size, make_step)
    return rate_after_warm_up(update, updates, repeats, "the plain update")


def rate_after_warm_up(
    update: Callable[[], object], updates: int, repeats: int, what: str
) -> float:
    """``calls_per_second`` of ``update`` after 20 untimed calls; raises if ``what`` recompiles
    while it is timed."""
    for _ in range(20):
        update()
    with no_recompiles(what):
        return calls_per_second(update, updates, repeats, warmup=0)
