"""Picking a run up again: ``python train.py resume=RUN_DIR [total_frames=N] [total_episodes=N]``.

The run's own checkpoint says how it was configured; on resume only its length (and a few
settings that do not change what is learned) may be given anew. Anything else that differs
is refused before training starts, so a resumed run is always the run it claims to be.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser

from walker_rl.buffer_dump import refuse_code_in_dumps
from walker_rl.checkpoint import load_checkpoint
from walker_rl.config import ConfigError, TrainConfig
from walker_rl.config_loading import load_train_config
from walker_rl.rng import cuda_rng_mismatch
from walker_rl.run_files import RunFiles
from walker_rl.run_log import progress_of

# What may be given anew on resume: the run's length, and settings that leave the algorithm as
# it is (threads and compiling can change float rounding, not what is computed; scoring
# best.pt's candidates leaves training's random draws alone, and changes training only where
# the schedule caps values once best.pt walks, where resume_run refuses it).
MAY_CHANGE = (
    "total_frames",
    "total_episodes",
    "target_avg10",
    "stop_at_trigger",
    "progress",
    "threads",
    "compile",
    "compile_backend",
    "compile_batch_step",
    "compile_min_frames",
    "checkpoint.every_episodes",
    "checkpoint.save_buffer",
    "checkpoint.best_eval_episodes",
    "logger.update_every",
)
SCORING_KEY = "checkpoint.best_eval_episodes"


def parse_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """``["a.b=1", "+c=x"]`` -> ``{"a.b": 1, "c": "x"}``, Hydra's own keys and resume dropped.

    Values are read as Hydra reads them (``3e-4`` is a float, ``null`` is None).

    Examples:
        >>> parse_overrides(["agent.lr=3e-4", "+c=x", "hydra.run.dir=out", "resume=out"])
        {'agent.lr': 0.0003, 'c': 'x'}
    """
    parsed = {}
    for override in OverridesParser.create().parse_overrides(list(overrides)):
        key = override.key_or_group
        if key.startswith("hydra.") or key in ("hydra", "resume"):
            continue
        parsed[key] = None if override.is_delete() else override.value()
    return parsed


def lookup(config: dict[str, Any], key: str) -> Any:
    """``config``'s value at dotted ``key``; ``KeyError`` (the class) where it has none."""
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return KeyError
        node = node[part]
    return node


def own_value(config: dict[str, Any], key: str) -> Any:
    """The run's value at ``key``; for a key added since the run, the default it ran with."""
    value = lookup(config, key)
    return lookup(asdict(TrainConfig()), key) if value is KeyError else value


def assign(config: dict[str, Any], key: str, value: Any) -> None:
    """Sets dotted ``key`` of ``config`` (its parents must exist) to ``value``."""
    *parents, leaf = key.split(".")
    node = config
    for part in parents:
        node = node[part]
    node[leaf] = value


def resume_run(run_dir: str | Path, overrides: Sequence[str]) -> tuple[TrainConfig, dict]:
    """The config and checkpoint to continue ``run_dir`` with; bad input -> one-line error."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"resume={run_dir}: no such run directory")
    last = RunFiles(run_dir).last
    if not last.is_file():
        raise ConfigError(f"resume={run_dir}: no checkpoints/last.pt, nothing to resume")
    state = load_checkpoint(last)
    mismatch = cuda_rng_mismatch(state.get("rng", {}))
    if mismatch is not None:
        raise ConfigError(f"resume={run_dir}: {mismatch}")
    refuse_code_in_dumps(RunFiles(run_dir).buffer, state["progress"]["frames"])
    saved = state["config"]
    scoring_change = None
    for key, value in parse_overrides(overrides).items():
        own = own_value(saved, key)
        if key in MAY_CHANGE:
            if key == SCORING_KEY and value != own:
                scoring_change = f"{key}={value} differs from the run's own {key}={own}"
            assign(saved, key, value)
            continue
        if isinstance(own, dict):
            raise ConfigError(
                f"resume={run_dir}: {key}={value}: a config group cannot be chosen on resume; "
                "the run keeps its own"
            )
        if own != value:
            raise ConfigError(
                f"resume={run_dir}: {key}={value} differs from the run's own "
                f"{key}={'(none)' if own is KeyError else own}"
                f"; on resume only {', '.join(MAY_CHANGE[:3])} (and run settings) may change"
            )
    saved["resume"] = str(run_dir)
    config = load_train_config(saved)
    if scoring_change and config.schedule.walking_ceilings():
        raise ConfigError(
            f"resume={run_dir}: {scoring_change}; its schedule caps "
            f"{', '.join(config.schedule.walking_ceilings())} once best.pt walks, so the "
            "scoring decides what is learned"
        )
    progress = progress_of(state)
    frames, episodes = progress.frames, progress.episodes
    if config.budget_spent(frames, episodes):
        raise ConfigError(
            f"resume={run_dir}: the run already has {frames} frames and {episodes} episodes; "
            "give a larger total_frames or total_episodes to extend it"
        )
    tracker = progress.tracker
    if config.target_reached(tracker.avg10):
        raise ConfigError(
            f"resume={run_dir}: the run's 10-episode average {tracker.avg10:.1f} has reached "
            f"target_avg10={config.target_avg10:g}; give target_avg10=null or a higher value "
            "to extend it"
        )
    fired_at = state["schedule"]["fired_at"]
    if config.trigger_stops(fired_at):
        raise ConfigError(
            f"resume={run_dir}: the run's schedules were triggered at episode {fired_at} and "
            "stop_at_trigger=true stops it there; give stop_at_trigger=false to extend it"
        )
    return config, state


def holds_run(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds a run already: its log or its checkpoint."""
    files = (Path(run_dir) / "episodes.csv", RunFiles(Path(run_dir)).last)
    return any(file.exists() or file.is_symlink() for file in files)


def existing_run_error(run_dir: str | Path) -> str:
    return (
        f"hydra.run.dir={run_dir}: already holds a run; continue it with resume={run_dir} "
        "or choose another directory"
    )


def refuse_existing_run(run_dir: str | Path) -> None:
    """A new run never writes over an old one: its directory must not hold a run yet.

    ``walker_rl.cli.output_dir_error`` refuses the same before Hydra starts, from the command
    line as typed; this check sees the directory Hydra resolved (a default or interpolated
    ``hydra.run.dir``, which the command line does not show).
    """
    if holds_run(run_dir):
        raise ConfigError(existing_run_error(run_dir))
