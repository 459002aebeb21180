"""Tiny end-to-end runs of train.py: files, sane values, determinism, every experiment."""

import csv
import json
import random

import numpy as np
import pytest
import torch
import yaml
from conftest import DEVICES, TINY, expected_updates, run_train
from test_config import options

from walker_rl.checkpoint import load_checkpoint, save_checkpoint
from walker_rl.compiling import inductor_failure
from walker_rl.compose import compose_train_config
from walker_rl.devices import resolve_hidden_matmul_dtype
from walker_rl.rng import rng_state, seed_everything, set_rng_state, training_rng_kept
from walker_rl.run_log import EPISODE_COLUMNS, Summary
from walker_rl.training import _record_dtype, planned_frames, train


def read_rows(run_dir):
    with open(run_dir / "episodes.csv", newline="") as file:
        return list(csv.DictReader(file))


def check_run_dir(run_dir, terrain):
    rows = read_rows(run_dir)
    assert rows, "no episode finished"
    assert tuple(rows[0]) == EPISODE_COLUMNS
    frames = [int(r["frames"]) for r in rows]
    assert frames == sorted(frames) and frames[-1] <= 400
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    returns = [float(r["return"]) for r in rows]
    for r in rows:
        assert 1 <= int(r["length"]) <= 1600
        assert -200 < float(r["return"]) < 350
        assert float(r["clipped_return"]) >= float(r["return"])  # clipping only raises rewards
    assert float(rows[-1]["avg10"]) == pytest.approx(
        sum(returns[-10:]) / len(returns[-10:]), abs=1e-3
    )
    # no episode of 400 frames ends at the time limit or at the far end: each is a fall
    assert rows and all(r["fell"] == "1" and int(r["length"]) < 1600 for r in rows)

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["episodes"] == len(rows) and summary["frames"] == 400
    assert summary["status"] == "finished" and summary["fps"] > 0
    assert summary["best_avg10"] == pytest.approx(max(float(r["avg10"]) for r in rows), abs=1e-3)
    assert summary["first_episode_avg10_300"] is None

    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert config["env"]["terrain"] == terrain
    for name in ("last.pt", "best.pt"):
        state = load_checkpoint(run_dir / "checkpoints" / name)
        assert state["config"]["env"]["terrain"] == terrain
        assert state["config"]["agent"]["hidden_sizes"] == [32, 32]
    return rows


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("terrain", ["normal", "hardcore"])
def test_train_py_writes_a_complete_run_directory(terrain, device, tmp_path):
    # the default as it is, compiled losses (compile_min_frames=0: even so short a run) and
    # best.pt scoring included
    default = [option for option in TINY if option != "compile=false"]
    result = run_train(
        *default,
        "total_frames=400",
        "compile_min_frames=0",
        f"env={terrain}",
        f"device={device}",
        run_dir=tmp_path / "run",
    )
    assert ("running eager" in result.stderr) == (inductor_failure() is not None)
    check_run_dir(tmp_path / "run", terrain)
    config = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
    assert config["compile"] and config["agent"]["updates_per_frame"] == 4
    # the recipe's auto, as it resolved on this device, is what summary.json says ran
    assert config["agent"]["hidden_matmul_dtype"] == "auto"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["hidden_matmul_dtype"] == resolve_hidden_matmul_dtype("auto", device)


def test_a_resumed_run_says_when_its_products_change_precision(capsys):
    summary = Summary(hidden_matmul_dtype="float32")
    _record_dtype(summary, "float32")
    assert capsys.readouterr().err == ""
    _record_dtype(summary, "bfloat16")
    assert "ran float32 products so far and runs bfloat16 here" in capsys.readouterr().err
    assert summary.hidden_matmul_dtype == "bfloat16"
    fresh = Summary()  # a new run, or one saved before the key, has nothing to compare
    _record_dtype(fresh, "bfloat16")
    assert capsys.readouterr().err == "" and fresh.hidden_matmul_dtype == "bfloat16"


def test_a_run_shorter_than_compile_min_frames_runs_eager(tmp_path):
    default = [option for option in TINY if option != "compile=false"]
    result = run_train(*default, "total_frames=300", run_dir=tmp_path / "run")
    assert "fewer than compile_min_frames=5000: running eager" in result.stderr
    assert read_rows(tmp_path / "run")


@pytest.mark.parametrize(
    ("overrides", "done", "planned"),
    [
        (["total_frames=300000"], (0, 0), 300_000),
        (["total_frames=300000", "total_episodes=10"], (0, 0), 16_000),
        (["total_frames=3000", "total_episodes=10"], (0, 0), 3_000),
        (["total_frames=300000", "total_episodes=10"], (2_000, 8), 3_200),
        (["total_frames=3000"], (3_000, 4), 0),
    ],
)
def test_planned_frames_is_what_the_run_has_left_at_most(overrides, done, planned):
    assert planned_frames(compose_train_config(overrides), *done) == planned


def test_hardcore_with_cosine_schedules_runs(tmp_path):
    run_train(
        *TINY, "total_frames=400", "env=hardcore", "schedule=cosine", run_dir=tmp_path / "run"
    )
    rows = check_run_dir(tmp_path / "run", "hardcore")
    assert {float(r["min_reward"]) for r in rows} == {-8.0}  # stall reward 280 not reached
    assert {float(r["lr"]) for r in rows} == {0.000526}


@pytest.mark.parametrize("experiment", options("experiment"))
def test_every_experiment_runs(experiment, tmp_path):
    cfg = compose_train_config([*TINY, f"experiment={experiment}", "replay.capacity=1000"])
    summary = train(cfg, tmp_path)
    assert summary.status == "finished" and summary.frames == 300
    assert summary.updates == expected_updates(
        300, cfg.agent.first_update_frame, cfg.frames_per_batch
    )
    assert read_rows(tmp_path)


def test_same_seed_same_returns_and_another_seed_differs(tmp_path):
    def returns(seed, name):
        cfg = compose_train_config([*TINY, "total_frames=400", f"seed={seed}"])
        train(cfg, tmp_path / name)
        return [r["return"] for r in read_rows(tmp_path / name)]

    first, again, other = returns(0, "a"), returns(0, "b"), returns(1, "c")
    assert len(first) >= 2
    assert first == again
    assert first != other


def test_same_seed_same_episodes_csv_and_updates_csv(tmp_path):
    """Every column but the timings, with best.pt scoring and the actor's re-draws in play."""
    overrides = [
        *TINY,
        "total_frames=400",
        "agent.random_init_episodes=2",
        "checkpoint.best_eval_episodes=1",
        "logger.update_every=25",
    ]
    timing = {"wall_time", "rss_mb"}
    runs = []
    for name in ("a", "b"):
        train(compose_train_config(overrides), tmp_path / name)
        rows = [{k: v for k, v in r.items() if k not in timing} for r in read_rows(tmp_path / name)]
        runs.append((rows, (tmp_path / name / "updates.csv").read_text()))
    (rows, updates), again = runs
    assert len(rows) >= 2 and updates.count("\n") > 2
    assert (rows, updates) == again


def test_training_rng_kept_leaves_python_numpy_and_torch_draws_alone():
    seed_everything(5)
    expected = (random.random(), np.random.rand(), torch.rand(3))
    seed_everything(5)
    with training_rng_kept():
        random.random(), np.random.rand(4), torch.randn(7), np.random.randn()
    with pytest.raises(ValueError), training_rng_kept():  # restored when the body raises too
        random.random(), np.random.rand(), torch.rand(2)
        raise ValueError
    assert (random.random(), np.random.rand()) == expected[:2]
    assert torch.equal(torch.rand(3), expected[2])


def test_rng_state_round_trips_through_a_checkpoint(tmp_path):
    seed_everything(11)
    save_checkpoint(tmp_path / "rng.pt", {"rng": rng_state()})
    expected = (random.random(), np.random.rand(), torch.rand(3))
    random.random(), np.random.rand(), torch.rand(3)
    set_rng_state(load_checkpoint(tmp_path / "rng.pt")["rng"])
    assert (random.random(), np.random.rand()) == expected[:2]
    assert torch.equal(torch.rand(3), expected[2])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_rng_state_round_trips_the_cuda_generators(tmp_path):
    seed_everything(11)
    torch.randn(1, device="cuda")  # CUDA in use, so its generators are part of the state
    save_checkpoint(tmp_path / "rng.pt", {"rng": rng_state()})
    expected = torch.rand(3, device="cuda")
    torch.rand(3, device="cuda")
    set_rng_state(load_checkpoint(tmp_path / "rng.pt")["rng"])
    assert torch.equal(torch.rand(3, device="cuda"), expected)


def test_total_episodes_ends_the_run(tmp_path):
    cfg = compose_train_config([*TINY, "total_frames=5000", "total_episodes=2"])
    summary = train(cfg, tmp_path)
    assert summary.episodes == 2 and len(read_rows(tmp_path)) == 2


def test_scheduled_updates_per_frame_sets_the_updates_taken(tmp_path):
    """One update per frame until the trigger's clock runs, three from t = t' = 1 on."""
    cfg = compose_train_config(
        [
            *TINY,
            "total_frames=5000",
            "total_episodes=3",  # by episodes: their lengths vary with float rounding
            "agent.updates_per_frame=1",
            "schedule.stall_reward=-1000",  # episode 1 fires the trigger (t = 0 there)
            "schedule.horizon=1",
            "schedule.updates_per_frame.kind=linear",
            "schedule.updates_per_frame.end=3",
            "schedule.batch_size.kind=constant",  # a batch of 512 would wait for 512 frames
        ]
    )
    summary = train(cfg, tmp_path)
    rows = read_rows(tmp_path)
    assert len(rows) >= 3
    assert [float(r["updates_per_frame"]) for r in rows[:3]] == [1.0, 1.0, 3.0]
    one_per_frame = expected_updates(
        summary.frames, cfg.agent.first_update_frame, cfg.frames_per_batch
    )
    # frames after episode 2 get two more updates each
    tripled = summary.frames - int(rows[1]["frames"])
    assert one_per_frame + 2 * (tripled - cfg.frames_per_batch) <= summary.updates
    assert summary.updates <= one_per_frame + 2 * tripled


@pytest.mark.parametrize("fires", [False, True])
def test_exploration_noise_before_the_trigger_holds_until_it(fires, tmp_path):
    cfg = compose_train_config(
        [
            *TINY,
            "total_frames=5000",
            "total_episodes=3",
            f"schedule.stall_reward={-1000 if fires else 1000}",  # episode 1 fires, or none
            "schedule.sigma_a.before_trigger=0.3",
        ]
    )
    train(cfg, tmp_path)
    sigmas = [float(r["sigma_a"]) for r in read_rows(tmp_path)]
    start = cfg.agent.sigma_a  # the schedule's start, 0.18 in the default recipe
    assert sigmas[0] == pytest.approx(0.3)  # the first episode's
    if fires:  # the schedule from its start on: t = 0 for episode 2, then down
        assert sigmas[1] == pytest.approx(start) and sigmas[2] < start
    else:
        assert sigmas[1:] == pytest.approx([0.3, 0.3])
