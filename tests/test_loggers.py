"""logger=wandb offline: the run's history holds the metrics; a W&B failure never stops a run."""

import json
import os
import struct
from pathlib import Path

import pytest
from conftest import ROOT, TINY, expected_updates, run_train
from forked_python import run_python

from walker_rl.config import TrainConfig
from walker_rl.run_log import CsvLog

BLOCK = 32768  # W&B's transaction log: LevelDB log format after a 7-byte file header


def wandb_records(path: Path):
    """The protobuf records of an offline ``run-*.wandb`` file."""
    from wandb.proto import wandb_internal_pb2

    data = path.read_bytes()
    assert data[:4] == b":W&B"
    pos, pending = 7, b""
    while pos + 7 <= len(data):
        if BLOCK - pos % BLOCK < 7:
            pos += BLOCK - pos % BLOCK
            continue
        _crc, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        chunk = data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind == 0:  # block padding
            pos += BLOCK - pos % BLOCK if pos % BLOCK else 0
            continue
        pending = chunk if kind in (1, 2) else pending + chunk
        if kind in (1, 4):
            record = wandb_internal_pb2.Record()
            record.ParseFromString(pending)
            yield record


# batch size 100 > TINY's learning_starts: the first update comes at the 100th frame
UPDATES_IN_400_FRAMES = expected_updates(400, 100, TrainConfig().frames_per_batch)


def wandb_history(run_dir: Path) -> list[dict]:
    (path,) = run_dir.glob("wandb/offline-run-*/run-*.wandb")
    rows = []
    for record in wandb_records(path):
        if record.WhichOneof("record_type") == "history":
            rows.append(
                {
                    item.key or "/".join(item.nested_key): json.loads(item.value_json)
                    for item in record.history.item
                }
            )
    return rows


def wandb_config(run_dir: Path) -> dict:
    """The config an offline run recorded, W&B's own ``_wandb`` entry left out."""
    (path,) = run_dir.glob("wandb/offline-run-*/run-*.wandb")
    config = {}
    for record in wandb_records(path):
        kind = record.WhichOneof("record_type")
        items = record.run.config.update if kind == "run" else None
        items = record.config.update if kind == "config" else items
        for item in items or ():
            config[item.key] = json.loads(item.value_json)
    config.pop("_wandb", None)
    return config


def wandb_run_record(run_dir: Path):
    """The run record of an offline run: its name, group and tags."""
    (path,) = run_dir.glob("wandb/offline-run-*/run-*.wandb")
    return next(r.run for r in wandb_records(path) if r.WhichOneof("record_type") == "run")


def test_offline_wandb_run_holds_episodes_schedules_and_losses(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("WANDB_")}
    result = run_train(
        *TINY,
        "total_frames=400",
        "logger=wandb",
        "logger.update_every=50",
        "schedule=linear",
        run_dir=tmp_path,
        env=env,
    )
    assert "wandb sync" in result.stderr  # no login here: offline, and says how to upload
    history = wandb_history(tmp_path)
    episodes = [row for row in history if "train/return" in row]
    updates = [row for row in history if "loss/loss_qvalue" in row]
    with open(tmp_path / "episodes.csv") as file:
        csv_returns = [float(line.split(",")[2]) for line in file.readlines()[1:]]
    assert [row["train/return"] for row in episodes] == pytest.approx(csv_returns, abs=1e-3)
    for key in (
        "train/avg10",
        "train/fell",
        "schedule/lr",
        "schedule/batch_size",
        "schedule/min_reward",
        "time/fps",
    ):
        assert key in episodes[0]
    assert len(updates) == UPDATES_IN_400_FRAMES // 50
    assert all(row["_step"] <= 400 for row in history)
    # W&B's step is the frame count (no per-namespace step keys), and the config is the run's
    with open(tmp_path / "episodes.csv") as file:
        csv_frames = [int(line.split(",")[1]) for line in file.readlines()[1:]]
    assert [row["_step"] for row in episodes] == csv_frames
    assert not [key for row in history for key in row if key.endswith("/step")]
    config = wandb_config(tmp_path)
    assert config["env"]["terrain"] == "normal" and config["seed"] == 0
    assert config["schedule"]["name"] == "linear"
    run = wandb_run_record(tmp_path)
    assert run.display_name == f"normal-s0-{tmp_path.name}" and run.run_group == "normal"
    assert list(run.tags) == ["normal", "uniform", "linear"]  # terrain, sampler, schedule


def test_wandb_failure_only_warns(tmp_path):
    env = {**os.environ, "WANDB_MODE": "impossible-mode"}
    result = run_train(*TINY, "total_frames=300", "logger=wandb", run_dir=tmp_path, env=env)
    assert "W&B init failed" in result.stderr and "training goes on" in result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "finished" and summary["frames"] == 300


def test_bad_wandb_mode_in_config_is_refused(tmp_path):
    result = run_train("logger=wandb", "wandb.mode=sometimes", run_dir=tmp_path, check=False)
    assert result.returncode == 2 and "wandb.mode=sometimes" in result.stderr


def test_tensorboard_events_hold_the_episode_returns(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run_train(
        *TINY,
        "total_frames=400",
        "agent.updates_per_frame=1",  # the update count UPDATES_IN_400_FRAMES assumes
        "logger=tensorboard",
        "logger.update_every=50",
        run_dir=tmp_path,
    )
    events = EventAccumulator(str(tmp_path / "tb"))
    events.Reload()
    returns = [e.value for e in events.Scalars("train/return")]
    with open(tmp_path / "episodes.csv") as file:
        csv_returns = [float(line.split(",")[2]) for line in file.readlines()[1:]]
    assert returns == pytest.approx(csv_returns, abs=1e-3)
    assert len(events.Scalars("loss/loss_qvalue")) == UPDATES_IN_400_FRAMES // 50


def test_eval_sends_statistics_and_video_to_wandb(tmp_path):
    run_train(*TINY, run_dir=tmp_path / "run")
    out = tmp_path / "eval"
    result = run_python(
        [
            "eval.py",
            f"checkpoint={tmp_path / 'run'}",
            "episodes=1",
            "max_steps=50",
            "video=true",
            "video_format=gif",
            "wandb=true",
            f"hydra.run.dir={out}",
        ],
        cwd=ROOT,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    (row,) = [r for r in wandb_history(out) if "eval/mean_return" in r]
    report = json.loads((out / "eval.json").read_text())
    assert row["eval/mean_return"] == pytest.approx(report["mean_return"])
    assert row["eval/video_0/_type"] == "video-file"


def test_an_episodes_csv_resumed_by_newer_code_keeps_its_own_columns(tmp_path):
    path = tmp_path / "episodes.csv"
    path.write_text("episode,return\n1,-90.5\n")
    log = CsvLog(path, ("episode", "return", "updates_per_frame"))
    log.write({"episode": 2, "return": 12.25, "updates_per_frame": 2.0})
    log.close()
    assert path.read_text() == "episode,return\n1,-90.5\n2,12.25\n"
    fresh = tmp_path / "fresh.csv"
    CsvLog(fresh, ("episode", "return")).close()
    assert fresh.read_text().splitlines() == ["episode,return"]
