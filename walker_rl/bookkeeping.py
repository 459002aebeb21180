"""What a training run does besides learning: the jobs at the end of each episode and run.

``train`` hands every finished episode to ``Bookkeeping.episode_ended``, which does these
jobs in this order, one method each: the ``episodes.csv`` row and its live metrics, the
schedule hook (trigger, schedules -> knobs), the agent's own end-of-episode step (TD3-FORK's
adaptive weight), ``best.pt``'s choice (with ``schedule.walking_sigma_a``, ``walking_lr`` or
``walking_updates_per_frame``, also their caps once the actor walks), the first-300 record,
the actor's Xavier re-initialisation while ``random_init_episodes`` last (after ``best.pt``'s
choice, so ``best.pt`` never holds a freshly drawn actor), ``last.pt``, ``summary.json`` and
the progress bar. ``run_ended`` makes the final save, however the loop ended.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase
from tqdm import tqdm

from walker_rl.agent import TD3Agent
from walker_rl.buffer_dump import save_buffer
from walker_rl.checkpoint import load_checkpoint, save_checkpoint
from walker_rl.config import TrainConfig
from walker_rl.envs import CLIPPED_RETURN, FALL_REWARD, RAW_RETURN, RAW_REWARD
from walker_rl.evaluation import actor_from_checkpoint
from walker_rl.knobs import read_knobs
from walker_rl.loggers import RunLabels, make_logger
from walker_rl.replay import n_step_return_of
from walker_rl.rng import rng_state, training_rng_kept
from walker_rl.run_files import RunFiles
from walker_rl.run_log import (
    SOLVED_RETURN,
    CsvLog,
    EpisodeTracker,
    Summary,
    mean_of_last_returns,
    resident_memory_mb,
    write_summary,
)
from walker_rl.schedules import ScheduleHook
from walker_rl.selection import BestActorSelector
from walker_rl.transforms import MinRewardClip


@dataclass(frozen=True)
class FinishedEpisode:
    raw_return: float
    clipped_return: float
    length: int
    fell: bool
    frames: int  # env steps taken by the end of the episode, its own included


def finished_episodes(batch: TensorDictBase, frames: int) -> list[FinishedEpisode]:
    """The episodes that end inside a collector batch, in order; ``frames`` counts the batch."""
    next_step = batch["next"]
    ends = next_step["done"].reshape(-1).nonzero().reshape(-1).tolist()
    if not ends:
        return []
    raw_returns = next_step[RAW_RETURN].reshape(-1)
    clipped_returns = next_step[CLIPPED_RETURN].reshape(-1)
    lengths = next_step["step_count"].reshape(-1)
    fell = next_step["terminated"].reshape(-1) & (next_step[RAW_REWARD].reshape(-1) <= FALL_REWARD)
    first = frames - batch.numel()
    return [
        FinishedEpisode(
            raw_return=float(raw_returns[i]),
            clipped_return=float(clipped_returns[i]),
            length=int(lengths[i]),
            fell=bool(fell[i]),
            frames=first + i + 1,
        )
        for i in ends
    ]


def parameters_finite(agent: TD3Agent) -> bool:
    return all(bool(torch.isfinite(p).all()) for p in agent.loss.parameters())


class Bookkeeping:
    """The records of one run in ``run_dir``: its logs, checkpoints, summary and progress bar.

    It takes the whole ``TrainConfig`` (typed, not Hydra's mapping): every checkpoint it writes
    records the run's config, from which a resume or ``eval.py`` rebuilds the run.

    ``frames`` is where the run starts (0, or a resumed checkpoint's frame count); a resumed
    run passes its checkpoint as ``resume``, from which ``best.pt``'s selector continues.
    """

    def __init__(
        self,
        cfg: TrainConfig,
        run_dir: Path,
        env: EnvBase,
        agent: TD3Agent,
        clip: MinRewardClip,
        buffer: TensorDictReplayBuffer,
        schedule: ScheduleHook,
        summary: Summary,
        tracker: EpisodeTracker,
        frames: int,
        resume: dict | None = None,
    ) -> None:
        self.cfg, self.run_dir, self.files = cfg, run_dir, RunFiles(run_dir)
        self.agent, self.clip, self.buffer, self.schedule = agent, clip, buffer, schedule
        self.summary, self.tracker = summary, tracker
        self.observation_size = env.observation_spec["observation"].shape[-1]
        self.action_size = env.action_spec.shape[-1]
        self.bytes_per_transition: int | None = None
        self.update_rows: list[dict[str, float]] = []
        self.episode_log = CsvLog(run_dir / "episodes.csv")
        self.selector = BestActorSelector(
            cfg.env.terrain, cfg.checkpoint.best_eval_episodes, run_dir / "evaluations.csv"
        )
        if resume is not None:
            self.resume_selector(resume)
        self.config_dict = asdict(cfg)
        labels = RunLabels(
            cfg.env.terrain, cfg.experiment, cfg.seed, cfg.replay.sampler, cfg.schedule.name
        )
        self.metrics = make_logger(
            cfg.logger.backend, run_dir, agent.METRICS, cfg.wandb, labels, self.config_dict
        )
        self.start = time.perf_counter() - summary.wall_time
        self.progress = tqdm(
            total=cfg.total_frames,
            initial=frames,
            unit="frame",
            disable=not cfg.progress,
            mininterval=1,
        )

    def resume_selector(self, resume: dict) -> None:
        """The selector continues with the rounds and incumbent ``resume`` recorded."""
        state = resume.get("selection")
        best = self.files.best
        if state is None and self.summary.best_episode is not None and best.is_file():
            # a checkpoint written before rounds were recorded: best.pt's actor is the incumbent
            device = next(self.agent.actor.parameters()).device
            incumbent = actor_from_checkpoint(load_checkpoint(best), device)
            state = {"rounds": 0, "incumbent": incumbent.state_dict()}
        if state is not None:
            self.selector.load_state_dict(state, like=self.agent.actor)

    def checkpoint_state(self, frames: int, update_credit: float) -> dict:
        """What ``last.pt`` and ``best.pt`` hold: everything a resume continues from."""
        n_step_return = n_step_return_of(self.buffer)
        return {
            "config": self.config_dict,
            "observation_size": self.observation_size,
            "action_size": self.action_size,
            "agent": self.agent.state_dict(),
            "schedule": self.schedule.state_dict(),
            "knobs": read_knobs(self.agent, self.clip),
            "summary": asdict(self.summary),
            "progress": {
                "frames": frames,
                "update_credit": update_credit,
                "recent_returns": list(self.tracker.last100),
            },
            "selection": self.selector.state_dict(),
            "rng": rng_state(),
            # agent.n_steps > 1: the frames still waiting for their n-step windows
            "n_step_return": None if n_step_return is None else n_step_return.waiting_state(),
        }

    def stored(self, transitions: TensorDictBase) -> None:
        """A collector batch went into the replay buffer."""
        if self.bytes_per_transition is None:
            self.bytes_per_transition = transitions[0].bytes()
        self.progress.update(transitions.numel())

    def updated(self, losses: dict[str, torch.Tensor]) -> None:
        """After each TD3 update: every ``logger.update_every``-th one's losses are kept."""
        if self.agent.num_updates % self.cfg.logger.update_every == 0:
            values = {k: float(v) for k, v in losses.items()}
            self.update_rows.append({"update": self.agent.num_updates, **values})

    def batch_ended(self, frames: int) -> None:
        """The batch's kept updates go to the live metrics, after the batch's episodes (which
        end at earlier frames): W&B drops a row whose step is below one already logged."""
        for row in self.update_rows:
            self.metrics.log_update(row, frames)
        self.update_rows = []

    def episode_ended(self, episode: FinishedEpisode, frames: int, update_credit: float) -> None:
        """Every end-of-episode job, in order; ``frames`` and ``update_credit`` are the loop's."""
        self.summary.episodes += 1
        episode_number = self.summary.episodes
        avg10, avg100 = self.tracker.add(episode.raw_return)
        wall_time = time.perf_counter() - self.start
        self.write_row(episode_number, episode, avg10, avg100, wall_time)
        self.step_schedule(episode_number, episode.clipped_return)
        self.agent.episode_ended(avg100)  # FORK's adaptive weight
        self.summary.record_progress(frames, self.agent.num_updates, wall_time)
        self.choose_best(episode_number, episode.frames, avg10, frames, update_credit)
        self.cap_once_walking(
            episode_number
        )  # walking_training_return: whether best.pt changed or not
        self.note_solved(episode_number, episode.frames, avg10, wall_time)
        self.reinit_actor(
            episode_number
        )  # after best.pt's choice, so best.pt never holds a fresh draw
        self.save_last(episode_number, frames, update_credit)
        write_summary(self.run_dir / "summary.json", self.summary)
        self.show(episode_number, episode.raw_return, avg10)

    def write_row(
        self,
        episode_number: int,
        episode: FinishedEpisode,
        avg10: float,
        avg100: float,
        wall_time: float,
    ) -> None:
        """The ``episodes.csv`` row, with the schedule's values in force during the episode."""
        row = {
            "episode": episode_number,
            "frames": episode.frames,
            "return": episode.raw_return,
            "clipped_return": episode.clipped_return,
            "length": episode.length,
            "fell": episode.fell,
            "avg10": avg10,
            "avg100": avg100,
            "wall_time": wall_time,
            "rss_mb": resident_memory_mb(),
            "buffer_mb": len(self.buffer) * self.bytes_per_transition / 1e6,
            "schedule_t": self.schedule.trigger.t(episode_number - 1),
            **read_knobs(self.agent, self.clip),
        }
        self.episode_log.write(row)
        self.metrics.log_episode(row, episode.frames)

    def step_schedule(self, episode_number: int, clipped_return: float) -> None:
        """The trigger sees the clipped return; the schedules set the next episode's knobs."""
        self.schedule.on_episode_end(episode_number, clipped_return)
        self.summary.trigger_episode = self.schedule.trigger.fired_at

    def choose_best(
        self,
        episode_number: int,
        episode_frames: int,
        avg10: float,
        frames: int,
        update_credit: float,
    ) -> None:
        """At a new best 10-episode average, ``best.pt`` takes this state if the selector keeps
        it (scored by noise-free episodes with ``checkpoint.best_eval_episodes``)."""
        summary = self.summary
        if summary.best_avg10 is None or avg10 > summary.best_avg10:
            summary.best_avg10 = avg10
            with training_rng_kept():  # so scoring leaves training as it was
                kept = self.selector.keep(
                    self.agent.candidate_actor, episode_number, episode_frames, avg10
                )
            if kept:
                summary.best_score, summary.best_episode = self.selector.best_score, episode_number
                self.cap_once_walking(episode_number)  # before the save, so best.pt records the cap
            keep_candidate = self.cfg.checkpoint.keep_candidates
            if not (kept or keep_candidate) or not parameters_finite(self.agent):
                return  # a non-finite state: the next update's check stops the run
            state = self.checkpoint_state(frames, update_credit)
            if self.agent.candidate_average is not None:
                # eval.py plays the actor that was scored (actor_from_checkpoint); the agent's
                # own state keeps the online actor, which a resume continues from
                state["scored_actor"] = self.agent.candidate_actor.state_dict()
            if kept:
                save_checkpoint(self.files.best, state)
            if keep_candidate:
                path = self.files.candidate(episode_number)
                path.parent.mkdir(exist_ok=True)
                save_checkpoint(path, state)

    def cap_once_walking(self, episode_number: int) -> None:
        """With any of ``schedule.walking_ceilings()`` (``walking_sigma_a``, ``walking_lr``,
        ``walking_updates_per_frame``): once a kept actor returned ``walking_return`` or more
        in every episode of its round (its score is the round's worst return), or, with
        ``schedule.walking_training_return``, a training episode among the last 100 returned
        that much, each of those knobs is capped from the next episode on."""
        schedule = self.cfg.schedule
        ceilings = schedule.walking_ceilings()
        if not ceilings or self.summary.walking_episode is not None:
            return
        score = self.selector.best_score
        scored_walking = score is not None and score >= schedule.walking_return
        # the last 100 returns, not this episode's: a resumed run remembers them
        trained_walking = schedule.walking_training_return is not None and (
            max(self.tracker.last100) >= schedule.walking_training_return
        )
        if scored_walking or trained_walking:
            current = read_knobs(self.agent, self.clip)
            for name, ceiling in ceilings.items():
                self.schedule.cap(name, ceiling, current[name])
            self.summary.walking_episode = episode_number

    def note_solved(
        self, episode_number: int, episode_frames: int, avg10: float, wall_time: float
    ) -> None:
        """The first episode whose 10-episode average reaches 300, and when."""
        if self.summary.first_episode_avg10_300 is None and avg10 >= SOLVED_RETURN:
            self.summary.first_episode_avg10_300 = episode_number
            self.summary.frames_to_avg10_300 = episode_frames
            self.summary.seconds_to_avg10_300 = wall_time

    def reinit_actor(self, episode_number: int) -> None:
        """While ``random_init_episodes`` last, the next episode is played by a new actor."""
        if episode_number < self.cfg.agent.random_init_episodes:
            self.agent.reinit_actor()

    def save_last(self, episode_number: int, frames: int, update_credit: float) -> None:
        """``last.pt`` every ``checkpoint.every_episodes`` episodes."""
        if episode_number % self.cfg.checkpoint.every_episodes == 0 and parameters_finite(
            self.agent
        ):
            save_checkpoint(self.files.last, self.checkpoint_state(frames, update_credit))

    def show(self, episode_number: int, raw_return: float, avg10: float) -> None:
        self.progress.set_postfix(
            ep=episode_number,
            ret=f"{raw_return:.0f}",
            avg10=f"{avg10:.0f}",
            fps=f"{self.summary.fps:.0f}",
            refresh=False,
        )

    def run_ended(self, frames: int, update_credit: float) -> None:
        """The final save, however the loop ended: a status still ``running`` means it failed.

        ``last.pt`` (and the buffer dump) are written only from finite weights, so after a NaN
        they keep the last finite ones.
        """
        summary = self.summary
        summary.record_progress(frames, self.agent.num_updates, time.perf_counter() - self.start)
        if summary.status == "running":
            summary.status = "failed"
        self.episode_log.close()
        self.selector.close()
        summary.objective = mean_of_last_returns(
            self.run_dir / "episodes.csv", self.cfg.objective_episodes
        )
        if parameters_finite(self.agent):
            save_checkpoint(self.files.last, self.checkpoint_state(frames, update_credit))
        if self.cfg.checkpoint.save_buffer and parameters_finite(self.agent):
            save_buffer(self.buffer, self.files.buffer, frames)
        write_summary(self.run_dir / "summary.json", summary)
        self.progress.close()
        self.metrics.close()
