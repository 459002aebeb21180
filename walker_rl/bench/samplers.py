"""Replay samplers at scale: ``buffer.sample`` of each sampler on one full storage, side by side."""

from __future__ import annotations

import itertools
import statistics
import time
from collections.abc import Callable
from functools import partial

import torch
from torchrl.data import TensorDictReplayBuffer

from walker_rl.bench.measure import BenchSettings, random_transitions, round_orders
from walker_rl.config import PRIORITISED_SAMPLERS, SAMPLERS, ReplayConfig
from walker_rl.replay import (
    DirectGatherStorage,
    make_sampler,
)
from walker_rl.run_log import resident_memory_mb

TD_SCALE = 2.0  # of the benchmark's TD errors (td_errors)


def td_errors(n: int, generator: torch.Generator) -> torch.Tensor:
    """``n`` heavy-tailed TD errors: ``TD_SCALE`` times Student-t draws, 3 degrees of freedom.

    With LAP's floor of 1 and alpha of 0.4, most priorities are 1 and a few reach 4-10 at
    2e6 items, so the sampler's rejection keeps a realistic share of its candidates.
    """
    normal = torch.randn(n, generator=generator)
    chi2 = torch.randn(n, 3, generator=generator).pow(2).sum(-1)
    return TD_SCALE * normal / (chi2 / 3).sqrt()


def sampler_at_scale(settings: BenchSettings) -> dict[str, float]:
    """Each replay sampler on one full storage of ``settings.sampler_items``, side by side, and
    its memory.

    The samplers are ``walker_rl.replay.make_sampler``'s (TorchRL's ``RandomSampler``,
    ``FadeSampler``, and ``PrioritizedFadeSampler`` without and with fade, LAP's alpha 0.4
    and floor 1), each in a ``TensorDictReplayBuffer`` over the same ``DirectGatherStorage``
    (the pipeline's storage; full, so its ``get`` is ``LazyTensorStorage``'s). The
    prioritised samplers see the storage's writes through their ``extend`` hook, then every
    item gets a priority from heavy-tailed TD errors (``td_errors``) through
    ``buffer.update_priority``, as training gives them.

    Returns, per sampler, the microseconds per ``buffer.sample(batch_size)`` (index drawing
    and gathering) and per index draw alone; for the prioritised ones also per
    ``buffer.sample`` followed by ``buffer.update_priority`` of that batch with new TD errors
    (training does one per update), and the share of candidates the rejection keeps. All are
    timed in ``settings.sampler_rounds`` rounds of ``settings.samples`` calls each, every round
    in a new order (``round_orders``), median over rounds. Also the process's resident memory growth
    when the storage is filled (the prioritised samplers' tables, 4 bytes per slot each, are
    made after it), and the raw bytes of the stored tensors.
    """
    items = settings.sampler_items
    rss_before = resident_memory_mb()
    storage = DirectGatherStorage(items)  # the pipeline's storage
    uniform = TensorDictReplayBuffer(storage=storage, sampler=make_sampler("uniform"))
    chunk = 100_000
    generator = torch.Generator().manual_seed(0)
    for first in range(0, items, chunk):
        uniform.extend(random_transitions(min(chunk, items - first), generator))
    rss_after = resident_memory_mb()  # the storage's memory, before any priority table
    raw_mb = sum(t.nbytes for t in storage._storage.values(True, True)) / 1e6
    buffers = {"uniform": uniform}
    for name in SAMPLERS:
        if name == "uniform":
            continue
        sampler = make_sampler(name, ReplayConfig.fade, items)
        sampler.extend(torch.arange(items))  # the writes it missed, through its own hook
        buffers[name] = TensorDictReplayBuffer(storage=storage, sampler=sampler)
    for name in PRIORITISED_SAMPLERS:
        buffers[name].update_priority(torch.arange(items), td_errors(items, generator))

    batch_size = settings.batch_size
    errors = td_errors(settings.samples * batch_size, generator).reshape(
        settings.samples, batch_size
    )
    calls = {}
    for name, buffer in buffers.items():
        calls[f"{name}_sample"] = partial(buffer.sample, batch_size)
        calls[f"{name}_index"] = partial(buffer.sampler.sample, storage, batch_size)
        if name in PRIORITISED_SAMPLERS:
            calls[f"{name}_sample_update"] = _sample_and_update(buffer, batch_size, errors)
    times: dict[str, list[float]] = {name: [] for name in calls}
    for name in calls:  # warm-up
        for _ in range(20):
            calls[name]()
    for order in round_orders(list(calls), settings.sampler_rounds):
        for name in order:
            call = calls[name]
            start = time.perf_counter()
            for _ in range(settings.samples):
                call()
            times[name].append((time.perf_counter() - start) / settings.samples * 1e6)
    result: dict[str, float] = {"items": items}
    for name, values in times.items():
        result[f"{name}_us"] = statistics.median(values)
    for name in PRIORITISED_SAMPLERS:
        result[f"{name}_acceptance"] = buffers[name].sampler.acceptance_rate(items)
    result["buffer_raw_mb"] = raw_mb
    result["buffer_rss_mb"] = rss_after - rss_before
    return result


def _sample_and_update(
    buffer: TensorDictReplayBuffer, batch_size: int, errors: torch.Tensor
) -> Callable[[], object]:
    """``buffer.sample`` then ``buffer.update_priority`` of its rows, the TD errors taken in
    turn from the rows of ``errors``, as training calls them after each update."""
    rows = itertools.cycle(errors)

    def call() -> object:
        batch = buffer.sample(batch_size)
        buffer.update_priority(batch["index"], next(rows))
        return batch

    return call
