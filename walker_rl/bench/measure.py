"""The benchmark's measurements, one function per figure, each returning plain numbers.

Each timed function runs ``repeats`` times and reports the median, after a warm-up that is
not timed. Network sizes, batch size and settings come from ``BenchSettings``.
"""

from __future__ import annotations

import itertools
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict
from torch.utils.flop_counter import FlopCounterMode
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase

from walker_rl.agent import TD3Agent, make_agent
from walker_rl.bench.plain_td3 import PlainTD3
from walker_rl.compose import compose_train_config
from walker_rl.config import (
    DEFAULT_COMPILE_BACKEND,
    AgentConfig,
    CheckpointConfig,
    LoggerConfig,
    ReplayConfig,
    TrainConfig,
)
from walker_rl.envs import ENV_ID, make_env
from walker_rl.replay import (
    DirectGatherStorage,
    PrioritizedFadeSampler,
    make_replay_buffer,
    make_sampler,
)
from walker_rl.run_log import resident_memory_mb
from walker_rl.training import train

OBSERVATION_SIZE, ACTION_SIZE = 24, 4  # BipedalWalker-v3


@dataclass(frozen=True)
class BenchSettings:
    hidden_sizes: tuple[int, ...] = (400, 300)
    batch_size: int = 100
    repeats: int = 3  # each timed figure is the median of this many runs
    env_steps: int = 5000  # raw env steps per run
    collector_frames: int = 2000  # collector frames per run
    updates: int = 200  # gradient updates per run
    e2e_frames: int = 2000  # frames of each end-to-end training run
    e2e_repeats: int = 2  # end-to-end runs per implementation (they alternate)
    sampler_items: int = 2_000_000  # stored transitions for the sampler and memory figures
    samples: int = 500  # buffer.sample calls per sampler run
    sampler_rounds: int = 15  # sampler runs, each sampler once per round in a new order
    # where the networks, their updates and the sampled batches live, for every loop timed
    # (ours, plain PyTorch's, SB3's); the env always steps on the CPU, the samplers' figures
    # stay there too
    device: str = "cpu"

    def agent_config(self, kind: str = "td3") -> AgentConfig:
        """The hyperparameters every implementation runs with: train.py's, at these sizes
        (``kind="fork"``: TD3-FORK with its default model networks)."""
        return AgentConfig(
            kind=kind, hidden_sizes=list(self.hidden_sizes), batch_size=self.batch_size
        )


def median_of(repeats: int, run: Callable[[], float]) -> float:
    return statistics.median(run() for _ in range(repeats))


def synchronize() -> None:
    """Waits for queued CUDA work (none without CUDA), so that a clock read after it counts it."""
    if torch.cuda.is_initialized():
        torch.cuda.synchronize()


def calls_per_second(call: Callable[[], object], calls: int, repeats: int, warmup: int) -> float:
    """Median rate of ``call`` over ``repeats`` runs of ``calls`` calls, after ``warmup``."""
    for _ in range(warmup):
        call()

    def run() -> float:
        synchronize()
        start = time.perf_counter()
        for _ in range(calls):
            call()
        synchronize()
        return rate(calls, time.perf_counter() - start)

    return median_of(repeats, run)


def round_orders(names: Sequence[str], rounds: int, keep_first: bool = True) -> Iterator[list[str]]:
    """The order of ``names`` in each of ``rounds`` rounds of a side-by-side timing.

    Each round gets a new random order (seeded, so a rerun repeats them), the first round
    the given order if ``keep_first``: neither the machine's drifts nor a place in the round
    then favour one variant.
    """
    shuffler = random.Random(0)
    for round_number in range(rounds):
        order = list(names)
        if round_number > 0 or not keep_first:
            shuffler.shuffle(order)
        yield order


def rate(count: int, seconds: float) -> float:
    return count / seconds if seconds > 0 else float("inf")


def env_steps_per_second(s: BenchSettings, terrain: str = "normal") -> float:
    """Raw Gymnasium steps/s with random actions: the floor any collection pays."""
    env = gym.make(ENV_ID, hardcore=terrain == "hardcore")
    env.reset(seed=0)
    env.action_space.seed(0)

    def run() -> float:
        start = time.perf_counter()
        for _ in range(s.env_steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        return rate(s.env_steps, time.perf_counter() - start)

    result = median_of(s.repeats, run)
    env.close()
    return result


def bench_agent(
    s: BenchSettings,
    env: EnvBase | None = None,
    compile_backend: str | None = None,
    kind: str = "td3",
) -> TD3Agent:
    """The ``kind`` agent (``make_agent``) with the benchmark's sizes; compiled with
    ``compile_backend`` if given."""
    env = env if env is not None else make_env("normal", seed=0)
    return make_agent(
        OBSERVATION_SIZE,
        env.action_spec,
        s.agent_config(kind),
        device=s.device,
        compile=compile_backend is not None,
        compile_backend=compile_backend or DEFAULT_COMPILE_BACKEND,
    )


def bench_collector(
    env: EnvBase, agent: TD3Agent, frames_per_batch: int, total_frames: int
) -> Collector:
    """TorchRL's ``Collector`` with ``agent``'s noisy actor, as ``train.py`` builds it."""
    return Collector(
        env,
        agent.exploration_policy,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        env_device="cpu",
        policy_device=agent.device,
        storing_device=agent.device,
        auto_register_policy_transforms=False,
    )


def collector_frames_per_second(s: BenchSettings, frames_per_batch: int = 1) -> float:
    """The pipeline's collection alone: TorchRL ``Collector`` with the noisy actor."""
    env = make_env("normal", seed=0)
    agent = bench_agent(s, env)

    def run() -> float:
        collector = bench_collector(env, agent, frames_per_batch, s.collector_frames)
        start = time.perf_counter()
        frames = sum(batch.numel() for batch in collector)
        seconds = time.perf_counter() - start
        collector.shutdown()
        return rate(frames, seconds)

    return median_of(s.repeats, run)


def random_transitions(n: int, generator: torch.Generator | None = None) -> TensorDict:
    """``n`` transitions shaped like BipedalWalker's (values do not matter for timing)."""
    shape = (n,)

    def randn(*size: int) -> torch.Tensor:
        return torch.randn(*shape, *size, generator=generator)

    return TensorDict(
        {
            "observation": randn(OBSERVATION_SIZE),
            "action": randn(ACTION_SIZE).clamp_(-1, 1),
            "next": {
                "observation": randn(OBSERVATION_SIZE),
                "reward": randn(1),
                "done": torch.zeros(*shape, 1, dtype=torch.bool),
                "terminated": torch.zeros(*shape, 1, dtype=torch.bool),
            },
        },
        batch_size=shape,
    )


def filled_buffer(
    sampler: str = "uniform", device: str | torch.device = "cpu"
) -> TensorDictReplayBuffer:
    """The buffer the update figures sample from: 20,000 random transitions, capacity 1e5."""
    buffer = make_replay_buffer(100_000, sampler, device=device)
    buffer.extend(random_transitions(20_000, torch.Generator().manual_seed(0)))
    return buffer


def pipeline_update(
    s: BenchSettings,
    batch_size: int,
    sampler: str = "uniform",
    compile_backend: str | None = None,
    prepare: Callable[[TD3Agent, TensorDictReplayBuffer], None] | None = None,
    kind: str = "td3",
) -> Callable[[], object]:
    """One ``buffer.sample`` + ``update`` of the ``kind`` agent, as the training loop calls
    them.

    ``prepare(agent, buffer)``, if given, may change the new agent and buffer first (the
    variant scripts swap in other parts this way).
    """
    agent = bench_agent(s, compile_backend=compile_backend, kind=kind)
    buffer = filled_buffer(sampler, s.device)
    if prepare is not None:
        prepare(agent, buffer)
    return lambda: agent.update(buffer.sample(batch_size))


def update_steps_per_second(
    s: BenchSettings,
    batch_size: int,
    sampler: str,
    compile_backend: str | None = None,
    kind: str = "td3",
) -> float:
    """The pipeline's updates/s (``pipeline_update``).

    With ``kind="fork"`` each update also trains the model networks and, every second one,
    the actor on the FORK loss; its look-ahead is computed whether or not the gate is open,
    so the rate does not depend on how well the model fits the benchmark's random data.
    """
    return calls_per_second(
        pipeline_update(s, batch_size, sampler, compile_backend, kind=kind),
        s.updates,
        s.repeats,
        warmup=20 if compile_backend else 10,  # compiling happens in the warm-up, untimed
    )


def plain_td3(s: BenchSettings) -> PlainTD3:
    """``PlainTD3`` with the same networks and hyperparameters as ``bench_agent``."""
    hp = s.agent_config()
    return PlainTD3(
        OBSERVATION_SIZE,
        ACTION_SIZE,
        hp.hidden_sizes,
        lr=hp.lr,
        gamma=hp.gamma,
        tau=hp.tau,
        policy_noise=hp.sigma_t,
        noise_clip=hp.noise_clip,
        policy_delay=hp.policy_delay,
        device=s.device,
    )


def plain_rows(batch_size: int, generator: torch.Generator) -> list[torch.Tensor]:
    """``random_transitions`` as ``PlainTD3.update``'s five arguments (terminated as floats)."""
    data = random_transitions(batch_size, generator)
    return [
        data["observation"],
        data["action"],
        data["next", "reward"],
        data["next", "observation"],
        data["next", "terminated"].float(),
    ]


def plain_update(
    s: BenchSettings,
    batch_size: int,
    make_step: Callable[[PlainTD3], Callable[..., object]] | None = None,
) -> Callable[[], object]:
    """One no-framework update: ``PlainTD3.update`` on rows indexed from a flat store.

    ``make_step(td3)``, if given, returns what to call on the rows instead of ``td3.update``.
    """
    td3 = plain_td3(s)
    step = td3.update if make_step is None else make_step(td3)
    store = [column.to(s.device) for column in plain_rows(20_000, torch.Generator().manual_seed(0))]

    def update() -> object:
        index = torch.randint(0, 20_000, (batch_size,), device=s.device)
        return step(*[column[index] for column in store])

    return update


def plain_update_steps_per_second(s: BenchSettings, batch_size: int) -> float:
    """The no-framework reference's updates/s (``plain_update``)."""
    return calls_per_second(plain_update(s, batch_size), s.updates, s.repeats, warmup=10)


def flops_per_update(s: BenchSettings, batch_size: int) -> float:
    """FLOPs of one TD3 update (mean over a critic-only and a critic+actor step)."""
    td3 = plain_td3(s)
    batch = plain_rows(batch_size, torch.Generator().manual_seed(0))
    counter = FlopCounterMode(display=False)
    with counter:
        td3.update(*batch)
        td3.update(*batch)
    return counter.get_total_flops() / 2


def matmul_gflops(s: BenchSettings, size: int = 1024) -> float:
    """Dense float32 ``size`` x ``size`` matrix products per second, in GFLOP/s."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    products_per_second = calls_per_second(lambda: a @ b, 20, s.repeats, warmup=3)
    return 2 * size**3 * products_per_second / 1e9


def train_loop_frames_per_second(
    s: BenchSettings, frames_per_batch: int = 1, compile_backend: str | None = None
) -> float:
    """``walker_rl.training.train`` end to end (collect, store, update, log) on normal.

    Timed as a long run would see it: by the clock of its collector batches, from the batch
    that ends ``WARM_FRAMES`` frames after the first update (so start-up, the update-free
    first frames and compiling are left out) to the last (``steady_rate``).
    """
    config = TrainConfig(
        device=s.device,
        total_frames=s.e2e_frames,
        frames_per_batch=frames_per_batch,
        compile=compile_backend is not None,
        compile_backend=compile_backend or DEFAULT_COMPILE_BACKEND,
        threads=torch.get_num_threads(),  # train() sets it: keep the benchmark's
        progress=False,
        agent=s.agent_config(),
        logger=LoggerConfig(backend="none"),
        # SB3's settings: no policy checkpoints, whose scoring rounds would play noise-free
        # episodes inside the window (the default recipe's figure keeps them)
        checkpoint=CheckpointConfig(best_eval_episodes=0),
    )
    return _steady_frames_per_second(config)


def default_updates_per_frame() -> int:
    """Updates per env step of ``python train.py``'s recipe (conf/learner/walker.yaml)."""
    return int(compose_train_config().agent.updates_per_frame)


def default_loop_frames_per_second(s: BenchSettings) -> float:
    """``python train.py``'s own recipe end to end (conf/'s defaults: LAP replay, LayerNorm
    critics, ``default_updates_per_frame()`` updates per frame, compiled losses, checkpoint
    scoring), at the benchmark's sizes, timed as ``train_loop_frames_per_second`` times its
    loop."""
    return _steady_frames_per_second(compose_train_config(default_recipe_overrides(s)))


def default_recipe_overrides(s: BenchSettings) -> list[str]:
    """``python train.py`` overrides that run its recipe at the benchmark's sizes, for
    ``s.e2e_frames`` frames, with the benchmark's threads and nothing logged."""
    return [
        f"total_frames={s.e2e_frames}",
        f"threads={torch.get_num_threads()}",
        f"device={s.device}",
        f"agent.hidden_sizes=[{','.join(map(str, s.hidden_sizes))}]",
        f"agent.batch_size={s.batch_size}",
        "progress=false",
        "logger=none",
    ]


# Frames after the first update that the steady window leaves out: the first updates
# compile (and recompile once or twice as dynamo's guards settle) within them.
WARM_FRAMES = 200


def steady_window_start(agent: AgentConfig, total_frames: int) -> int:
    """The frame at which both loops' clocks start (ours and SB3's): ``WARM_FRAMES`` after
    the first update, or the first update itself in a run too short for that window."""
    warm = agent.first_update_frame + WARM_FRAMES
    return warm if warm < total_frames else agent.first_update_frame


def _steady_frames_per_second(config: TrainConfig) -> float:
    clock: list[tuple[int, float]] = []
    with tempfile.TemporaryDirectory() as run_dir:
        train(config, run_dir, on_batch=lambda frames: clock.append((frames, time.perf_counter())))
    return steady_rate(clock, steady_window_start(config.agent, config.total_frames))


def steady_rate(clock: Sequence[tuple[int, float]], from_frame: int) -> float:
    """Frames/s from the first ``(frames, seconds)`` batch-end reading at or after
    ``from_frame`` to the last."""
    start = next((i for i, (frames, _) in enumerate(clock) if frames >= from_frame), len(clock))
    if start >= len(clock) - 1:
        raise ValueError(
            f"steady_rate: fewer than two batch ends at or after frame {from_frame} "
            f"(the run's last is at {clock[-1][0] if clock else 0})"
        )
    (first_frames, first_seconds), (last_frames, last_seconds) = clock[start], clock[-1]
    return rate(last_frames - first_frames, last_seconds - first_seconds)


def sb3_frames_per_second(s: BenchSettings, updates_per_frame: int = 1) -> float | None:
    """Stable-Baselines3's TD3 with the same settings, ``updates_per_frame`` gradient steps
    after each env step; None when it is not installed.

    Timed from ``steady_window_start`` to the end, the window our loop is timed in.
    """
    try:
        from stable_baselines3 import TD3
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        return None

    class _ClockFrom(BaseCallback):
        """Notes the time at which SB3 has taken ``frame`` steps."""

        def __init__(self, frame: int) -> None:
            super().__init__()
            self.frame, self.started = frame, time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps == self.frame:
                self.started = time.perf_counter()
            return True

    hp = s.agent_config()
    env = gym.make(ENV_ID)
    # the same exploration as our collector: Gaussian noise of std sigma_a on every action
    noise = NormalActionNoise(mean=np.zeros(ACTION_SIZE), sigma=np.full(ACTION_SIZE, hp.sigma_a))
    model = TD3(
        "MlpPolicy",
        env,
        learning_rate=hp.lr,
        buffer_size=ReplayConfig().capacity,
        learning_starts=hp.learning_starts,
        batch_size=hp.batch_size,
        tau=hp.tau,
        gamma=hp.gamma,
        train_freq=1,
        gradient_steps=updates_per_frame,
        action_noise=noise,
        policy_delay=hp.policy_delay,
        target_policy_noise=hp.sigma_t,
        target_noise_clip=hp.noise_clip,
        policy_kwargs={"net_arch": list(hp.hidden_sizes)},
        device=s.device,
        seed=0,
    )
    clock_from = steady_window_start(hp, s.e2e_frames)
    clock = _ClockFrom(clock_from)
    model.learn(total_timesteps=s.e2e_frames, callback=clock)
    seconds = time.perf_counter() - clock.started
    env.close()
    return rate(s.e2e_frames - clock_from, seconds)


TRAIN_SCRIPT = Path(__file__).resolve().parents[2] / "train.py"
SHORT_RUN_KINDS = ("eager", "compiled_cold", "compiled_warm")


def short_run_seconds(s: BenchSettings, cache_dir: str | None) -> float | None:
    """Wall seconds of a whole ``python train.py total_frames=<s.e2e_frames>`` process, the
    default recipe at the benchmark's sizes, start-up and compiling included: what a user
    waits for a short run. ``cache_dir`` is inductor's on-disk cache (``TORCHINDUCTOR_CACHE_DIR``)
    for a compiled run, empty for a first run on a machine and filled by the runs before it;
    None runs eager (``compile=false``). None where ``train.py`` is not beside the package.
    """
    if not TRAIN_SCRIPT.exists():
        return None
    environment = dict(os.environ)
    if cache_dir is not None:
        environment["TORCHINDUCTOR_CACHE_DIR"] = cache_dir
    with tempfile.TemporaryDirectory() as run_dir:
        command = [
            sys.executable,
            str(TRAIN_SCRIPT),
            *default_recipe_overrides(s),
            f"compile={cache_dir is not None}".lower(),
            f"hydra.run.dir={run_dir}/run",
        ]
        start = time.perf_counter()
        done = subprocess.run(command, env=environment, capture_output=True, text=True)
        seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {done.stderr[-1000:]}")
    return seconds


def short_runs(s: BenchSettings) -> dict[str, float | None]:
    """Median wall seconds of ``short_run_seconds`` over ``s.e2e_repeats`` rounds, by kind:
    eager; compiled with an empty inductor cache (a first run); compiled again with the cache
    the cold run left (every later run on that machine). The kinds alternate, so that a slow
    spell hits them all."""
    seconds: dict[str, list[float | None]] = {kind: [] for kind in SHORT_RUN_KINDS}
    for _ in range(s.e2e_repeats):
        with tempfile.TemporaryDirectory() as cache_dir:
            seconds["eager"].append(short_run_seconds(s, None))
            seconds["compiled_cold"].append(short_run_seconds(s, cache_dir))
            seconds["compiled_warm"].append(short_run_seconds(s, cache_dir))
    return {
        kind: None if None in values else statistics.median(values)
        for kind, values in seconds.items()
    }


SAMPLERS_AT_SCALE = ("uniform", "fade", "lap", "fade_lap")  # walker_rl.replay.make_sampler's
PRIORITISED = ("lap", "fade_lap")
TD_SCALE = 2.0  # of the benchmark's TD errors (td_errors)


def td_errors(n: int, generator: torch.Generator) -> torch.Tensor:
    """``n`` heavy-tailed TD errors: ``TD_SCALE`` times Student-t draws, 3 degrees of freedom.

    With LAP's floor of 1 and alpha of 0.4, most priorities are 1 and a few reach 4-10 at
    2e6 items, so the sampler's rejection keeps a realistic share of its candidates.
    """
    normal = torch.randn(n, generator=generator)
    chi2 = torch.randn(n, 3, generator=generator).pow(2).sum(-1)
    return TD_SCALE * normal / (chi2 / 3).sqrt()


def acceptance_rate(sampler: PrioritizedFadeSampler, n: int) -> float:
    """The share of uniform candidates that ``sampler``'s rejection keeps with ``n`` items
    stored: the mean of their weights over the bound they are tested against."""
    ranks = torch.arange(1, n + 1)
    slots = sampler._storage_index(ranks, n, sampler.priority.numel())
    weights, top = sampler.priority[slots].double(), sampler._bound
    if sampler.fade is not None:
        weights = weights * torch.tanh(sampler.fade * (ranks.double() / n) ** 2)
        top *= math.tanh(sampler.fade)
    return float(weights.mean() / top)


def sampler_at_scale(s: BenchSettings) -> dict[str, float]:
    """Each replay sampler on one full storage of ``s.sampler_items``, side by side; its memory.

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
    timed in ``s.sampler_rounds`` rounds of ``s.samples`` calls each, every round in a new
    order (``round_orders``), median over rounds. Also the process's resident memory growth
    when the storage is filled (the prioritised samplers' tables, 4 bytes per slot each, are
    made after it), and the raw bytes of the stored tensors.
    """
    n = s.sampler_items
    rss_before = resident_memory_mb()
    storage = DirectGatherStorage(n)  # the pipeline's storage
    uniform = TensorDictReplayBuffer(storage=storage, sampler=make_sampler("uniform"))
    chunk = 100_000
    generator = torch.Generator().manual_seed(0)
    for first in range(0, n, chunk):
        uniform.extend(random_transitions(min(chunk, n - first), generator))
    rss_after = resident_memory_mb()  # the storage's memory, before any priority table
    raw_mb = sum(t.nbytes for t in storage._storage.values(True, True)) / 1e6
    buffers = {"uniform": uniform}
    for name in SAMPLERS_AT_SCALE[1:]:
        sampler = make_sampler(name, 7.0, n)
        sampler.extend(torch.arange(n))  # the writes it missed, through its own hook
        buffers[name] = TensorDictReplayBuffer(storage=storage, sampler=sampler)
    for name in PRIORITISED:
        buffers[name].update_priority(torch.arange(n), td_errors(n, generator))

    b = s.batch_size
    errors = td_errors(s.samples * b, generator).reshape(s.samples, b)
    calls = {}
    for name, buffer in buffers.items():
        calls[f"{name}_sample"] = partial(buffer.sample, b)
        calls[f"{name}_index"] = partial(buffer.sampler.sample, storage, b)
        if name in PRIORITISED:
            calls[f"{name}_sample_update"] = _sample_and_update(buffer, b, errors)
    times: dict[str, list[float]] = {name: [] for name in calls}
    for name in calls:  # warm-up
        for _ in range(20):
            calls[name]()
    for order in round_orders(list(calls), s.sampler_rounds):
        for name in order:
            call = calls[name]
            start = time.perf_counter()
            for _ in range(s.samples):
                call()
            times[name].append((time.perf_counter() - start) / s.samples * 1e6)
    result: dict[str, float] = {"items": n}
    for name, values in times.items():
        result[f"{name}_us"] = statistics.median(values)
    for name in PRIORITISED:
        result[f"{name}_acceptance"] = acceptance_rate(buffers[name].sampler, n)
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
