"""End-to-end figures: training loops timed frame for frame, and whole short runs.

``train_loop_frames_per_second`` and ``default_loop_frames_per_second`` time
``walker_rl.training.train`` by its collector batches, ``sb3_frames_per_second`` Stable-Baselines3's
TD3 with the same settings, both from ``steady_window_start``; ``short_runs`` times whole
``python train.py`` processes, start-up and compiling included.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from walker_rl.bench.measure import ACTION_SIZE, BenchSettings, rate
from walker_rl.compose import compose_train_config
from walker_rl.config import (
    DEFAULT_COMPILE_BACKEND,
    AgentConfig,
    CheckpointConfig,
    LoggerConfig,
    ReplayConfig,
    TrainConfig,
)
from walker_rl.envs import ENV_ID
from walker_rl.training import train


def train_loop_frames_per_second(
    settings: BenchSettings, frames_per_batch: int = 1, compile_backend: str | None = None
) -> float:
    """``walker_rl.training.train`` end to end (collect, store, update, log) on normal.

    Timed as a long run would see it: by the clock of its collector batches, from the batch
    that ends ``WARM_FRAMES`` frames after the first update (so start-up, the update-free
    first frames and compiling are left out) to the last (``steady_rate``).
    """
    config = TrainConfig(
        device=settings.device,
        total_frames=settings.e2e_frames,
        frames_per_batch=frames_per_batch,
        compile=compile_backend is not None,
        compile_backend=compile_backend or DEFAULT_COMPILE_BACKEND,
        threads=torch.get_num_threads(),  # train() sets it: keep the benchmark's
        progress=False,
        agent=settings.agent_config(),
        logger=LoggerConfig(backend="none"),
        # SB3's settings: no policy checkpoints, whose scoring rounds would play noise-free
        # episodes inside the window (the default recipe's figure keeps them)
        checkpoint=CheckpointConfig(best_eval_episodes=0),
    )
    return _steady_frames_per_second(config)


def default_updates_per_frame() -> int:
    """Updates per env step of ``python train.py``'s recipe (conf/learner/walker.yaml)."""
    return int(compose_train_config().agent.updates_per_frame)


def default_loop_frames_per_second(
    settings: BenchSettings, agent: str = "td3", hidden_matmul_dtype: str | None = None
) -> float:
    """``python train.py``'s own recipe end to end (conf/'s defaults: LAP replay, LayerNorm
    critics, ``default_updates_per_frame()`` updates per frame, compiled losses, checkpoint
    scoring), at the benchmark's sizes, timed as ``train_loop_frames_per_second`` times its
    loop; ``agent="fork"`` runs ``python train.py agent=fork``, the same recipe with
    TD3-FORK's losses, and ``hidden_matmul_dtype`` sets ``agent.hidden_matmul_dtype``
    (None: the default's)."""
    # compile_min_frames=0: the benchmark's few frames stand for a long run's steady loop,
    # which compiles (a run as short as the benchmark's runs eager: short_runs below)
    overrides = [*default_recipe_overrides(settings), f"agent={agent}", "compile_min_frames=0"]
    if hidden_matmul_dtype is not None:
        overrides.append(f"agent.hidden_matmul_dtype={hidden_matmul_dtype}")
    return _steady_frames_per_second(compose_train_config(overrides))


def default_recipe_overrides(settings: BenchSettings) -> list[str]:
    """``python train.py`` overrides that run its recipe at the benchmark's sizes, for
    ``settings.e2e_frames`` frames, with the benchmark's threads and nothing logged."""
    return [
        f"total_frames={settings.e2e_frames}",
        f"threads={torch.get_num_threads()}",
        f"device={settings.device}",
        f"agent.hidden_sizes=[{','.join(map(str, settings.hidden_sizes))}]",
        f"agent.batch_size={settings.batch_size}",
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


def sb3_frames_per_second(settings: BenchSettings, updates_per_frame: int = 1) -> float | None:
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

    agent_config = settings.agent_config()
    env = gym.make(ENV_ID)
    # the same exploration as our collector: Gaussian noise of std sigma_a on every action
    noise = NormalActionNoise(
        mean=np.zeros(ACTION_SIZE), sigma=np.full(ACTION_SIZE, agent_config.sigma_a)
    )
    model = TD3(
        "MlpPolicy",
        env,
        learning_rate=agent_config.lr,
        buffer_size=ReplayConfig().capacity,
        learning_starts=agent_config.learning_starts,
        batch_size=agent_config.batch_size,
        tau=agent_config.tau,
        gamma=agent_config.gamma,
        train_freq=1,
        gradient_steps=updates_per_frame,
        action_noise=noise,
        policy_delay=agent_config.policy_delay,
        target_policy_noise=agent_config.sigma_t,
        target_noise_clip=agent_config.noise_clip,
        policy_kwargs={"net_arch": list(agent_config.hidden_sizes)},
        device=settings.device,
        seed=0,
    )
    clock_from = steady_window_start(agent_config, settings.e2e_frames)
    clock = _ClockFrom(clock_from)
    model.learn(total_timesteps=settings.e2e_frames, callback=clock)
    seconds = time.perf_counter() - clock.started
    env.close()
    return rate(settings.e2e_frames - clock_from, seconds)


TRAIN_SCRIPT = Path(__file__).resolve().parents[2] / "train.py"
# what each kind of short run adds to the default recipe's overrides
SHORT_RUN_OVERRIDES = {
    "eager": ["compile=false"],
    # python train.py as it is: at fewer frames than compile_min_frames it runs eager
    "default": [],
    # compiled whatever its length: a machine's first run (empty inductor cache), a later one
    "compiled_cold": ["compile_min_frames=0"],
    "compiled_warm": ["compile_min_frames=0"],
}
SHORT_RUN_KINDS = tuple(SHORT_RUN_OVERRIDES)


def short_run_seconds(settings: BenchSettings, kind: str, cache_dir: str) -> float | None:
    """Wall seconds of a whole ``python train.py total_frames=<settings.e2e_frames>`` process,
    the default recipe at the benchmark's sizes with ``SHORT_RUN_OVERRIDES[kind]``, start-up and
    compiling included: what a user waits for a short run. ``cache_dir`` is inductor's
    on-disk cache (``TORCHINDUCTOR_CACHE_DIR``), empty for a machine's first compiled run and
    filled by the runs before it. None where ``train.py`` is not beside the package.
    """
    if not TRAIN_SCRIPT.exists():
        return None
    environment = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache_dir}
    with tempfile.TemporaryDirectory() as run_dir:
        command = [
            sys.executable,
            str(TRAIN_SCRIPT),
            *default_recipe_overrides(settings),
            *SHORT_RUN_OVERRIDES[kind],
            f"hydra.run.dir={run_dir}/run",
        ]
        start = time.perf_counter()
        done = subprocess.run(command, env=environment, capture_output=True, text=True)
        seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {done.stderr[-1000:]}")
    return seconds


def short_runs(settings: BenchSettings) -> dict[str, float | None]:
    """Median wall seconds of ``short_run_seconds`` over ``settings.e2e_repeats`` rounds, by
    kind, in turn so that a slow spell hits them all: eager; ``python train.py`` as it is, on
    an empty inductor cache (a machine's first run); compiled on an empty cache; compiled again
    on the cache that run filled (every later run on that machine)."""
    seconds: dict[str, list[float | None]] = {kind: [] for kind in SHORT_RUN_KINDS}
    for _ in range(settings.e2e_repeats):
        with tempfile.TemporaryDirectory() as first, tempfile.TemporaryDirectory() as compiled:
            caches = {
                "eager": first,
                "default": first,
                "compiled_cold": compiled,
                "compiled_warm": compiled,
            }
            for kind in SHORT_RUN_KINDS:
                seconds[kind].append(short_run_seconds(settings, kind, caches[kind]))
    return {
        kind: None if None in values else statistics.median(values)
        for kind, values in seconds.items()
    }
