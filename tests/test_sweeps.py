"""Hydra multirun: one directory per job, a summary table, failures contained; Optuna search."""

import csv
import subprocess
import sys

import yaml
from conftest import ROOT, TINY


def multirun(*overrides, sweep_dir, timeout=600):
    return subprocess.run(
        [sys.executable, "train.py", "-m", *overrides, f"hydra.sweep.dir={sweep_dir}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_two_job_multirun_writes_two_runs_and_a_summary(tmp_path):
    result = multirun(*TINY, "seed=0,1", sweep_dir=tmp_path)
    assert result.returncode == 0, result.stderr
    for job in ("0", "1"):
        assert (tmp_path / job / "episodes.csv").is_file()
        assert (tmp_path / job / "checkpoints" / "last.pt").is_file()
    with open(tmp_path / "summary.csv") as file:
        rows = list(csv.DictReader(file))
    assert [row["job"] for row in rows] == ["0", "1"]
    assert "seed=0" in rows[0]["overrides"] and "seed=1" in rows[1]["overrides"]
    assert all(row["status"] == "finished" for row in rows)
    assert "| job | overrides |" in (tmp_path / "summary.md").read_text()
    plot = subprocess.run(
        [sys.executable, "-m", "walker_rl.plot", str(tmp_path), "-o", str(tmp_path / "c.png")],
        cwd=ROOT,
        capture_output=True,
    )
    assert plot.returncode == 0 and (tmp_path / "c.png").stat().st_size > 0


def test_a_failed_job_does_not_stop_the_others(tmp_path):
    result = multirun(*TINY, "agent.lr=-1,0.001", sweep_dir=tmp_path)
    assert "error: agent.lr=-1: must be a finite number > 0" in result.stderr
    with open(tmp_path / "summary.csv") as file:
        status = {
            next(o for o in row["overrides"].split() if o.startswith("agent.lr=")): row["status"]
            for row in csv.DictReader(file)
        }
    assert status == {"agent.lr=-1": "failed", "agent.lr=0.001": "finished"}


def test_tiny_optuna_search_reports_best_params(tmp_path):
    result = multirun(
        *TINY,
        "hparams_search=optuna",
        "hydra.sweeper.n_trials=2",
        "total_episodes=2",
        "objective_episodes=2",
        sweep_dir=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    best = yaml.safe_load((tmp_path / "optimization_results.yaml").read_text())
    assert 0.0001 <= best["best_params"]["agent.lr"] <= 0.005
    assert 0.01 <= best["best_params"]["agent.tau"] <= 1.0
    with open(tmp_path / "summary.csv") as file:
        objectives = [float(row["objective"]) for row in csv.DictReader(file)]
    assert len(objectives) == 2 and best["best_value"] == max(objectives)
