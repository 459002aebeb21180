"""Picking a run up again: ``python train.py resume=RUN_DIR [total_frames=N] [total_episodes=N]``.

The run's own checkpoint says how it was configured; on resume only its length (and a few
settings that do not change what is learned) may be given anew. Anything else that differs
is refused before training starts, so a resumed run is always the run it claims to be.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from walker_rl.buffer_dump import refuse_code_in_dumps
from walker_rl.checkpoint import load_checkpoint
from walker_rl.config import ConfigError, TrainConfig, load_train_config

# What may be given anew on resume: the run's length, and settings that leave the algorithm as
# it is (threads and compiling can change float rounding, not what is computed; scoring
# best.pt's candidates leaves training's random draws alone).
MAY_CHANGE = (
    "total_frames",
    "total_episodes",
    "target_avg10",
    "progress",
    "threads",
    "compile",
    "compile_backend",
    "compile_batch_step",
    "checkpoint.every_episodes",
    "checkpoint.save_buffer",
    "checkpoint.best_eval_episodes",
    "logger.update_every",
)


def parse_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """``["a.b=1", "+c=x"]`` -> ``{"a.b": 1, "c": "x"}``, Hydra's own keys and resume dropped."""
    parsed = {}
    for override in overrides:
        key, _, value = override.lstrip("+~").partition("=")
        if key.startswith("hydra.") or key in ("hydra", "resume"):
            continue
        parsed[key] = yaml.safe_load(value) if value else None
    return parsed


def lookup(config: dict[str, Any], key: str) -> Any:
    """``config``'s value at dotted ``key``; ``KeyError`` (the class) where it has none."""
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return KeyError
        node = node[part]
    return node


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
    last = run_dir / "checkpoints" / "last.pt"
    if not last.is_file():
        raise ConfigError(f"resume={run_dir}: no checkpoints/last.pt, nothing to resume")
    state = load_checkpoint(last)
    refuse_code_in_dumps(run_dir / "checkpoints" / "buffer", state["progress"]["frames"])
    saved = state["config"]
    for key, value in parse_overrides(overrides).items():
        if key in MAY_CHANGE:
            assign(saved, key, value)
            continue
        own = lookup(saved, key)
        if own != value:
            raise ConfigError(
                f"resume={run_dir}: {key}={value} differs from the run's own "
                f"{key}={'(none)' if own is KeyError else own}"
                f"; on resume only {', '.join(MAY_CHANGE[:3])} (and run settings) may change"
            )
    saved["resume"] = str(run_dir)
    config = load_train_config(saved)
    frames, episodes = state["progress"]["frames"], state["summary"]["episodes"]
    if frames >= config.total_frames or (
        config.total_episodes is not None and episodes >= config.total_episodes
    ):
        raise ConfigError(
            f"resume={run_dir}: the run already has {frames} frames and {episodes} episodes; "
            "give a larger total_frames or total_episodes to extend it"
        )
    return config, state


def refuse_existing_run(run_dir: str | Path) -> None:
    """A new run never writes over an old one: its directory must not hold a run yet."""
    run_dir = Path(run_dir)
    if (run_dir / "episodes.csv").exists() or (run_dir / "checkpoints" / "last.pt").exists():
        raise ConfigError(
            f"hydra.run.dir={run_dir}: already holds a run; continue it with resume={run_dir} "
            "or choose another directory"
        )
