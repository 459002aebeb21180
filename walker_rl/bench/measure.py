"""The benchmark's settings and timing helpers, and its figures of the parts: the raw env,
the collector, one update (ours, TD3-FORK's, plain PyTorch's) and the arithmetic it needs.

Each timed function runs ``repeats`` times and reports the median, after a warm-up that is
not timed. Network sizes, batch size and settings come from ``BenchSettings``. Whole loops
are timed in ``end_to_end``, the replay samplers at scale in ``samplers``.
"""

from __future__ import annotations

import random
import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import gymnasium as gym
import torch
from tensordict import TensorDict
from torch.utils.flop_counter import FlopCounterMode
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase

from walker_rl.agent import TD3Agent, make_agent
from walker_rl.bench.plain_td3 import PlainTD3
from walker_rl.config import (
    DEFAULT_COMPILE_BACKEND,
    AgentConfig,
)
from walker_rl.envs import ENV_ID, make_env
from walker_rl.networks import BFloat16Linear
from walker_rl.replay import (
    make_replay_buffer,
)
from walker_rl.training import make_collector

OBSERVATION_SIZE, ACTION_SIZE = 24, 4  # BipedalWalker-v3


@dataclass(frozen=True)
class BenchSettings:
    """The sizes and run lengths of every benchmark figure (``QUICK``: tiny ones, for CI)."""

    hidden_sizes: tuple[int, ...] = (400, 300)  # every implementation's networks: the paper's
    batch_size: int = 100  # every update's batch: the paper's starting batch size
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
    # true: LayerNorm in our agent's critics, as python train.py has them (the plain-PyTorch
    # reference and SB3 have none)
    critic_layer_norm: bool = False
    # our agent's products between hidden layers (agent.hidden_matmul_dtype); the plain-PyTorch
    # reference and SB3 run float32 either way
    hidden_matmul_dtype: str = "float32"

    def agent_config(self, kind: str = "td3") -> AgentConfig:
        """The hyperparameters every implementation runs with: ``AgentConfig``'s defaults (the
        paper's initial TD3) at these sizes, with this run's LayerNorm and product dtype
        (``kind="fork"``: TD3-FORK with its default model networks)."""
        return AgentConfig(
            kind=kind,
            hidden_sizes=list(self.hidden_sizes),
            batch_size=self.batch_size,
            critic_layer_norm=self.critic_layer_norm,
            hidden_matmul_dtype=self.hidden_matmul_dtype,
        )


def median_of(repeats: int, run: Callable[[], float]) -> float:
    return statistics.median(run() for _ in range(repeats))


def synchronize() -> None:
    """Waits for the work queued on every GPU (none without CUDA), so that a clock read after
    it counts that work."""
    if torch.cuda.is_initialized():
        for index in range(torch.cuda.device_count()):
            torch.cuda.synchronize(index)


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


def interleaved_rates(
    calls: dict[str, Callable[[], object]], rounds: int, per_round: int
) -> dict[str, list[float]]:
    """Each of ``calls``' calls/s in each of ``rounds`` rounds, ``per_round`` calls a time.

    Every round times every call once, in a new random order (``round_orders``): on a shared
    virtual machine the rate of everything moves by up to 2x within minutes, and the ratios
    taken round by round (``round_ratios``) are what hold still.
    """
    rates: dict[str, list[float]] = {name: [] for name in calls}
    for order in round_orders(list(calls), rounds, keep_first=False):
        for name in order:
            rates[name].append(calls_per_second(calls[name], per_round, 1, warmup=0))
    return rates


def round_ratios(rates: dict[str, list[float]], reference: str) -> dict[str, list[float]]:
    """Each entry of ``interleaved_rates``' answer over ``reference``'s, round by round."""
    return {
        name: [a / b for a, b in zip(values, rates[reference], strict=True)]
        for name, values in rates.items()
    }


def rate(count: int, seconds: float) -> float:
    return count / seconds if seconds > 0 else float("inf")


def env_steps_per_second(settings: BenchSettings, terrain: str = "normal") -> float:
    """Raw Gymnasium steps/s with random actions: the floor any collection pays."""
    env = gym.make(ENV_ID, hardcore=terrain == "hardcore")
    env.reset(seed=0)
    env.action_space.seed(0)

    def run() -> float:
        start = time.perf_counter()
        for _ in range(settings.env_steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        return rate(settings.env_steps, time.perf_counter() - start)

    result = median_of(settings.repeats, run)
    env.close()
    return result


def bench_agent(
    settings: BenchSettings,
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
        settings.agent_config(kind),
        device=settings.device,
        compile_losses=compile_backend is not None,
        compile_backend=compile_backend or DEFAULT_COMPILE_BACKEND,
    )


def collector_frames_per_second(settings: BenchSettings, frames_per_batch: int = 1) -> float:
    """The pipeline's collection alone: TorchRL ``Collector`` with the noisy actor."""
    env = make_env("normal", seed=0)
    agent = bench_agent(settings, env)

    def run() -> float:
        collector = make_collector(env, agent, frames_per_batch, settings.collector_frames)
        start = time.perf_counter()
        frames = sum(batch.numel() for batch in collector)
        seconds = time.perf_counter() - start
        collector.shutdown()
        return rate(frames, seconds)

    return median_of(settings.repeats, run)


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
    settings: BenchSettings,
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
    agent = bench_agent(settings, compile_backend=compile_backend, kind=kind)
    buffer = filled_buffer(sampler, settings.device)
    if prepare is not None:
        prepare(agent, buffer)
    return lambda: agent.update(buffer.sample(batch_size))


def update_steps_per_second(
    settings: BenchSettings,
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
        pipeline_update(settings, batch_size, sampler, compile_backend, kind=kind),
        settings.updates,
        settings.repeats,
        warmup=20 if compile_backend else 10,  # compiling happens in the warm-up, untimed
    )


def plain_td3(settings: BenchSettings) -> PlainTD3:
    """``PlainTD3`` with the same networks and hyperparameters as ``bench_agent``."""
    agent_config = settings.agent_config()
    return PlainTD3(
        OBSERVATION_SIZE,
        ACTION_SIZE,
        agent_config.hidden_sizes,
        lr=agent_config.lr,
        gamma=agent_config.gamma,
        tau=agent_config.tau,
        policy_noise=agent_config.sigma_t,
        noise_clip=agent_config.noise_clip,
        policy_delay=agent_config.policy_delay,
        device=settings.device,
    )


def plain_rows(
    batch_size: int, generator: torch.Generator, device: str | torch.device = "cpu"
) -> list[torch.Tensor]:
    """``random_transitions`` as ``PlainTD3.update``'s five arguments (terminated as floats),
    on ``device``."""
    data = random_transitions(batch_size, generator).to(device)
    return [
        data["observation"],
        data["action"],
        data["next", "reward"],
        data["next", "observation"],
        data["next", "terminated"].float(),
    ]


def plain_update(
    settings: BenchSettings,
    batch_size: int,
    make_step: Callable[[PlainTD3], Callable[..., object]] | None = None,
) -> Callable[[], object]:
    """One no-framework update: ``PlainTD3.update`` on rows indexed from a flat store.

    ``make_step(td3)``, if given, returns what to call on the rows instead of ``td3.update``.
    """
    td3 = plain_td3(settings)
    step = td3.update if make_step is None else make_step(td3)
    store = plain_rows(20_000, torch.Generator().manual_seed(0), settings.device)

    def update() -> object:
        index = torch.randint(0, 20_000, (batch_size,), device=settings.device)
        return step(*[column[index] for column in store])

    return update


def plain_update_steps_per_second(settings: BenchSettings, batch_size: int) -> float:
    """The no-framework reference's updates/s (``plain_update``)."""
    return calls_per_second(
        plain_update(settings, batch_size), settings.updates, settings.repeats, warmup=10
    )


def flops_per_update(settings: BenchSettings, batch_size: int) -> float:
    """FLOPs of one TD3 update (mean over a critic-only and a critic+actor step)."""
    td3 = plain_td3(settings)
    batch = plain_rows(batch_size, torch.Generator().manual_seed(0), settings.device)
    counter = FlopCounterMode(display=False)
    with counter:
        td3.update(*batch)
        td3.update(*batch)
    return counter.get_total_flops() / 2


def matmul_gflops(settings: BenchSettings, size: int = 1024) -> float:
    """Dense float32 ``size`` x ``size`` matrix products per second, in GFLOP/s."""
    a, b = (torch.randn(size, size, device=settings.device) for _ in range(2))
    products_per_second = calls_per_second(lambda: a @ b, 20, settings.repeats, warmup=3)
    return 2 * size**3 * products_per_second / 1e9


def hidden_product_us(settings: BenchSettings, dtype: str) -> float:
    """Microseconds of one forward and backward pass of the product between the hidden
    layers (the first ``settings.hidden_sizes`` to the second, at ``settings.batch_size``
    rows) in ``dtype``: ``nn.Linear`` for float32, ``BFloat16Linear`` for bfloat16."""
    width_in, width_out = settings.hidden_sizes[0], settings.hidden_sizes[1]
    layer_class = BFloat16Linear if dtype == "bfloat16" else torch.nn.Linear
    layer = layer_class(width_in, width_out, device=settings.device)
    inputs = torch.randn(settings.batch_size, width_in, device=settings.device, requires_grad=True)

    def forward_backward() -> None:
        layer(inputs).sum().backward()

    return 1e6 / calls_per_second(forward_backward, 200, settings.repeats, warmup=20)
