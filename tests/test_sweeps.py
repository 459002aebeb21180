"""Hydra multirun: one directory per job, a summary table, failures contained; Optuna search."""

import csv
import json
import signal
import subprocess
import sys
import time

import yaml
from conftest import ROOT, TINY
from forked_python import run_python


def multirun(*overrides, sweep_dir, timeout=600):
    return run_python(
        ["train.py", "-m", *overrides, f"hydra.sweep.dir={sweep_dir}"], cwd=ROOT, timeout=timeout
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
    plot = run_python(
        ["-m", "walker_rl.plot", str(tmp_path), "-o", str(tmp_path / "c.png")], cwd=ROOT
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


def test_ctrl_c_stops_the_sweep_after_saving_the_current_job(tmp_path):
    process = subprocess.Popen(
        [
            sys.executable,
            "train.py",
            "-m",
            *TINY,
            "total_frames=100000",
            "seed=0,1,2",
            f"hydra.sweep.dir={tmp_path}",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    episodes = tmp_path / "0" / "episodes.csv"
    try:
        deadline = time.time() + 180
        while time.time() < deadline and process.poll() is None:
            if episodes.is_file() and len(episodes.read_text().splitlines()) >= 2:
                break
            time.sleep(0.5)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:  # the sweep went on: do not leave it running
            process.kill()
            process.communicate()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    (line,) = [x for x in stderr.splitlines() if x.startswith("error:")]
    assert line.startswith("error: sweep interrupted in job 0, later jobs not started")
    assert f"python train.py resume={tmp_path / '0'}" in line
    assert not (tmp_path / "1").exists() and not (tmp_path / "2").exists()
    assert json.loads((tmp_path / "0" / "summary.json").read_text())["status"] == "interrupted"
    assert (tmp_path / "0" / "checkpoints" / "last.pt").is_file()
    with open(tmp_path / "summary.csv") as file:
        rows = list(csv.DictReader(file))
    assert [(row["job"], row["status"]) for row in rows] == [("0", "interrupted")]
    summary = (tmp_path / "summary.md").read_text()
    assert summary.startswith("**Sweep interrupted** during job 0; the jobs after it did not run.")
