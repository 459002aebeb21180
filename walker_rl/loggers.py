"""Where a run's live metrics go: ``updates.csv``, nowhere, Weights & Biases or TensorBoard.

Every backend takes the same calls from the training loop: ``log_episode`` with one
``episodes.csv`` row, ``log_update`` with losses and Q estimates, at the run's frame count.
Metric names are namespaced: ``train/``, ``schedule/``, ``time/``, ``loss/``. W&B and
TensorBoard go through TorchRL's loggers (``torchrl.record.loggers``); ``updates.csv`` is ours.
"""

from __future__ import annotations

import csv
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from torchrl.record.loggers import TensorboardLogger as TorchRLTensorboardLogger
from torchrl.record.loggers import WandbLogger as TorchRLWandbLogger

from walker_rl.config import LOGGERS, SCHEDULED_PARAMS, WandbConfig

SCHEDULE_KEYS = ("schedule_t", *SCHEDULED_PARAMS)


class MetricLogger(Protocol):
    def log_episode(self, row: dict[str, Any], frames: int) -> None: ...
    def log_update(self, metrics: dict[str, float], frames: int) -> None: ...
    def close(self) -> None: ...


class NullLogger:
    """``logger=none``: live metrics go nowhere (the run's own files are still written)."""

    def log_episode(self, row: dict[str, Any], frames: int) -> None:
        return

    def log_update(self, metrics: dict[str, float], frames: int) -> None:
        return

    def close(self) -> None:
        return


# Ours, not TorchRL's CSVLogger: that writes one headerless step,value file per metric, not
# updates.csv's one row per update under named columns.
class CsvLogger(NullLogger):
    """``logger=csv``: losses and Q estimates as rows of ``updates.csv``, flushed as written.

    ``metrics`` are the columns after ``frames`` and ``update``: the agent's ``METRICS``.
    """

    def __init__(self, path: Path, metrics: Sequence[str]) -> None:
        self.path = path
        self.fields = ["frames", "update", *metrics]
        self._file = None
        self._writer: csv.DictWriter | None = None

    def log_update(self, metrics: dict[str, float], frames: int) -> None:
        row = {"frames": frames, **metrics}
        if self._writer is None:
            new = not self.path.exists()
            self._file = open(self.path, "a", newline="")  # noqa: SIM115 - kept open on purpose
            self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")
            if new:
                self._writer.writeheader()
        self._writer.writerow(row)
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def episode_metrics(row: dict[str, Any]) -> dict[str, float]:
    """One ``episodes.csv`` row as namespaced metrics."""
    metrics = {
        f"train/{key}": float(row[key])
        for key in ("episode", "return", "clipped_return", "length", "fell", "avg10", "avg100")
    }
    metrics.update({f"schedule/{key}": float(row[key]) for key in SCHEDULE_KEYS})
    metrics["time/wall_time"] = float(row["wall_time"])
    metrics["time/fps"] = float(row["frames"]) / max(float(row["wall_time"]), 1e-9)
    return metrics


def update_metrics(metrics: dict[str, float]) -> dict[str, float]:
    """Losses and Q estimates of one update as namespaced metrics."""
    return {f"loss/{key}": value for key, value in metrics.items()}


class WandbLogger:
    """``logger=wandb``: the resolved config, every episode and sampled updates to W&B.

    TorchRL's ``WandbLogger`` runs ``wandb.init`` and logs; this adds what it lacks: offline
    logging without a W&B login (no ``WANDB_API_KEY``, no netrc entry), saying how to upload
    later with ``wandb sync``, and a W&B failure at any point only warns: training goes on,
    and the run's own files are untouched.
    """

    def __init__(
        self,
        run_dir: Path,
        config: dict[str, Any],
        mode: str | None,
        project: str,
        entity: str | None,
        name: str,
        group: str,
        tags: list[str],
    ) -> None:
        self._logger: TorchRLWandbLogger | None = None
        try:
            import wandb

            mode = mode or os.environ.get("WANDB_MODE") or ("online" if _logged_in() else "offline")
            self._logger = TorchRLWandbLogger(
                name,
                save_dir=str(run_dir),
                project=os.environ.get("WANDB_PROJECT", project),
                # its own package listing would replace the config's `env` (the terrain)
                log_env_packages=False,
                # mode, not its offline=True: that sets WANDB_MODE for the whole process
                mode=mode,
                entity=entity or os.environ.get("WANDB_ENTITY"),
                group=group,
                tags=tags,
                config=config,
                settings=wandb.Settings(console="off", silent=True, init_timeout=60),
            )
            if mode == "offline":
                print(
                    f"W&B: logging offline to {run_dir}/wandb; upload later with: "
                    f"wandb sync {run_dir}/wandb/offline-run-*",
                    file=sys.stderr,
                )
        except Exception as error:  # noqa: BLE001 - W&B must never stop training
            self._warn("init", error)

    def _warn(self, what: str, error: Exception) -> None:
        warnings.warn(
            f"W&B {what} failed ({type(error).__name__}: {error}); training goes on without W&B",
            stacklevel=3,
        )
        self._logger = None

    def _log(self, metrics: dict[str, Any], frames: int | None) -> None:
        if self._logger is None:
            return
        try:
            # W&B's own step is the frame count: TorchRL's default adds a step key per
            # namespace (train/step, loss/step, ...) to every row instead
            self._logger.log_metrics(metrics, step=frames, override_global_step=True)
        except Exception as error:  # noqa: BLE001
            self._warn("log", error)

    def log_episode(self, row: dict[str, Any], frames: int) -> None:
        self._log(episode_metrics(row), frames)

    def log_update(self, metrics: dict[str, float], frames: int) -> None:
        self._log(update_metrics(metrics), frames)

    def log_eval(self, metrics: dict[str, float], videos: list[str]) -> None:
        """An evaluation's statistics and its recorded videos (mp4 or gif files), in one row."""
        if self._logger is None:
            return
        try:
            import wandb

            # not TorchRL's log_video: it takes frames, not an encoded file, needs moviepy even
            # so, and logs each video as a row of its own
            media = {f"eval/video_{i}": wandb.Video(path) for i, path in enumerate(videos)}
        except Exception as error:  # noqa: BLE001
            self._warn("log", error)
            return
        self._log({**{f"eval/{k}": v for k, v in metrics.items()}, **media}, None)

    def close(self) -> None:
        if self._logger is not None:
            try:
                self._logger.close()
            except Exception as error:  # noqa: BLE001
                self._warn("finish", error)


class TensorboardLogger(TorchRLTensorboardLogger):
    """``logger=tensorboard``: the same metrics as W&B, as TensorBoard scalars in ``RUN_DIR/tb``."""

    def __init__(self, log_dir: Path) -> None:
        super().__init__(exp_name=log_dir.name, log_dir=str(log_dir.parent))

    def log_episode(self, row: dict[str, Any], frames: int) -> None:
        self.log_metrics(episode_metrics(row), step=frames)

    def log_update(self, metrics: dict[str, float], frames: int) -> None:
        self.log_metrics(update_metrics(metrics), step=frames)


def _logged_in() -> bool:
    if os.environ.get("WANDB_API_KEY"):
        return True
    netrc = Path(os.environ.get("NETRC", Path.home() / ".netrc"))
    return netrc.is_file() and "api.wandb.ai" in netrc.read_text(errors="ignore")


@dataclass(frozen=True)
class RunLabels:
    """What names, groups and tags a training run on W&B: ``{experiment or terrain}-s{seed}-
    {run dir}``, grouped by experiment (or terrain), tagged with terrain, sampler and
    schedule."""

    terrain: str
    experiment: str | None
    seed: int
    sampler: str
    schedule: str

    def name(self, run_dir: Path) -> str:
        return f"{self.experiment or self.terrain}-s{self.seed}-{run_dir.name}"

    def group(self, wandb: WandbConfig) -> str:
        return wandb.group or self.experiment or self.terrain

    def tags(self, wandb: WandbConfig) -> list[str]:
        return [self.terrain, self.sampler, self.schedule, *wandb.tags]


def make_logger(
    backend: str,
    run_dir: Path,
    metrics: Sequence[str],
    wandb: WandbConfig,
    labels: RunLabels,
    run_config: dict[str, Any],
) -> MetricLogger:
    """The live-metrics backend of a run. ``metrics`` are the names of the agent's update
    metrics (``updates.csv``'s columns); W&B names the run by ``labels`` and records
    ``run_config``, the resolved config as a dict, as the run's config."""
    if backend == "csv":
        return CsvLogger(run_dir / "updates.csv", metrics)
    if backend == "none":
        return NullLogger()
    if backend == "wandb":
        return WandbLogger(
            run_dir,
            run_config,
            mode=wandb.mode,
            project=wandb.project,
            entity=wandb.entity,
            name=labels.name(run_dir),
            group=labels.group(wandb),
            tags=labels.tags(wandb),
        )
    if backend == "tensorboard":
        return TensorboardLogger(run_dir / "tb")
    raise ValueError(f"logger={backend}: must be one of {', '.join(LOGGERS)}")
