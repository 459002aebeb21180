"""The training loop: collect, store, update, and the end-of-episode hooks.

Read top to bottom, ``train`` is the whole algorithm: a TorchRL ``Collector`` steps the env
with the noisy actor, each batch goes into the replay buffer, TD3 updates follow
(``agent.updates_per_frame`` per env step), and every finished episode goes to ``Bookkeeping``
(``walker_rl.bookkeeping``): it is logged, fed to the schedule trigger, may replace
``best.pt``, re-initialises the actor while ``random_init_episodes`` last, and may write
checkpoints.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import torch
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase, TransformedEnv

from walker_rl.agent import TD3Agent, make_agent
from walker_rl.bookkeeping import Bookkeeping, finished_episodes
from walker_rl.buffer_dump import load_buffer
from walker_rl.compiling import compile_or_fall_back
from walker_rl.config import EPISODE_TIME_LIMIT, TrainConfig
from walker_rl.devices import resolve_device
from walker_rl.envs import RAW_REWARD, episode_seeder, make_env, reward_clip_of
from walker_rl.knobs import Knob, make_knobs, read_knobs
from walker_rl.replay import is_prioritized, make_replay_buffer, n_step_return_of
from walker_rl.rng import seed_everything, set_rng_state
from walker_rl.run_files import RunFiles
from walker_rl.run_log import EpisodeTracker, Progress, Summary, progress_of, truncate_csv
from walker_rl.schedules import ScheduleHook, build_schedule_hook
from walker_rl.stopping import StopRequest

# What TD3 needs from a transition; the rest of a collector batch is not stored.
STORED_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)


class NonFiniteError(RuntimeError):
    """A loss or Q estimate became NaN or infinite; the message says where."""


def check_finite(losses: dict[str, torch.Tensor], episode: int, frame: int) -> None:
    for name, value in losses.items():
        if not bool(torch.isfinite(value).all()):
            raise NonFiniteError(
                f"non-finite {name}={float(value):g} at episode {episode}, frame {frame}; "
                "checkpoints keep the last finite weights (try a smaller agent.lr)"
            )


def make_collector(
    env: EnvBase, agent: TD3Agent, frames_per_batch: int, total_frames: int = -1
) -> Collector:
    """TorchRL's single-process ``Collector`` stepping ``env`` (on the CPU) with ``agent``'s
    noisy actor, its batches on the agent's device; ``total_frames=-1`` never ends by itself.
    One process on purpose: the schedules' sigma_a and the Xavier re-initialisation reach the
    collecting policy by sharing its objects (docs/benchmarks.md has why not asynchronous)."""
    return Collector(
        env,
        agent.exploration_policy,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        env_device="cpu",
        policy_device=agent.device,
        storing_device=agent.device,
        auto_register_policy_transforms=False,  # the actor needs no env transform
    )


def planned_frames(cfg: TrainConfig, frames: int = 0, episodes: int = 0) -> int:
    """The most frames a run that has played ``frames`` in ``episodes`` episodes has left:
    ``total_frames``, or ``total_episodes`` at the env's longest episode if that ends first."""
    left = cfg.total_frames - frames
    if cfg.total_episodes is not None:
        left = min(left, (cfg.total_episodes - episodes) * EPISODE_TIME_LIMIT)
    return max(left, 0)


def _record_dtype(summary: Summary, dtype: str) -> None:
    """Notes in ``summary`` what ``agent.hidden_matmul_dtype`` runs as here, and says so on
    stderr where a resumed run ran it otherwise (``auto`` on another machine)."""
    if summary.hidden_matmul_dtype not in (None, dtype):
        print(
            f"note: agent.hidden_matmul_dtype: this run ran {summary.hidden_matmul_dtype} "
            f"products so far and runs {dtype} here from now on",
            file=sys.stderr,
        )
    summary.hidden_matmul_dtype = dtype


def _compiles(cfg: TrainConfig, frames: int, episodes: int) -> bool:
    """``compile``, unless the run has too few frames left to win the compiling back."""
    if not cfg.compile:
        return False
    left = planned_frames(cfg, frames, episodes)
    if left < cfg.compile_min_frames:
        print(
            f"note: compile=true: at most {left:,} frames to run, fewer than "
            f"compile_min_frames={cfg.compile_min_frames}: running eager "
            "(compile_min_frames=0 compiles any run)",
            file=sys.stderr,
        )
        return False
    return compile_or_fall_back(cfg.compile_backend)


def _restore(
    resume: dict,
    progress: Progress,
    run_dir: Path,
    env: TransformedEnv,
    agent: TD3Agent,
    schedule: ScheduleHook,
    knobs: dict[str, Knob],
    buffer: TensorDictReplayBuffer,
) -> tuple[Summary, EpisodeTracker, int, float]:
    """Puts a run back where its checkpoint left it; returns its summary, tracker, frames and
    update credit (``progress`` is ``progress_of(resume)``). Log rows written after the
    checkpoint are dropped (they are written again)."""
    agent.load_state_dict(resume["agent"])
    schedule.load_state_dict(resume["schedule"])
    for name, value in resume["knobs"].items():
        knobs[name](value)
    summary = Summary(**resume["summary"])
    summary.status = "running"
    tracker, frames = progress.tracker, progress.frames
    # the next reset starts the episode the uninterrupted run would have played next
    episode_seeder(env).episodes = summary.episodes + 1
    truncate_csv(run_dir / "episodes.csv", "episode", summary.episodes)
    truncate_csv(run_dir / "updates.csv", "frames", frames)
    truncate_csv(run_dir / "evaluations.csv", "episode", summary.episodes)
    load_buffer(buffer, RunFiles(run_dir).buffer, frames)
    n_step_return = n_step_return_of(buffer)
    if n_step_return is not None:
        n_step_return.load_waiting_state(resume["n_step_return"])
    return summary, tracker, frames, resume["progress"]["update_credit"]


def train(
    cfg: TrainConfig,
    run_dir: str | Path,
    resume: dict | None = None,
    on_batch: Callable[[int], None] | None = None,
) -> Summary:
    """Trains TD3 (TD3-FORK with ``agent.kind=fork``) as ``cfg`` says, writing everything into
    ``run_dir``; returns the summary.

    ``resume`` is a checkpoint of this run (``checkpoints/last.pt``): training continues
    where it stopped, appending to the logs. ``on_batch``, if given, is called with the
    run's frame count after each collector batch and its updates (the benchmark times the
    loop with it).
    """
    run_dir = Path(run_dir)
    RunFiles(run_dir).checkpoints.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.threads)
    progress = Progress(0, 0, EpisodeTracker()) if resume is None else progress_of(resume)
    compile_losses = _compiles(cfg, progress.frames, progress.episodes)
    seed_everything(cfg.seed)
    device = resolve_device(cfg.device)

    env = make_env(cfg.env.terrain, seed=cfg.seed, min_reward=cfg.env.min_reward, device="cpu")
    clip = reward_clip_of(env)
    agent = make_agent(
        env.observation_spec["observation"].shape[-1],
        env.action_spec,
        cfg.agent,
        device=device,
        compile_losses=compile_losses,
        compile_backend=cfg.compile_backend,
        compile_batch_step=cfg.compile_batch_step,
    )
    buffer = make_replay_buffer(
        cfg.replay.capacity,
        cfg.replay.sampler,
        cfg.replay.fade,
        device,
        priority_alpha=cfg.replay.priority_alpha,
        priority_floor=cfg.replay.priority_floor,
        n_steps=cfg.agent.n_steps,
        gamma=cfg.agent.gamma,
        reclip_from=clip if cfg.replay.reclip_rewards else None,
    )
    stored_keys = STORED_KEYS + ((("next", RAW_REWARD),) if cfg.replay.reclip_rewards else ())
    prioritized = is_prioritized(buffer)
    knobs = make_knobs(agent, clip)
    schedule = build_schedule_hook(cfg.schedule, read_knobs(agent, clip), knobs)
    if resume is None:
        summary, tracker, frames, update_credit = Summary(), EpisodeTracker(), 0, 0.0
        schedule.apply_before_trigger()
        if cfg.agent.random_init_episodes > 0:
            agent.reinit_actor()
    else:
        summary, tracker, frames, update_credit = _restore(
            resume, progress, run_dir, env, agent, schedule, knobs, buffer
        )

    _record_dtype(summary, agent.hidden_matmul_dtype)
    collector = make_collector(env, agent, cfg.frames_per_batch)
    if resume is not None:
        set_rng_state(resume["rng"])
    bookkeeping = Bookkeeping(
        cfg, run_dir, env, agent, clip, buffer, schedule, summary, tracker, frames, resume
    )

    with StopRequest() as stop:
        try:
            for batch in collector:
                transitions = batch.select(*stored_keys)
                buffer.extend(transitions)
                frames += batch.numel()
                bookkeeping.stored(transitions)

                if len(buffer) >= cfg.agent.first_update_frame_at(agent.batch_size):
                    update_credit += batch.numel() * agent.updates_per_frame
                    while update_credit >= 1.0 and not stop.now:
                        update_credit -= 1.0
                        sample = buffer.sample(agent.batch_size)
                        losses = agent.update(sample)
                        check_finite(losses, summary.episodes + 1, frames)
                        if prioritized:
                            buffer.update_priority(sample["index"], sample["td_error"])
                        bookkeeping.updated(losses)

                for episode in finished_episodes(batch, frames):
                    bookkeeping.episode_ended(episode, frames, update_credit)
                bookkeeping.batch_ended(frames)
                if on_batch is not None:
                    on_batch(frames)
                if stop.signal is not None:
                    summary.status = "interrupted"
                    break
                if (
                    cfg.budget_spent(frames, summary.episodes)
                    or cfg.target_reached(tracker.avg10)
                    or cfg.trigger_stops(schedule.trigger.fired_at)
                ):
                    summary.status = "finished"
                    break
        finally:
            bookkeeping.run_ended(frames, update_credit)
            collector.shutdown()
    return summary
