"""Where a collected frame's time goes: each layer of the pipeline's collection, timed alone.

    python scripts/collection_parts.py [--frames 3000] [--rounds 5] [--threads 1]

Layers, inner to outer, each with random actions where it steps the env: the gymnasium env
as ``make_env`` builds it (``SeedEachEpisode``: a new Box2D world per episode); TorchRL's
``GymWrapper`` around it (``step_and_maybe_reset``); the whole ``make_env`` env, with its
transforms (raw-reward copy, ``MinRewardClip``, ``RewardSum``, ``StepCounter``); the actor
network on an observation tensor; the actor ``TensorDictModule`` on a one-frame TensorDict;
the exploration policy (actor + ``AdditiveGaussianModule``); and TorchRL's ``Collector``
with that policy at 10 frames per batch, as ``train.py`` collects. All in one process, in
rounds (each in a new random order after the first); the table gives each layer's median
time per frame and what it adds to the layer it wraps.
"""

from __future__ import annotations

import argparse
import random
import statistics
import time
from collections.abc import Callable
from functools import partial

import gymnasium as gym
import torch
from torchrl.collectors import Collector

from walker_rl.bench.measure import BenchSettings, bench_agent
from walker_rl.envs import ENV_ID, SeedEachEpisode, make_env

FRAMES_PER_BATCH = 10  # train.py's default


def gym_steps(frames: int) -> Callable[[], None]:
    env = SeedEachEpisode(partial(gym.make, ENV_ID), base_seed=0)
    env.reset(seed=0)
    env.action_space.seed(0)

    def run() -> None:
        for _ in range(frames):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()

    return run


def torchrl_steps(frames: int, transforms: bool) -> Callable[[], None]:
    env = make_env("normal", seed=0)
    env = env if transforms else env.base_env
    state = [env.reset()]

    def run() -> None:
        for _ in range(frames):
            frame = state[0]
            frame.set("action", env.action_spec.rand())
            _, state[0] = env.step_and_maybe_reset(frame)

    return run


def policy_calls(frames: int, what: str) -> Callable[[], None]:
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


def collector_frames(frames: int) -> Callable[[], None]:
    env = make_env("normal", seed=0)
    agent = bench_agent(BenchSettings(), env)
    collector = Collector(
        env,
        agent.exploration_policy,
        frames_per_batch=FRAMES_PER_BATCH,
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
    batches = iter(collector)

    def run() -> None:
        for _ in range(frames // FRAMES_PER_BATCH):
            next(batches)

    return run


LAYERS = {  # name: (what it wraps, or None; how to build it)
    "gymnasium env (SeedEachEpisode)": (None, gym_steps),
    "TorchRL GymWrapper": (
        "gymnasium env (SeedEachEpisode)",
        partial(torchrl_steps, transforms=False),
    ),
    "make_env: GymWrapper + transforms": (
        "TorchRL GymWrapper",
        partial(torchrl_steps, transforms=True),
    ),
    "actor network on a tensor": (None, partial(policy_calls, what="network")),
    "actor TensorDictModule": ("actor network on a tensor", partial(policy_calls, what="actor")),
    "exploration policy (actor + AdditiveGaussianModule)": (
        "actor TensorDictModule",
        partial(policy_calls, what="policy"),
    ),
    f"Collector, {FRAMES_PER_BATCH} frames per batch": (None, collector_frames),
}
ENV, POLICY = (
    "make_env: GymWrapper + transforms",
    "exploration policy (actor + AdditiveGaussianModule)",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000, help="frames per layer per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    runs = {name: build(args.frames) for name, (_, build) in LAYERS.items()}
    for run in runs.values():
        run()  # warm-up: first episodes, lazy set-up
    times: dict[str, list[float]] = {name: [] for name in LAYERS}
    order = random.Random(0)
    for round_number in range(args.rounds):
        names = list(LAYERS)
        if round_number > 0:
            order.shuffle(names)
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
    collector_name = f"Collector, {FRAMES_PER_BATCH} frames per batch"
    own = ms[collector_name] - ms[ENV] - ms[POLICY]
    print(f"| the Collector's own work (Collector - env - policy) | {own:.3f} | |")


if __name__ == "__main__":
    main()
