"""A Hydra callback that tabulates a multirun when it ends: ``summary.md`` and ``summary.csv``.

One row per job: its overrides (what differs between jobs), status, best 10-episode average
and the first episode whose 10-episode average reached 300. A job that failed before writing
``summary.json`` is listed as failed. ``python -m walker_rl.plot SWEEP_DIR`` draws the runs.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

COLUMNS = (
    "job",
    "overrides",
    "status",
    "episodes",
    "frames",
    "best_avg10",
    "first_episode_avg10_300",
    "objective",
)


def sweep_rows(sweep_dir: Path) -> list[dict[str, Any]]:
    rows = []
    for overrides_file in sorted(sweep_dir.glob("*/.hydra/overrides.yaml")):
        job_dir = overrides_file.parent.parent
        overrides = yaml.safe_load(overrides_file.read_text()) or []
        row: dict[str, Any] = {
            "job": job_dir.name,
            "overrides": " ".join(overrides),
            "status": "failed",
        }
        summary_file = job_dir / "summary.json"
        if summary_file.is_file():
            row.update(json.loads(summary_file.read_text()))
        rows.append({key: row.get(key) for key in COLUMNS})
    return sorted(rows, key=lambda r: (len(r["job"]), r["job"]))


def write_sweep_summary(sweep_dir: str | Path) -> list[dict[str, Any]]:
    sweep_dir = Path(sweep_dir)
    rows = sweep_rows(sweep_dir)
    with open(sweep_dir / "summary.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows:
        cells = [_cell(row[key]) for key in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    (sweep_dir / "summary.md").write_text("\n".join(lines) + "\n")
    return rows


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    return f"{value:.1f}" if isinstance(value, float) else str(value)


class SweepSummary(Callback):
    """Registered in ``conf/config.yaml`` under ``hydra.callbacks``.

    The table is rewritten after every job, failed ones included, so it is complete even when
    Hydra ends the sweep by re-raising a failed job's error.
    """

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        if HydraConfig.get().mode == RunMode.MULTIRUN:
            write_sweep_summary(config.hydra.sweep.dir)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        rows = write_sweep_summary(config.hydra.sweep.dir)
        print(f"sweep summary of {len(rows)} jobs: {config.hydra.sweep.dir}/summary.md")
