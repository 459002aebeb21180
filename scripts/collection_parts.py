"""Where a collected frame's time goes: each layer of the pipeline's collection, timed alone.

    python scripts/collection_parts.py [--frames 3000] [--rounds 5] [--threads 1]
    python scripts/collection_parts.py --quick   # smoke test: 20 frames, one round

Layers, inner to outer: the gymnasium env as ``make_env`` builds it (``SeedEachEpisode``: a
new Box2D world per episode); TorchRL's ``GymWrapper`` around it (``step_and_maybe_reset``);
the whole ``make_env`` env, with its transforms (raw-reward copy, ``MinRewardClip``,
``RewardSum``, ``StepCounter``); the actor network on an observation tensor; the actor
``TensorDictModule`` on a one-frame TensorDict; the exploration policy (actor +
``AdditiveGaussianModule``); and TorchRL's ``Collector`` with that policy at 10 frames per
batch, as ``train.py`` collects. All in one process, in rounds (each in a new random order
after the first); the table gives each layer's median time per frame and what it adds to
the layer it wraps.

The env layers step with random actions, the ``Collector`` with its untrained policy's, so
their episodes end at other times (a new world costs about 3 ms per episode); and the env
and policy layers draw or copy their inputs (``action_spec.rand()``, ``clone(False)``),
which the ``Collector`` does not. So "the Collector's own work", the difference between
these unlike runs, is approximate.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from functools import partial
from typing import Literal

import gymnasium as gym
import torch

from walker_rl.bench import SMOKE_TEST
from walker_rl.bench.measure import BenchSettings, bench_agent, round_orders
from walker_rl.envs import ENV_ID, SeedEachEpisode, make_env
from walker_rl.training import make_collector

FRAMES_PER_BATCH = 10  # train.py's default
Run = Callable[[], None]  # steps through the frames of one round


def gym_steps(frames: int) -> Run:
    """``frames`` random-action steps of the gymnasium env, reset when an episode ends."""
    env = SeedEachEpisode(partial(gym.make, ENV_ID), base_seed=0)
    env.reset(seed=0)
    env.action_space.seed(0)

    def run() -> None:
        for _ in range(frames):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()

    return run


def torchrl_steps(frames: int, transforms: bool) -> Run:
    """``frames`` random-action ``step_and_maybe_reset`` calls of ``make_env``'s env.

    Without ``transforms``, of the ``GymWrapper`` inside it.
    """
    env = make_env("normal", seed=0)
    env = env if transforms else env.base_env
    frame = env.reset()

    def run() -> None:
        nonlocal frame
        for _ in range(frames):
            frame.set("action", env.action_spec.rand())
            _, frame = env.step_and_maybe_reset(frame)

    return run


def policy_calls(frames: int, what: Literal["network", "actor", "policy"]) -> Run:
    """``frames`` calls, without gradients, of the actor's network on an observation tensor,
    of the actor ``TensorDictModule``, or of the exploration policy, on a one-frame TensorDict.
    """
    env = make_env("normal", seed=0)
    agent = bench_agent(BenchSettings(), env)
    frame = env.reset()
    network, observation = agent.actor.module, frame["observation"]
    policy = agent.actor if what == "actor" else agent.exploration_policy

    @torch.no_grad()
    def run() -> None:
        for _ in range(frames):
            if what == "network":
                network(observation)
            else:
                policy(frame.clone(False))

    return run


def collector_batches(frames: int) -> Run:
    """``frames`` frames of the pipeline's ``Collector``, in batches of ``FRAMES_PER_BATCH``."""
    env = make_env("normal", seed=0)
    collector = make_collector(env, bench_agent(BenchSettings(), env), FRAMES_PER_BATCH)
    batches = iter(collector)

    def run() -> None:
        for _ in range(frames // FRAMES_PER_BATCH):
            next(batches)

    return run


GYM = "gymnasium env (SeedEachEpisode)"
WRAPPER = "TorchRL GymWrapper"
ENV = "make_env's env (GymWrapper + transforms)"
NETWORK = "actor network on a tensor"
ACTOR = "actor TensorDictModule"
POLICY = "exploration policy (actor + AdditiveGaussianModule)"
COLLECTOR = f"Collector, {FRAMES_PER_BATCH} frames per batch"
LAYERS: dict[str, tuple[str | None, Callable[[int], Run]]] = {  # (what it wraps, builder)
    GYM: (None, gym_steps),
    WRAPPER: (GYM, partial(torchrl_steps, transforms=False)),
    ENV: (WRAPPER, partial(torchrl_steps, transforms=True)),
    NETWORK: (None, partial(policy_calls, what="network")),
    ACTOR: (NETWORK, partial(policy_calls, what="actor")),
    POLICY: (ACTOR, partial(policy_calls, what="policy")),
    COLLECTOR: (None, collector_batches),
}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=3000, help="frames per layer per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--quick", action="store_true", help="a smoke test: 20 frames, one round; not a measurement"
    )
    args = parser.parse_args()
    if args.quick:
        args.frames, args.rounds = 2 * FRAMES_PER_BATCH, 1
        print(SMOKE_TEST)
    if args.frames < FRAMES_PER_BATCH or args.frames % FRAMES_PER_BATCH:
        parser.error(f"--frames={args.frames}: must be a positive multiple of {FRAMES_PER_BATCH}")
    torch.set_num_threads(args.threads)
    runs = {name: build(args.frames) for name, (_, build) in LAYERS.items()}
    for run in runs.values():
        run()  # warm-up: first episodes, lazy set-up
    times: dict[str, list[float]] = {name: [] for name in LAYERS}
    for names in round_orders(list(LAYERS), args.rounds):
        for name in names:
            start = time.perf_counter()
            runs[name]()
            times[name].append((time.perf_counter() - start) / args.frames * 1e3)
    ms = {name: statistics.median(values) for name, values in times.items()}
    print(f"| per frame, {args.threads} thread | ms | adds to what it wraps (ms) |")
    print("|---|---|---|")
    for name, (wraps, _) in LAYERS.items():
        added = f"{ms[name] - ms[wraps]:+.3f}" if wraps else ""
        print(f"| {name} | {ms[name]:.3f} | {added} |")
    own = ms[COLLECTOR] - ms[ENV] - ms[POLICY]
    print(f"| the Collector's own work (Collector - env - policy), approximate | {own:.3f} | |")
    if args.quick:
        print(SMOKE_TEST)


if __name__ == "__main__":
    main()
