"""A Hydra callback that tabulates a multirun when it ends: ``summary.md`` and ``summary.csv``.

One row per job: its overrides (what differs between jobs), status, best 10-episode average
and the first episode whose 10-episode average reached 300. A job that failed before writing
``summary.json`` is listed as failed. A sweep stopped by Ctrl-C (``walker_rl.cli.fail`` calls
``mark_interrupted``) says so above its table. ``python -m walker_rl.plot SWEEP_DIR`` draws
the runs.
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
# written into the sweep directory when SIGINT/SIGTERM stopped the sweep
STATUS_FILE = "sweep_status.json"


def mark_interrupted(sweep_dir: str | Path, job: str) -> None:
    """Records that the sweep stopped during job ``job`` (its number) and ran no later job."""
    status = {"status": "interrupted", "interrupted_job": str(job)}
    (Path(sweep_dir) / STATUS_FILE).write_text(json.dumps(status) + "\n")


def sweep_status(sweep_dir: str | Path) -> dict[str, Any]:
    """``{"status": "interrupted", "interrupted_job": N}``, or ``{}`` for a sweep not stopped."""
    try:
        return json.loads((Path(sweep_dir) / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return {}


def sweep_rows(sweep_dir: Path) -> list[dict[str, Any]]:
    interrupted_job = sweep_status(sweep_dir).get("interrupted_job")
    rows = []
    for overrides_file in sorted(sweep_dir.glob("*/.hydra/overrides.yaml")):
        job_dir = overrides_file.parent.parent
        overrides = yaml.safe_load(overrides_file.read_text()) or []
        row: dict[str, Any] = {
            "job": job_dir.name,
            "overrides": " ".join(overrides),
            "status": "interrupted" if job_dir.name == interrupted_job else "failed",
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
    job = sweep_status(sweep_dir).get("interrupted_job")
    if job is not None:
        lines[:0] = [f"**Sweep interrupted** during job {job}; the jobs after it did not run.", ""]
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

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        (Path(config.hydra.sweep.dir) / STATUS_FILE).unlink(missing_ok=True)  # from a rerun

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        if HydraConfig.get().mode == RunMode.MULTIRUN:
            write_sweep_summary(config.hydra.sweep.dir)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        rows = write_sweep_summary(config.hydra.sweep.dir)
        print(f"sweep summary of {len(rows)} jobs: {config.hydra.sweep.dir}/summary.md")
