"""The training loop: collect, store, update, and the end-of-episode hooks.

Read top to bottom, ``train`` is the whole algorithm: a TorchRL ``Collector`` steps the env
with the noisy actor, each batch goes into the replay buffer, TD3 updates follow (one per
env step by default), and every finished episode is logged, fed to the schedule trigger,
re-initialises the actor while ``random_init_episodes`` last, and may write checkpoints.
"""

from __future__ import annotations

import random
import shutil
import signal
import threading
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from tqdm import tqdm

from walker_rl.agent import TD3Agent
from walker_rl.checkpoint import save_checkpoint
from walker_rl.config import TrainConfig, resolve_device
from walker_rl.envs import (
    CLIPPED_RETURN,
    FALL_REWARD,
    RAW_RETURN,
    RAW_REWARD,
    episode_seeder,
    make_env,
    reward_clip_of,
)
from walker_rl.knobs import make_knobs, read_knobs
from walker_rl.loggers import make_logger
from walker_rl.networks import xavier_reinit_
from walker_rl.replay import is_prioritized, make_replay_buffer
from walker_rl.run_log import (
    SOLVED_RETURN,
    CsvLog,
    EpisodeTracker,
    Summary,
    mean_of_last_returns,
    resident_memory_mb,
    truncate_csv,
    write_summary,
)
from walker_rl.schedules import build_schedule_hook
from walker_rl.selection import BestActorSelector

# What TD3 needs from a transition; the rest of a collector batch is not stored.
STORED_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)


@dataclass(frozen=True)
class FinishedEpisode:
    raw_return: float
    clipped_return: float
    length: int
    fell: bool
    frame: int  # index of the episode's last step within the collector batch


def finished_episodes(batch: TensorDictBase) -> list[FinishedEpisode]:
    """The episodes that end inside a collector batch, in order."""
    nxt = batch["next"]
    ends = nxt["done"].reshape(-1).nonzero().reshape(-1).tolist()
    if not ends:
        return []
    raw_returns = nxt[RAW_RETURN].reshape(-1)
    clipped_returns = nxt[CLIPPED_RETURN].reshape(-1)
    lengths = nxt["step_count"].reshape(-1)
    fell = nxt["terminated"].reshape(-1) & (nxt[RAW_REWARD].reshape(-1) <= FALL_REWARD)
    return [
        FinishedEpisode(
            raw_return=float(raw_returns[i]),
            clipped_return=float(clipped_returns[i]),
            length=int(lengths[i]),
            fell=bool(fell[i]),
            frame=i,
        )
        for i in ends
    ]


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _should_stop(cfg: TrainConfig, frames: int, episodes: int, tracker: EpisodeTracker) -> bool:
    if frames >= cfg.total_frames:
        return True
    if cfg.total_episodes is not None and episodes >= cfg.total_episodes:
        return True
    return cfg.target_avg10 is not None and tracker.avg10 >= cfg.target_avg10


class NonFiniteError(RuntimeError):
    """A loss or Q estimate became NaN or infinite; the message says where."""


def check_finite(losses: dict[str, torch.Tensor], episode: int, frame: int) -> None:
    for name, value in losses.items():
        if not bool(torch.isfinite(value).all()):
            raise NonFiniteError(
                f"non-finite {name}={float(value):g} at episode {episode}, frame {frame}; "
                "checkpoints keep the last finite weights (try a smaller agent.lr)"
            )


def parameters_finite(agent: TD3Agent) -> bool:
    return all(bool(torch.isfinite(p).all()) for p in agent.loss.parameters())


def rng_state() -> dict:
    """Python, NumPy and torch RNG states as plain data (safe to save and load)."""
    version, internal, gauss = random.getstate()
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return {
        "python": [version, list(internal), gauss],
        "numpy": [name, torch.from_numpy(keys.astype(np.int64)), pos, has_gauss, cached],
        "torch": torch.get_rng_state(),
    }


def set_rng_state(state: dict) -> None:
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    torch.set_rng_state(state["torch"])


@contextmanager
def training_rng_kept() -> Iterator[None]:
    """Whatever runs inside draws from the global RNGs without changing training's draws."""
    state = rng_state()
    try:
        yield
    finally:
        set_rng_state(state)


class StopRequest:
    """SIGINT/SIGTERM ask the loop to stop after the current collector batch.

    A second SIGINT also skips the batch's remaining updates (their credit is checkpointed,
    so a resume still makes them). Neither raises, so no Ctrl-C cuts the final saving short,
    and none lands inside torch or tensordict mid-call, where it can leave modules half
    swapped and turn into another error.
    """

    def __init__(self) -> None:
        self.signal: str | None = None
        self.now = False
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame) -> None:
        if self.signal is not None and signum == signal.SIGINT:
            self.now = True
        else:
            self.signal = signal.Signals(signum).name

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def train(cfg: TrainConfig, run_dir: str | Path, resume: dict | None = None) -> Summary:
    """Trains TD3 as ``cfg`` says, writing everything into ``run_dir``; returns the summary.

    ``resume`` is a checkpoint of this run (``checkpoints/last.pt``): training continues
    where it stopped, appending to the logs.
    """
    run_dir = Path(run_dir)
    checkpoints = run_dir / "checkpoints"
    checkpoints.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.threads)
    seed_everything(cfg.seed)
    device = resolve_device(cfg.device)

    env = make_env(cfg.env.terrain, seed=cfg.seed, min_reward=cfg.env.min_reward, device="cpu")
    clip = reward_clip_of(env)
    observation_size = env.observation_spec["observation"].shape[-1]
    agent = TD3Agent(
        observation_size,
        env.action_spec,
        cfg.agent,
        device=device,
        compile=cfg.compile,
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
    )
    prioritized = is_prioritized(buffer)
    knobs = make_knobs(agent, clip)
    schedule = build_schedule_hook(cfg.schedule, read_knobs(agent, clip), knobs)
    tracker = EpisodeTracker()
    summary = Summary()
    frames, update_credit = 0, 0.0
    bytes_per_transition: int | None = None

    if resume is None:
        if cfg.agent.random_init_episodes > 0:
            xavier_reinit_(agent.actor)
    else:
        agent.load_state_dict(resume["agent"])
        schedule.load_state_dict(resume["schedule"])
        for name, value in resume["knobs"].items():
            knobs[name](value)
        summary = Summary(**resume["summary"])
        summary.status = "running"
        tracker.extend(resume["progress"]["recent_returns"])
        frames = resume["progress"]["frames"]
        update_credit = resume["progress"]["update_credit"]
        # the next reset starts the episode the uninterrupted run would have played next
        episode_seeder(env).episodes = summary.episodes + 1
        truncate_csv(run_dir / "episodes.csv", "episode", summary.episodes)
        truncate_csv(run_dir / "updates.csv", "frames", frames)
        truncate_csv(run_dir / "evaluations.csv", "episode", summary.episodes)
        load_buffer(buffer, checkpoints / "buffer", frames)

    collector = Collector(
        env,
        agent.exploration_policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=-1,
        env_device="cpu",
        policy_device=device,
        storing_device=device,
        auto_register_policy_transforms=False,  # the actor needs no env transform
    )
    if resume is not None:
        set_rng_state(resume["rng"])

    episode_log = CsvLog(run_dir / "episodes.csv")
    selector = BestActorSelector(
        cfg.env.terrain,
        cfg.checkpoint.best_eval_episodes,
        run_dir / "evaluations.csv",
        best_score=summary.best_score,
    )
    config_dict = asdict(cfg)
    metrics = make_logger(cfg.logger.backend, run_dir, cfg.wandb, config_dict)

    def checkpoint_state() -> dict:
        return {
            "config": config_dict,
            "observation_size": observation_size,
            "action_size": env.action_spec.shape[-1],
            "agent": agent.state_dict(),
            "schedule": schedule.state_dict(),
            "knobs": read_knobs(agent, clip),
            "summary": asdict(summary),
            "progress": {
                "frames": frames,
                "update_credit": update_credit,
                "recent_returns": list(tracker.last100),
            },
            "rng": rng_state(),
        }

    start = time.perf_counter() - summary.wall_time
    progress = tqdm(
        total=cfg.total_frames,
        initial=frames,
        unit="frame",
        disable=not cfg.progress,
        mininterval=1,
    )
    with StopRequest() as stop:
        try:
            for batch in collector:
                transitions = batch.select(*STORED_KEYS)
                buffer.extend(transitions)
                if bytes_per_transition is None:
                    bytes_per_transition = transitions[0].bytes()
                frames += batch.numel()
                progress.update(batch.numel())

                update_rows = []
                if len(buffer) >= max(cfg.agent.learning_starts, agent.batch_size):
                    update_credit += batch.numel() * cfg.agent.updates_per_frame
                    while update_credit >= 1.0 and not stop.now:
                        update_credit -= 1.0
                        sample = buffer.sample(agent.batch_size)
                        losses = agent.update(sample)
                        if prioritized:
                            buffer.update_priority(sample["index"], sample["td_error"])
                        check_finite(losses, summary.episodes + 1, frames)
                        if agent.num_updates % cfg.logger.update_every == 0:
                            values = {k: float(v) for k, v in losses.items()}
                            update_rows.append({"update": agent.num_updates, **values})

                for episode in finished_episodes(batch):
                    summary.episodes += 1
                    n = summary.episodes
                    episode_frames = frames - batch.numel() + episode.frame + 1
                    avg10, avg100 = tracker.add(episode.raw_return)
                    wall_time = time.perf_counter() - start
                    row = {
                        "episode": n,
                        "frames": episode_frames,
                        "return": episode.raw_return,
                        "clipped_return": episode.clipped_return,
                        "length": episode.length,
                        "fell": episode.fell,
                        "avg10": avg10,
                        "avg100": avg100,
                        "wall_time": wall_time,
                        "rss_mb": resident_memory_mb(),
                        "buffer_mb": len(buffer) * bytes_per_transition / 1e6,
                        "schedule_t": schedule.trigger.t(n - 1),
                        **read_knobs(agent, clip),
                    }
                    episode_log.write(row)
                    metrics.log_episode(row, episode_frames)
                    schedule.on_episode_end(n, episode.clipped_return)
                    summary.trigger_episode = schedule.trigger.fired_at

                    summary.record_progress(frames, agent.num_updates, wall_time)
                    if summary.best_avg10 is None or avg10 > summary.best_avg10:
                        summary.best_avg10 = avg10
                        with training_rng_kept():  # so scoring leaves training as it was
                            kept = selector.keep(agent.actor, n, episode_frames, avg10)
                        if kept:
                            summary.best_score, summary.best_episode = selector.best_score, n
                            save_checkpoint(checkpoints / "best.pt", checkpoint_state())
                    if summary.first_episode_avg10_300 is None and avg10 >= SOLVED_RETURN:
                        summary.first_episode_avg10_300 = n
                        summary.frames_to_avg10_300 = episode_frames
                        summary.seconds_to_avg10_300 = wall_time
                    # after best.pt's choice, so best.pt never holds a freshly drawn actor
                    if n < cfg.agent.random_init_episodes:
                        xavier_reinit_(agent.actor)
                    if n % cfg.checkpoint.every_episodes == 0:
                        save_checkpoint(checkpoints / "last.pt", checkpoint_state())
                    write_summary(run_dir / "summary.json", summary)
                    progress.set_postfix(
                        ep=n,
                        ret=f"{episode.raw_return:.0f}",
                        avg10=f"{avg10:.0f}",
                        fps=f"{summary.fps:.0f}",
                        refresh=False,
                    )

                # after the batch's episodes, which end at earlier frames: W&B drops a row
                # whose step is below one already logged
                for row in update_rows:
                    metrics.log_update(row, frames)
                if stop.signal is not None:
                    summary.status = "interrupted"
                    break
                if _should_stop(cfg, frames, summary.episodes, tracker):
                    summary.status = "finished"
                    break
        finally:
            summary.record_progress(frames, agent.num_updates, time.perf_counter() - start)
            if summary.status == "running":
                summary.status = "failed"
            episode_log.close()
            selector.close()
            summary.objective = mean_of_last_returns(
                run_dir / "episodes.csv", cfg.objective_episodes
            )
            if parameters_finite(agent):  # otherwise last.pt keeps the last finite weights
                save_checkpoint(checkpoints / "last.pt", checkpoint_state())
            if cfg.checkpoint.save_buffer and parameters_finite(agent):
                save_buffer(buffer, checkpoints / "buffer", frames)
            write_summary(run_dir / "summary.json", summary)
            progress.close()
            metrics.close()
            collector.shutdown()
    return summary


def save_buffer(buffer, path: Path, frames: int) -> None:
    """Dumps the replay buffer beside the checkpoints, replacing the old dump only when done.

    The dump records the frame count of the ``last.pt`` written with it in ``frames.txt``,
    written last (so a dump without it is incomplete), and a resume never pairs a checkpoint
    with a buffer from another moment. A crash at any step leaves each complete dump in one of
    ``path``, ``.NAME.tmp`` (written, not yet moved) or ``.NAME.old`` (replaced, not yet
    removed); ``load_buffer`` looks in all three.
    """
    tmp, old = (path.with_name(f".{path.name}.{suffix}") for suffix in ("tmp", "old"))

    def remove(dump: Path) -> None:
        # frames.txt first, so that a dump removed halfway never looks complete
        (dump / "frames.txt").unlink(missing_ok=True)
        shutil.rmtree(dump, ignore_errors=True)

    remove(tmp)
    buffer.dumps(tmp)
    stamp = tmp / ".frames.txt.tmp"
    stamp.write_text(str(frames))
    stamp.replace(tmp / "frames.txt")
    # last.pt already records these frames, so an older dump can no longer be resumed from;
    # and a leftover .old (an earlier save cut short) would block the rename below
    remove(old)
    if path.exists():
        path.rename(old)
    tmp.rename(path)
    remove(old)


def load_buffer(buffer, path: Path, frames: int) -> Path | None:
    """Loads the dump written with the checkpoint at ``frames``; returns where it was found.

    Besides ``path`` it looks where ``save_buffer`` leaves a dump when cut short
    (``.NAME.tmp``, ``.NAME.old``). Only a complete dump (one with ``frames.txt``) of exactly
    ``frames`` is loaded; with none, the buffer stays empty and a warning says why.
    """
    saved_at: dict[Path, str] = {}
    for dump in (path, *(path.with_name(f".{path.name}.{s}") for s in ("tmp", "old"))):
        try:
            saved_at[dump] = (dump / "frames.txt").read_text().strip()
        except OSError:
            continue
    for dump, saved in saved_at.items():
        if saved != str(frames):
            continue
        try:
            buffer.loads(dump)
        except Exception as error:
            buffer.empty()
            warnings.warn(
                f"{dump}: cannot load this replay buffer dump ({type(error).__name__}: {error})",
                stacklevel=2,
            )
            continue
        return dump
    if str(frames) in saved_at.values():
        return None  # the failed loads warned already
    if not saved_at:
        warnings.warn(
            f"{path} holds no replay buffer dump (the run was saved without "
            "checkpoint.save_buffer=true); starting with an empty replay buffer",
            stacklevel=2,
        )
    else:
        warnings.warn(
            f"{path} was saved at frame {', '.join(sorted(set(saved_at.values())))}, the "
            f"checkpoint at frame {frames}; starting with an empty replay buffer",
            stacklevel=2,
        )
    return None
