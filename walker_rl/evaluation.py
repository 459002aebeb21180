"""Scoring a trained actor: deterministic episodes, their statistics, and recorded videos."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict.nn import TensorDictModule

from walker_rl.checkpoint import CheckpointError, load_checkpoint
from walker_rl.config import EPISODE_TIME_LIMIT, AgentConfig, EvalConfig, WandbConfig
from walker_rl.config_loading import from_mapping
from walker_rl.devices import resolve_device, resolve_hidden_matmul_dtype
from walker_rl.envs import FALL_REWARD, make_gym_env
from walker_rl.networks import make_actor
from walker_rl.run_files import RunFiles
from walker_rl.run_log import SOLVED_RETURN, SOLVED_WINDOW, write_json_atomic


@dataclass(frozen=True)
class EpisodeResult:
    seed: int
    episode_return: float
    length: int
    fell: bool


def resolve_checkpoint(path: str | Path) -> Path:
    """A ``.pt`` file as is; a run directory gives its ``checkpoints/best.pt``."""
    path = Path(path)
    if path.is_dir():
        best = RunFiles(path).best
        if not best.is_file():
            raise CheckpointError(f"checkpoint {path}: a directory without checkpoints/best.pt")
        return best
    return path


def run_name_of(checkpoint: Path) -> str:
    """The name of the run a checkpoint belongs to: the folder above its ``checkpoints/``
    (``RUN/checkpoints/best.pt``, ``RUN/checkpoints/candidates/episode_42.pt``), else the
    folder it lies in."""
    for folder in checkpoint.parents:
        if folder.name == "checkpoints":
            return folder.parent.resolve().name
    return checkpoint.parent.resolve().name


def agent_config_of(state: dict[str, Any]) -> AgentConfig:
    """The agent config a checkpoint records, typed and checked; keys older than the
    checkpoint take their defaults. A record that is not such a config: ``CheckpointError``."""
    try:
        return from_mapping(AgentConfig, state["config"]["agent"], "agent.")
    except (KeyError, TypeError, ValueError) as error:  # ConfigError is a ValueError
        raise CheckpointError(f"checkpoint does not hold a usable actor ({error})") from None


def hidden_matmul_dtype_of(state: dict[str, Any], device: str | torch.device) -> str:
    """The checkpoint's ``agent.hidden_matmul_dtype`` as it runs on ``device`` (``auto``
    resolved here, as training resolves it)."""
    return resolve_hidden_matmul_dtype(agent_config_of(state).hidden_matmul_dtype, device)


def actor_from_checkpoint(
    state: dict[str, Any], device: str | torch.device = "cpu"
) -> TensorDictModule:
    """Rebuilds the actor from what the checkpoint records: sizes, layers and weights.

    The weights are the ones ``best.pt``'s selector scored (``"scored_actor"``, written with
    ``agent.candidate_average_frames``) where the checkpoint has them, else the online actor's.
    """
    agent = agent_config_of(state)
    try:
        actor = make_actor(
            state["observation_size"],
            state["action_size"],
            agent.hidden_sizes,
            device=device,
            layer_norm=agent.actor_layer_norm,
            hidden_matmul_dtype=resolve_hidden_matmul_dtype(agent.hidden_matmul_dtype, device),
        )
        weights = state.get("scored_actor")
        if weights is None:
            prefix = "actor_network_params."  # TD3Loss holds the online actor's weights
            weights = {
                key[len(prefix) :]: value
                for key, value in state["agent"]["loss"].items()
                if key.startswith(prefix)
            }
        actor.load_state_dict(weights)
    except (KeyError, RuntimeError, TypeError, ValueError) as error:
        raise CheckpointError(f"checkpoint does not hold a usable actor ({error})") from None
    return actor.eval()


@torch.no_grad()
def run_episodes(
    actor: TensorDictModule,
    terrain: str,
    seeds: Sequence[int],
    record: int = 0,
    keep_playing: Callable[[list[EpisodeResult]], bool] | None = None,
    max_steps: int = EPISODE_TIME_LIMIT,
) -> tuple[list[EpisodeResult], list[list[np.ndarray]]]:
    """One episode per seed, acting without noise; RGB frames of the first ``record`` ones.

    Episode ``i`` is the episode ``make_env`` plays after ``reset(seed=seeds[i])``, ended
    after ``max_steps`` steps at most. With ``keep_playing``, no further episode is played
    once it returns False for the results so far.
    The actor's network steps the gymnasium env directly: no TensorDict per step, about
    8x the steps per second of TorchRL's ``env.rollout`` here, and the same episodes.
    """
    policy = actor.module
    device = next(policy.parameters()).device
    results: list[EpisodeResult] = []
    videos: list[list[np.ndarray]] = []
    plain = make_gym_env(terrain)
    rendering = make_gym_env(terrain, render=True) if record else None
    for i, seed in enumerate(seeds):
        recording = i < record
        env = rendering if recording else plain
        observation, _ = env.reset(seed=int(seed))
        frames: list[np.ndarray] = []  # one per step, after it
        episode_return, length = 0.0, 0
        while True:
            action = policy(torch.as_tensor(observation, device=device)).cpu().numpy()
            observation, reward, terminated, truncated, _ = env.step(action)
            episode_return += float(reward)
            length += 1
            if recording:
                # not TorchRL's VideoRecorder: it needs a TorchRL env and torchcodec for mp4
                frames.append(env.render())
            if terminated or truncated or length >= max_steps:
                break
        results.append(
            EpisodeResult(
                seed=int(seed),
                episode_return=episode_return,
                length=length,
                fell=bool(terminated) and float(reward) <= FALL_REWARD,
            )
        )
        if recording:
            videos.append(frames)
        if keep_playing is not None and not keep_playing(results):
            break
    plain.close()
    if rendering is not None:
        rendering.close()
    return results, videos


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Mean, std, min, max return, mean length, fractions reaching 300 and falling, solved."""
    returns = np.array([r.episode_return for r in results], dtype=np.float64)
    windows = (
        np.convolve(returns, np.ones(SOLVED_WINDOW) / SOLVED_WINDOW, mode="valid")
        if len(returns) >= SOLVED_WINDOW
        else np.array([])
    )
    return {
        "episodes": len(results),
        "mean_return": float(returns.mean()),
        "std_return": float(returns.std()),
        "min_return": float(returns.min()),
        "max_return": float(returns.max()),
        "mean_length": float(np.mean([r.length for r in results])),
        "fraction_300": float(np.mean(returns >= SOLVED_RETURN)),
        "fraction_fell": float(np.mean([r.fell for r in results])),
        "best_100_episode_average": float(windows.max()) if windows.size else None,
        # Gym's "solved": an average >= 300 over 100 consecutive episodes
        "solved": bool(windows.size and windows.max() >= SOLVED_RETURN),
        "per_episode": [asdict(r) for r in results],
    }


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: int = 50) -> Path:
    """Writes RGB frames to ``path``; the suffix (``.mp4`` or ``.gif``) picks the format."""
    import imageio.v2 as imageio

    path = Path(path)
    if path.suffix == ".gif":
        imageio.mimsave(path, list(frames), duration=1000 / fps, loop=0)
    else:
        with imageio.get_writer(path, fps=fps, macro_block_size=1) as writer:
            for frame in frames:
                writer.append_data(frame)
    return path


def format_table(summary: dict[str, Any]) -> str:
    rows = [(k, v) for k, v in summary.items() if k != "per_episode"]
    width = max(len(k) for k, _ in rows)
    lines = []
    for key, value in rows:
        shown = f"{value:.2f}" if isinstance(value, float) and math.isfinite(value) else value
        lines.append(f"{key:<{width}}  {shown}")
    return "\n".join(lines)


def evaluate(config: EvalConfig, output_dir: str | Path) -> dict[str, Any]:
    """What ``eval.py`` does: score the checkpoint, print a table, write ``eval.json``."""
    torch.set_num_threads(config.threads)
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    checkpoint = resolve_checkpoint(config.checkpoint)
    device = resolve_device(config.device)
    state = load_checkpoint(checkpoint, map_location=device)
    try:
        actor = actor_from_checkpoint(state, device)
        trained_on = state["config"]["env"]["terrain"]
    except CheckpointError as error:
        raise CheckpointError(f"{checkpoint}: {error}") from None
    except (KeyError, TypeError) as error:
        raise CheckpointError(f"{checkpoint}: no terrain recorded ({error!r})") from None
    terrain = config.env or trained_on
    seeds = [config.seed + i for i in range(config.episodes)]
    record = min(config.video_episodes, config.episodes) if config.video else 0
    results, videos = run_episodes(actor, terrain, seeds, record=record, max_steps=config.max_steps)
    summary = {
        "checkpoint": str(checkpoint),
        "trained_on": trained_on,
        "terrain": terrain,
        "seeds": [seeds[0], seeds[-1]],
        "max_steps": config.max_steps,
        "hidden_matmul_dtype": hidden_matmul_dtype_of(state, device),
        **summarize(results),
    }
    summary["videos"] = [
        str(
            write_video(
                frames, output_dir / f"episode_{seeds[i]}.{config.video_format}", config.video_fps
            )
        )
        for i, frames in enumerate(videos)
    ]
    write_json_atomic(output_dir / "eval.json", summary)
    if config.wandb:
        _log_to_wandb(summary, output_dir, config)
    print(f"{checkpoint} on {terrain}, seeds {seeds[0]}..{seeds[-1]}")
    print(format_table({k: v for k, v in summary.items() if k not in ("seeds", "videos")}))
    print(f"wrote {output_dir / 'eval.json'}")
    return summary


def _log_to_wandb(summary: dict[str, Any], output_dir: Path, config: EvalConfig) -> None:
    from walker_rl.loggers import WandbLogger

    run = WandbLogger(
        output_dir,
        {"eval": asdict(config)},
        mode=None,
        project=WandbConfig().project,
        entity=None,
        name=f"eval-{run_name_of(Path(summary['checkpoint']))}",
        group="eval",
        tags=["eval", summary["terrain"]],
    )
    numbers = {k: v for k, v in summary.items() if isinstance(v, (int, float))}
    run.log_eval(numbers, summary["videos"])
    run.close()
