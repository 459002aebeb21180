"""What a run records: ``episodes.csv`` (one row per episode), ``summary.json``, and metrics.

``episodes.csv`` and ``summary.json`` are the run's own record and are always written; the
``logger`` setting only chooses where the live metrics stream goes (``walker_rl.loggers``).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from walker_rl.atomic_files import replace_file
from walker_rl.config import SCHEDULED_PARAMS

SOLVED_RETURN = 300.0  # BipedalWalker's "solved" threshold
SOLVED_WINDOW = 100  # Gym's criterion: average >= 300 over 100 consecutive episodes

EPISODE_COLUMNS = (
    "episode",  # 1-based episode number
    "frames",  # env steps taken so far, this episode included
    "return",  # raw return: the environment's own reward, summed
    "clipped_return",  # the return the agent learned from (after MinRewardClip)
    "length",  # steps in the episode
    "fell",  # 1 when the episode ended with the -100 fall
    "avg10",  # mean raw return of the last 10 episodes (fewer at the start)
    "avg100",
    "wall_time",  # seconds since the run started
    "rss_mb",  # resident memory of the process, MB
    "buffer_mb",  # the raw size of the transitions stored in the replay buffer, MB
    "schedule_t",  # episodes since the stall-reward trigger (0 before it)
    *SCHEDULED_PARAMS,  # the scheduled values in force during the episode
)


@dataclass
class Summary:
    """What ``summary.json`` holds."""

    episodes: int = 0
    frames: int = 0
    updates: int = 0
    best_avg10: float | None = None
    first_episode_avg10_300: int | None = None  # first episode whose 10-episode average >= 300
    frames_to_avg10_300: int | None = None
    seconds_to_avg10_300: float | None = None
    trigger_episode: int | None = None
    objective: float | None = None  # mean return of the last objective_episodes episodes
    best_score: float | None = None  # best.pt's worst return in the scoring round it won
    best_episode: int | None = None  # the episode after which best.pt was written
    # the episode after which the schedule.walking_* caps (sigma_a, lr, updates per frame) apply
    walking_episode: int | None = None
    # agent.hidden_matmul_dtype as it ran on this machine (auto resolved): float32 | bfloat16
    hidden_matmul_dtype: str | None = None
    wall_time: float = 0.0
    fps: float = 0.0
    status: str = "running"  # running | finished | interrupted | failed

    def record_progress(self, frames: int, updates: int, wall_time: float) -> None:
        self.frames, self.updates, self.wall_time = frames, updates, wall_time
        self.fps = frames / max(wall_time, 1e-9)


@dataclass
class EpisodeTracker:
    """Running 10- and 100-episode averages of finished episodes' raw returns."""

    last10: deque = field(default_factory=lambda: deque(maxlen=10))
    last100: deque = field(default_factory=lambda: deque(maxlen=100))

    def extend(self, raw_returns: list[float]) -> None:
        for value in raw_returns:
            self.add(value)

    def add(self, raw_return: float) -> tuple[float, float]:
        self.last10.append(raw_return)
        self.last100.append(raw_return)
        return self.avg10, _mean(self.last100)

    @property
    def avg10(self) -> float:
        return _mean(self.last10) if self.last10 else -math.inf


@dataclass(frozen=True)
class Progress:
    """How far a checkpointed run had come (``progress_of``)."""

    frames: int
    episodes: int
    tracker: EpisodeTracker  # its last episodes' returns, for the running averages


def progress_of(state: dict[str, Any]) -> Progress:
    """The frames, episodes and recent returns a checkpoint (``last.pt``) records."""
    tracker = EpisodeTracker()
    tracker.extend(state["progress"]["recent_returns"])
    return Progress(state["progress"]["frames"], state["summary"]["episodes"], tracker)


def _mean(values: deque) -> float:
    return math.fsum(values) / len(values)


class CsvLog:
    """Appends rows with the given ``columns`` to a CSV file, each flushed at once.

    ``episodes.csv`` is one, with ``EPISODE_COLUMNS``; a header is written to a new file. A
    file that already has a header keeps it (a run resumed by newer code keeps its columns).
    """

    def __init__(self, path: Path, columns: tuple[str, ...] = EPISODE_COLUMNS) -> None:
        new = not path.exists() or path.stat().st_size == 0
        if not new:
            with open(path, newline="") as file:
                columns = tuple(next(csv.reader(file)))
        self.columns = columns
        self._file = open(path, "a", newline="")  # noqa: SIM115 - kept open on purpose
        self._writer = csv.DictWriter(self._file, fieldnames=columns)
        if new:
            self._writer.writeheader()
            self._file.flush()

    def write(self, row: dict[str, Any]) -> None:
        self._writer.writerow({k: _fmt(row.get(k, "")) for k in self.columns})
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _fmt(value: Any) -> Any:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    text = json.dumps(data, indent=2) + "\n"
    replace_file(path, lambda file: file.write(text))


def write_summary(path: Path, summary: Summary) -> None:
    write_json_atomic(path, asdict(summary))


def read_episodes(path: str | Path) -> list[dict[str, float]]:
    """``episodes.csv`` as a list of rows with numeric values."""
    with open(path, newline="") as file:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(file)]


def mean_of_last_returns(path: str | Path, count: int) -> float | None:
    """The mean raw return of the last ``count`` rows of ``episodes.csv`` (None if empty)."""
    returns = [row["return"] for row in read_episodes(path)[-count:]]
    return math.fsum(returns) / len(returns) if returns else None


def resident_memory_mb() -> float:
    """The process's resident set size in MB (Linux /proc; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as file:
            return int(file.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def truncate_csv(path: str | Path, column: str, last: float) -> None:
    """Drops the rows of a CSV log whose ``column`` exceeds ``last`` (rows after a checkpoint).

    A resumed run continues from its checkpoint, which may be older than its logs (a hard kill
    between checkpoints, a NaN stop); its rows after that point are written again.
    """
    path = Path(path)
    if not path.is_file():
        if path.is_symlink():  # a link to nothing readable holds no rows; appending would
            path.unlink()  # create its target
        return
    with open(path, newline="") as file:
        reader = csv.DictReader(file)
        fields = reader.fieldnames or []
        rows = [row for row in reader if float(row[column]) <= last]

    def write(file) -> None:
        writer = csv.DictWriter(file, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)

    replace_file(path, write)


def find_runs(paths: Sequence[str | Path]) -> list[Path]:
    """Every run directory at or below ``paths`` (a run is a folder with ``episodes.csv``)."""
    runs: list[Path] = []
    for path in map(Path, paths):
        if (path / "episodes.csv").is_file():
            runs.append(path)
        elif path.is_dir():
            runs.extend(sorted(p.parent for p in path.rglob("episodes.csv")))
        else:
            raise FileNotFoundError(f"{path}: not a run directory or a folder of runs")
    if not runs:
        raise FileNotFoundError(f"no episodes.csv under {', '.join(map(str, paths))}")
    return runs
