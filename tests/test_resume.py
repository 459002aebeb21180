"""Resume continues a run exactly; interrupts keep what was recorded; runs are never clobbered."""

import contextlib
import csv
import itertools
import json
import os
import pickle
import signal
import subprocess
import sys
import time
import types
import warnings
import zipfile
from pathlib import Path

import pytest
import torch
from conftest import (
    DEVICES,
    ROOT,
    TINY,
    assert_same_optimizer_moments,
    resume_train,
    run_train,
    whole_and_resumed,
)
from forked_python import run_python

from walker_rl.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from walker_rl.config import ConfigError
from walker_rl.resume import resume_run

SMALL = [
    *TINY,
    "frames_per_batch=1",  # episodes end on batch boundaries, so a resume can be exact
    "total_frames=5000",
    "checkpoint.save_buffer=true",
    "schedule=linear",
    "schedule.stall_reward=-200",
    "schedule.horizon=3",
    "schedule.updates_per_frame.kind=linear",  # the loop's own knob, beside the objects' ones
    "schedule.updates_per_frame.end=2",
]


def episodes(run_dir):
    with open(run_dir / "episodes.csv", newline="") as file:
        return list(csv.DictReader(file))


def rounds(run_dir):
    with open(run_dir / "evaluations.csv", newline="") as file:
        return list(csv.DictReader(file))


@pytest.mark.parametrize("device", DEVICES)
def test_resume_reaches_the_state_of_an_uninterrupted_run(device, tmp_path):
    whole, split = whole_and_resumed(*SMALL, f"device={device}", tmp_path=tmp_path)
    a = load_checkpoint(whole / "checkpoints" / "last.pt")
    b = load_checkpoint(split / "checkpoints" / "last.pt")
    assert ("cuda" in a["rng"]) == (device == "cuda")  # the target noise's generators
    assert a["summary"]["episodes"] == b["summary"]["episodes"] == 4
    assert a["progress"]["frames"] == b["progress"]["frames"]
    assert a["agent"]["num_updates"] == b["agent"]["num_updates"]
    assert a["knobs"] == b["knobs"] and a["schedule"] == b["schedule"]
    assert a["knobs"]["tau"] != 0.25  # the schedule really moved
    assert a["knobs"]["updates_per_frame"] > 1.0
    for key, value in a["agent"]["loss"].items():  # online and target networks
        assert torch.equal(value, b["agent"]["loss"][key]), key
    assert_same_optimizer_moments(a["agent"], b["agent"], ("actor_optimizer", "critic_optimizer"))
    rows_a, rows_b = episodes(whole), episodes(split)
    assert [r["episode"] for r in rows_b] == ["1", "2", "3", "4"]  # appended, still counting
    assert [r["return"] for r in rows_a] == [r["return"] for r in rows_b]


def test_a_run_stopped_at_its_trigger_resumes_to_the_uninterrupted_run(tmp_path):
    whole, split = tmp_path / "whole", tmp_path / "split"
    run_train(*SMALL, "total_episodes=3", run_dir=whole)
    run_train(*SMALL, "total_episodes=3", "stop_at_trigger=true", run_dir=split)
    stopped = json.loads((split / "summary.json").read_text())
    assert stopped["status"] == "finished"
    assert stopped["episodes"] == stopped["trigger_episode"] == 1  # stall reward -200
    before = files_of(split)
    refused = resume_train(split)
    assert refused.returncode == 2 and "give stop_at_trigger=false" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert files_of(split) == before
    assert resume_train(split, "stop_at_trigger=false").returncode == 0
    rows_whole, rows_split = episodes(whole), episodes(split)
    assert len(rows_split) == 3
    assert [r["return"] for r in rows_whole] == [r["return"] for r in rows_split]


def test_a_run_with_colored_noise_resumes_to_the_same_episodes(tmp_path):
    # one noise sequence per episode, drawn from torch's generator that checkpoints save
    whole, split = whole_and_resumed(*SMALL, "agent.exploration_noise=colored", tmp_path=tmp_path)
    rows_a, rows_b = episodes(whole), episodes(split)
    assert [r["return"] for r in rows_a] == [r["return"] for r in rows_b]
    a = load_checkpoint(whole / "checkpoints" / "last.pt")
    b = load_checkpoint(split / "checkpoints" / "last.pt")
    for key, value in a["agent"]["loss"].items():
        assert torch.equal(value, b["agent"]["loss"][key]), key


@pytest.mark.parametrize("average", ["acting_average", "candidate_average"])
def test_a_run_with_a_weight_average_resumes_to_the_same_episodes(tmp_path, average):
    whole, split = whole_and_resumed(
        *SMALL, f"agent.{average}_frames=200", "agent.random_init_episodes=2", tmp_path=tmp_path
    )
    rows_a, rows_b = episodes(whole), episodes(split)
    assert [r["return"] for r in rows_a] == [r["return"] for r in rows_b]
    scored_a, scored_b = rounds(whole), rounds(split)
    assert scored_a and [r["score"] for r in scored_a] == [r["score"] for r in scored_b]
    a = load_checkpoint(whole / "checkpoints" / "last.pt")["agent"]
    b = load_checkpoint(split / "checkpoints" / "last.pt")["agent"]
    for key, value in a[average].items():
        assert torch.equal(value, b[average][key]), key
        assert not torch.equal(value, a["loss"][f"actor_network_params.{key}"]), key


def files_of(directory: Path) -> dict[str, bytes]:
    """Every file under ``directory`` and its bytes."""
    return {
        str(f.relative_to(directory)): f.read_bytes() for f in directory.rglob("*") if f.is_file()
    }


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["agent.lr=0.1"], "agent.lr=0.1 differs"),
        (["env=hardcore"], "env=hardcore: a config group cannot be chosen on resume"),
        (["total_episodes=1"], "already has"),
        # the default schedule caps lr once best.pt walks a round: scoring steers training
        (["checkpoint.best_eval_episodes=5", "total_episodes=2"], "scoring decides what is"),
        (["target_avg10=-1000", "total_episodes=5"], "has reached target_avg10=-1000"),
        (["-m", "total_episodes=2"], "not in a multirun"),
        (["hydra.run.dir={other}", "total_episodes=2"], "continues in its own directory"),
        # the run's own folders must not become the refused resume's record, removed again
        (["hydra.output_subdir=.hydra", "agent.lr=0.1"], "leave hydra.output_subdir out"),
        (["hydra.output_subdir=", "agent.lr=0.1"], "leave hydra.output_subdir out"),
    ],
)
def test_resume_refuses_a_different_run(overrides, message, tmp_path):
    run_dir, other = tmp_path / "run", tmp_path / "other"
    run_train(*TINY, "total_episodes=1", "total_frames=5000", run_dir=run_dir)
    before = files_of(run_dir)
    result = run_python(
        ["train.py", f"resume={run_dir}", *(o.format(other=other) for o in overrides)],
        cwd=ROOT,
        timeout=120,
    )
    assert result.returncode == 2 and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    after = files_of(run_dir)
    assert after == before and not other.exists()  # no .hydra-resume-* record is left


def test_resume_reads_values_as_hydra_does(tmp_path):
    run_train(*TINY, "total_episodes=1", "total_frames=5000", run_dir=tmp_path)
    lr = load_checkpoint(tmp_path / "checkpoints" / "last.pt")["config"]["agent"]["lr"]
    # the run's own learning rate in exponent notation, which YAML 1.1 reads as a string
    result = resume_train(tmp_path, f"agent.lr={lr:.17e}", "total_episodes=2")
    assert result.returncode == 0, result.stderr
    assert [row["episode"] for row in episodes(tmp_path)] == ["1", "2"]


def test_a_key_added_since_the_run_is_compared_with_the_default_it_ran_with(tmp_path):
    run_train(*TINY, "total_episodes=1", "total_frames=5000", run_dir=tmp_path)
    last = tmp_path / "checkpoints" / "last.pt"
    state = load_checkpoint(last)
    del state["config"]["schedule"]["walking_training_return"]  # as a run made before the key
    save_checkpoint(last, state)
    config, _ = resume_run(tmp_path, ["schedule.walking_training_return=null", "total_episodes=2"])
    assert config.schedule.walking_training_return is None
    with pytest.raises(ConfigError, match="run's own schedule.walking_training_return=None"):
        resume_run(tmp_path, ["schedule.walking_training_return=250", "total_episodes=2"])


def test_resume_of_a_missing_directory_is_refused(tmp_path):
    result = run_python(["train.py", f"resume={tmp_path / 'nothing'}"], cwd=ROOT, timeout=120)
    assert result.returncode == 2 and "nothing to resume" in result.stderr


def test_a_new_run_refuses_to_clobber_an_old_one(tmp_path):
    run_train(*TINY, "total_episodes=1", "total_frames=5000", run_dir=tmp_path)
    before = files_of(tmp_path)
    result = run_train(*TINY, "seed=1", run_dir=tmp_path, check=False)
    assert result.returncode == 2 and "already holds a run" in result.stderr
    assert files_of(tmp_path) == before  # Hydra's .hydra/ files too


def test_a_sweep_refuses_a_directory_that_holds_runs(tmp_path):
    run_train(*TINY, "total_episodes=1", run_dir=tmp_path / "0")
    before = files_of(tmp_path)
    result = run_python(
        ["train.py", "-m", *TINY, "seed=0,1", f"hydra.sweep.dir={tmp_path}"], cwd=ROOT, timeout=120
    )
    assert result.returncode == 2 and "already holds runs" in result.stderr
    assert files_of(tmp_path) == before


def start_run_past_two_episodes(run_dir):
    """A long ``train.py`` run in a subprocess, returned once it has logged two episodes."""
    process = subprocess.Popen(
        [sys.executable, "train.py", *TINY, "total_frames=100000", f"hydra.run.dir={run_dir}"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while len(episodes_or_empty(run_dir)) < 2:
        if time.time() > deadline or process.poll() is not None:
            process.kill()
            raise AssertionError(f"{run_dir}: no two episodes logged within 120 s")
        time.sleep(0.5)
    return process


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_run_keeps_everything_and_resume_continues(sig, tmp_path):
    process = start_run_past_two_episodes(tmp_path)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130
    assert f"python train.py resume={tmp_path}" in stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    rows = episodes(tmp_path)
    assert len(rows) == summary["episodes"] >= 2
    state = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert state["summary"]["episodes"] == len(rows)
    frames = state["progress"]["frames"]
    result = run_python(
        ["train.py", f"resume={tmp_path}", f"total_frames={frames + 300}"], cwd=ROOT, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert "starting with an empty replay buffer" in result.stderr  # saved without its buffer
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["progress"]["frames"] == (
        frames + 300
    )
    new_rows = episodes(tmp_path)
    assert new_rows[: len(rows)] == rows
    assert [int(r["episode"]) for r in new_rows] == list(range(1, len(new_rows) + 1))


def test_second_ctrl_c_ends_cleanly_and_corrupts_nothing(tmp_path):
    process = start_run_past_two_episodes(tmp_path)
    process.send_signal(signal.SIGINT)
    time.sleep(0.01)  # lands mid-batch, often inside TD3Loss's vmapped critic
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    rows = episodes(tmp_path)
    assert len(rows) == summary["episodes"] >= 2
    assert all(None not in row.values() and "" not in row.values() for row in rows)
    state = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert state["summary"]["episodes"] == len(rows)


@pytest.mark.parametrize("presses,updates_made", [(1, 300), (2, 293)])
def test_a_second_ctrl_c_skips_the_batch_s_remaining_updates(
    presses, updates_made, tmp_path, monkeypatch
):
    from walker_rl.agent import TD3Agent
    from walker_rl.compose import compose_train_config
    from walker_rl.training import train

    real_update = TD3Agent.update

    def update_then_press_ctrl_c(self, batch):
        losses = real_update(self, batch)
        if self.num_updates == 293:  # the 13th of the batch's 20 updates (10 frames, 2 each)
            for _ in range(presses):
                signal.raise_signal(signal.SIGINT)
        return losses

    monkeypatch.setattr(TD3Agent, "update", update_then_press_ctrl_c)
    # two updates per frame: the counts below (update 293 mid-batch, 300 by its end) assume it
    config = [*TINY, "frames_per_batch=10", "total_frames=3000", "agent.updates_per_frame=2"]
    summary = train(compose_train_config(config), tmp_path)
    assert summary.status == "interrupted"
    state = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert state["agent"]["num_updates"] == updates_made
    # skipped updates stay owed, so a resume makes them
    assert state["progress"]["update_credit"] == pytest.approx(300 - updates_made, abs=1e-6)


def episodes_or_empty(run_dir):
    try:
        return episodes(run_dir)
    except FileNotFoundError:
        return []


def test_absurd_learning_rate_stops_with_a_clear_error(tmp_path):
    result = run_train(
        *TINY,
        "total_frames=3000",
        "frames_per_batch=1",  # with one update per frame, the failing update is at frame 101
        "agent.updates_per_frame=1",
        "agent.lr=1e30",
        run_dir=tmp_path,
        check=False,
    )
    assert result.returncode == 3
    (line,) = [x for x in result.stderr.splitlines() if x.startswith("error:")]
    assert "non-finite loss_qvalue" in line and "at episode" in line and ", frame 101" in line
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"


def test_injected_nan_keeps_the_last_finite_checkpoints(tmp_path, monkeypatch):
    from walker_rl.agent import TD3Agent
    from walker_rl.compose import compose_train_config
    from walker_rl.training import NonFiniteError, train

    real_update = TD3Agent.update
    injected_at = []

    def faulty_update(self, batch):
        losses = real_update(self, batch)
        checkpointed = (tmp_path / "checkpoints" / "last.pt").exists()
        if self.num_updates >= 250 and checkpointed and not injected_at:
            injected_at.append(self.num_updates)  # once episodes were checkpointed
            with torch.no_grad():
                next(self.loss.parameters()).fill_(float("nan"))
            losses["q_mean"] = torch.tensor(float("nan"))
        return losses

    monkeypatch.setattr(TD3Agent, "update", faulty_update)
    with pytest.raises(NonFiniteError, match="non-finite q_mean=nan at episode"):
        train(compose_train_config([*TINY, "total_frames=3000"]), tmp_path)
    for name in ("last.pt", "best.pt"):
        state = load_checkpoint(tmp_path / "checkpoints" / name)
        assert state["agent"]["num_updates"] < injected_at[0]
        assert all(torch.isfinite(v).all() for v in state["agent"]["loss"].values())
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"


class RunsCode:
    """Unpickling this calls ``os.system``, which would create ``marker``."""

    marker: Path

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def write_bad_checkpoint(kind: str, path: Path) -> None:
    """A file at ``path`` that is not a usable walker-rl checkpoint, in the way ``kind`` says."""
    good = path.with_name("good.pt")
    save_checkpoint(good, {"progress": {"frames": 1}, "weights": torch.ones(64)})
    if kind == "directory":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("total_frames: 300\nseed: 0\n")
    elif kind == "truncated":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif kind == "corrupt pickle":
        with zipfile.ZipFile(good) as source, zipfile.ZipFile(path, "w") as target:
            for name in source.namelist():
                data = source.read(name)
                target.writestr(name, data[: len(data) // 2] if name.endswith("data.pkl") else data)
    elif kind == "other zip":
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("notes.txt", "not a checkpoint")
    elif kind == "crafted torch file":
        torch.save({"format": "walker-rl-checkpoint", "version": 1, "x": RunsCode()}, path)
    elif kind == "crafted pickle":
        path.write_bytes(pickle.dumps(RunsCode(), protocol=2))
    elif kind == "crafted pickle, protocol 5":
        path.write_bytes(pickle.dumps(RunsCode(), protocol=5))
    elif kind == "foreign torch file":
        torch.save({"weights": torch.zeros(3)}, path)


CHECKPOINT_CAUSES = [
    ("missing", "no such file"),
    ("directory", "not a file"),
    ("empty", "an empty file, not a torch checkpoint"),
    ("text", "not a torch checkpoint (neither a zip archive nor a pickle)"),
    ("truncated", "a truncated or corrupt torch checkpoint (its zip archive has no end record)"),
    ("corrupt pickle", "a truncated or corrupt torch checkpoint ("),
    ("other zip", "not a torch checkpoint (a zip archive without torch's data.pkl)"),
    (
        "crafted torch file",
        "refused, it holds a pickled object whose loading would call posix.system",
    ),
    ("crafted pickle", "refused, it holds a pickled object whose loading would call posix.system"),
    # protocol 5 is beyond what torch's weights-only unpickler parses: refused unread
    ("crafted pickle, protocol 5", "not a torch checkpoint the safe loader can read (Unsupported"),
    ("foreign torch file", "a torch file, but not a walker-rl checkpoint"),
]


@pytest.mark.parametrize("kind,cause", CHECKPOINT_CAUSES, ids=[c[0] for c in CHECKPOINT_CAUSES])
def test_load_checkpoint_names_the_real_cause_and_runs_nothing(kind, cause, tmp_path):
    RunsCode.marker = tmp_path / "code_ran"
    path = tmp_path / "last.pt"
    write_bad_checkpoint(kind, path)
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(path)
    message = str(error.value)
    assert message.startswith(f"checkpoint {path}: {cause}"), message
    assert "\n" not in message
    assert not RunsCode.marker.exists()
    if kind == "crafted torch file":  # the same file loaded unsafely really would run the code
        torch.load(path, weights_only=False)
        assert RunsCode.marker.exists()


@pytest.mark.parametrize("kind", ["text", "crafted torch file"])
def test_resume_from_a_bad_last_pt_is_one_line_and_touches_nothing(kind, tmp_path):
    RunsCode.marker = tmp_path / "code_ran"
    (tmp_path / "checkpoints").mkdir()
    last = tmp_path / "checkpoints" / "last.pt"
    write_bad_checkpoint(kind, last)
    (tmp_path / "episodes.csv").write_text("episode,frames\n1,80\n")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    result = run_python(["train.py", f"resume={tmp_path}"], cwd=ROOT, timeout=120)
    assert result.returncode == 2
    assert (
        result.stderr.startswith(f"error: checkpoint {last}: ") and result.stderr.count("\n") == 1
    )
    assert not RunsCode.marker.exists()
    assert {p: p.read_bytes() for p in before} == before


# ---- the replay buffer dump survives a crash at any step of save_buffer ----


class Crash(BaseException):
    """Stands for the process dying (kill -9, power cut) at one line of save_buffer."""


def buffer_holding(first: int, n: int = 20):
    from tensordict import TensorDict

    from walker_rl.replay import make_replay_buffer

    buffer = make_replay_buffer(64, "fade")
    if n:
        x = torch.arange(first, first + n, dtype=torch.float32)
        buffer.extend(TensorDict({"x": x}, [n]))
    return buffer


def loaded(path, frames):
    """The first x of the buffer load_buffer restores for a checkpoint at ``frames``, or None."""
    from walker_rl.buffer_dump import load_buffer

    buffer = buffer_holding(0, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        load_buffer(buffer, path, frames)
    return int(buffer[:]["x"][0]) if len(buffer) else None


def save_crashing_at_line(n, buffer, path, frames) -> bool:
    """Runs save_buffer, raising Crash before its n-th executed line; whether it crashed."""
    from walker_rl.buffer_dump import save_buffer

    codes = {save_buffer.__code__}
    codes |= {c for c in save_buffer.__code__.co_consts if isinstance(c, types.CodeType)}
    executed = 0

    def line_counter(frame, event, arg):
        nonlocal executed
        if event == "line":
            executed += 1
            if executed == n:
                raise Crash
        return line_counter

    sys.settrace(lambda frame, event, arg: line_counter if frame.f_code in codes else None)
    try:
        save_buffer(buffer, path, frames)
    except Crash:
        return True
    finally:
        sys.settrace(None)
    return False


@pytest.mark.parametrize("same_frames", [False, True])
def test_a_crash_at_any_line_of_save_buffer_leaves_the_last_complete_dump(same_frames, tmp_path):
    from walker_rl.buffer_dump import save_buffer

    old_frames, new_frames = (500, 500) if same_frames else (400, 500)
    states = []
    for n in itertools.count(1):
        path = tmp_path / str(n) / "checkpoints" / "buffer"
        path.parent.mkdir(parents=True)
        save_buffer(buffer_holding(100), path, old_frames)  # the dump of an earlier session
        crashed = save_crashing_at_line(n, buffer_holding(200), path, new_frames)
        states.append(loaded(path, new_frames))
        # the next session, resumed from last.pt at new_frames, saves and resumes again
        save_buffer(buffer_holding(300), path, 600)
        assert loaded(path, 600) == 300, n
        assert sorted(p.name for p in path.parent.iterdir()) == ["buffer"]
        if not crashed:
            break
    assert len(states) > 10  # every line of save_buffer and its remove() was a crash point
    assert states[-1] == 200
    first_new = states.index(200)
    assert set(states[first_new:]) == {200}  # once written, the new dump is never lost
    # before it: the earlier dump when it is of the checkpoint's frames, else none
    assert set(states[:first_new]) == ({100} if same_frames else {None})


def test_load_buffer_finds_a_dump_left_by_each_interrupted_step(tmp_path):
    from walker_rl.buffer_dump import save_buffer

    checkpoints = tmp_path / "checkpoints"
    checkpoints.mkdir()
    path, tmp, old = (
        checkpoints / "buffer",
        checkpoints / ".buffer.tmp",
        checkpoints / ".buffer.old",
    )
    save_buffer(buffer_holding(100), path, 400)
    save_buffer(buffer_holding(200), checkpoints / "b", 500)
    # between the two renames: the new dump still at .buffer.tmp, the old one at .buffer.old
    path.rename(old)
    (checkpoints / "b").rename(tmp)
    assert loaded(path, 500) == 200 and loaded(path, 400) == 100
    # .buffer.tmp without frames.txt: written only in part, never loaded
    (tmp / "frames.txt").unlink()
    assert loaded(path, 500) is None and loaded(path, 400) == 100
    # a dump whose frames.txt names other frames than the checkpoint: not loaded, and a warning
    from walker_rl.buffer_dump import load_buffer

    with pytest.warns(UserWarning, match="saved at frame 400, the checkpoint at frame 500"):
        assert load_buffer(buffer_holding(0, 0), path, 500) is None
    assert old.is_dir()  # loading removes nothing


# ---- a replay buffer dump is read without running code from it ----


CRAFTED_JSON = {
    # a class of tensordict's registry whose loading calls a Tensor method the file names
    "storage/meta.json": lambda meta: {
        **meta,
        "_type": "<class 'tensordict._lazy._TransposedTensorDict'>",
    },
    "storage/next/meta.json": lambda meta: {**meta, "reward": {"custom_op": "transpose"}},
    "storage/storage_metadata.json": lambda meta: {**meta, "is_pytree": True},
}


@pytest.mark.parametrize("planted", sorted(CRAFTED_JSON))
def test_load_buffer_refuses_json_that_makes_loading_do_more_than_map_tensors(planted, tmp_path):
    from walker_rl.buffer_dump import load_buffer, save_buffer

    path = tmp_path / "buffer"
    save_buffer(buffer_holding(100), path, 400)
    file = path / planted
    if not file.exists():  # the small test buffer has no nested "next"
        (file.parent).mkdir(exist_ok=True)
        file.write_text(
            json.dumps(
                {"shape": [64], "device": "cpu", "_type": "<class 'tensordict._td.TensorDict'>"}
            )
        )
    file.write_text(json.dumps(CRAFTED_JSON[planted](json.loads(file.read_text()))))
    with pytest.raises(CheckpointError, match=f"refused, {planted} "):
        load_buffer(buffer_holding(0, 0), path, 400)


@pytest.mark.parametrize(
    "planted", ["prefetch.pkl", "storage/pickle.pkl", "transform.t", "storage/linked"]
)
def test_load_buffer_refuses_a_dump_whose_loading_would_run_code(planted, tmp_path):
    from walker_rl.buffer_dump import load_buffer, save_buffer

    RunsCode.marker = tmp_path / "code_ran"
    path = tmp_path / "buffer"
    save_buffer(buffer_holding(100), path, 400)
    if planted == "storage/linked":  # a folder outside the dump, holding a crafted pickle
        outside = tmp_path / "outside"
        outside.mkdir()
        (outside / "pickle.pkl").write_bytes(pickle.dumps(RunsCode()))
        (path / planted).symlink_to(outside, target_is_directory=True)
    else:
        (path / planted).write_bytes(pickle.dumps(RunsCode()))
    with pytest.raises(CheckpointError) as error:
        load_buffer(buffer_holding(0, 0), path, 400)
    message = str(error.value)
    assert message.startswith(f"replay buffer dump {path}: refused, {planted} ") and (
        "\n" not in message
    )
    assert not RunsCode.marker.exists()
    if planted == "prefetch.pkl":  # TorchRL's own loads really would run it
        with contextlib.suppress(Exception):  # whatever it does once the code has run
            buffer_holding(0, 0).loads(path)
        assert RunsCode.marker.exists()


def test_a_dump_of_a_real_run_passes_and_a_crafted_one_stops_resume_in_one_line(tmp_path):
    run_train(*SMALL, "total_episodes=2", run_dir=tmp_path)
    dump = tmp_path / "checkpoints" / "buffer"
    from walker_rl.buffer_dump import refuse_code

    refuse_code(dump)  # everything a real run's dump holds is plain data
    RunsCode.marker = tmp_path / "code_ran"
    (dump / "prefetch.pkl").write_bytes(pickle.dumps(RunsCode()))
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    result = resume_train(tmp_path, "total_episodes=4")
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: replay buffer dump {dump}: refused, prefetch.pkl ")
    assert result.stderr.count("\n") == 1
    assert not RunsCode.marker.exists()
    assert {p: p.read_bytes() for p in before} == before


def test_resume_writes_through_no_link_planted_in_the_run_directory(tmp_path):
    run = tmp_path / "run"
    run_train(*SMALL, "total_episodes=2", run_dir=run)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim.txt").write_text("untouched\n")
    # the fixed temporary names the atomic writes and the buffer dump once used
    for name in (".episodes.csv.tmp", ".updates.csv.tmp", ".summary.json.tmp"):
        (run / name).symlink_to(outside / "victim.txt")
    (run / "checkpoints" / ".buffer.tmp").symlink_to(outside, target_is_directory=True)
    (run / "evaluations.csv").unlink()
    (run / "evaluations.csv").symlink_to(outside / "created.csv")  # appending would create it
    result = resume_train(run, "total_episodes=3")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in outside.iterdir()) == ["victim.txt"]
    assert (outside / "victim.txt").read_text() == "untouched\n"
    assert [r["episode"] for r in episodes(run)] == ["1", "2", "3"]
    assert not (run / "episodes.csv").is_symlink()


@pytest.mark.parametrize(
    "knob,ceiling", [("sigma_a", 0.02), ("lr", 5e-6), ("updates_per_frame", 0.5)]
)
@pytest.mark.parametrize("walking_return,capped", [(-1000.0, True), (1000.0, False)])
def test_a_walking_cap_holds_after_a_walking_round_and_resume_keeps_it(
    knob, ceiling, walking_return, capped, tmp_path
):
    """Any first round passes a walking_return of -1000 and none passes 1000: the cap of
    schedule.walking_sigma_a / walking_lr / walking_updates_per_frame holds from the episode
    after the first kept round, through a resume, or never comes."""
    options = [
        f"schedule.walking_{knob}={ceiling}",
        f"schedule.walking_return={walking_return}",
        "checkpoint.best_eval_episodes=2",
    ]
    whole, split = whole_and_resumed(*SMALL, *options, tmp_path=tmp_path)
    rows_a, rows_b = episodes(whole), episodes(split)
    values = [float(r[knob]) for r in rows_a]
    assert values == [float(r[knob]) for r in rows_b]
    assert [r["return"] for r in rows_a] == [r["return"] for r in rows_b]
    a = load_checkpoint(whole / "checkpoints" / "last.pt")
    b = load_checkpoint(split / "checkpoints" / "last.pt")
    assert a["schedule"] == b["schedule"] and a["knobs"] == b["knobs"]
    walking_episode = json.loads((whole / "summary.json").read_text())["walking_episode"]
    if capped:
        assert walking_episode == 1 and a["schedule"]["ceilings"] == {knob: ceiling}
        assert values[0] > ceiling and values[1:] == pytest.approx([ceiling] * 3)
    else:
        assert walking_episode is None and a["schedule"]["ceilings"] == {}
        assert min(values) > ceiling  # the linear schedule alone


def test_a_training_episode_that_walks_caps_the_learning_rate_without_scoring(tmp_path):
    """With schedule.walking_training_return, the first training episode returning that much
    caps the learning rate from the next episode on, with no scoring rounds at all, and a
    resume remembers the returns that came before it."""
    reference = tmp_path / "reference"
    run_train(*SMALL, "total_episodes=4", run_dir=reference)
    returns = [float(r["return"]) for r in episodes(reference)]
    threshold = max(returns)
    walked = returns.index(threshold) + 1  # episodes up to it are the reference's
    options = [
        "schedule.walking_lr=5e-6",
        f"schedule.walking_training_return={threshold}",
        "checkpoint.best_eval_episodes=0",
    ]
    whole, split = whole_and_resumed(*SMALL, *options, tmp_path=tmp_path)
    rows = episodes(whole)
    assert [float(r["return"]) for r in rows[:walked]] == returns[:walked]
    assert [r["lr"] for r in rows] == [r["lr"] for r in episodes(split)]
    assert json.loads((whole / "summary.json").read_text())["walking_episode"] == walked
    assert json.loads((split / "summary.json").read_text())["walking_episode"] == walked
    lrs = [float(r["lr"]) for r in rows]
    assert min(lrs[:walked]) > 5e-6 and lrs[walked:] == pytest.approx([5e-6] * (4 - walked))


@pytest.mark.parametrize("device", DEVICES)
def test_n_step_run_resumes_with_the_frames_that_wait_for_their_windows(device, tmp_path):
    """The n-step transform holds back the last frames of a run; a resume picks them up (on
    the run's device), so the buffer and the networks end as the uninterrupted run's."""
    whole, split = whole_and_resumed(
        *SMALL, "agent.n_steps=3", f"device={device}", tmp_path=tmp_path
    )
    a = load_checkpoint(whole / "checkpoints" / "last.pt")
    b = load_checkpoint(split / "checkpoints" / "last.pt")
    assert len(a["n_step_return"]["waiting"]["observation"]) == 3
    for key, value in a["agent"]["loss"].items():
        assert torch.equal(value, b["agent"]["loss"][key]), key
    assert [r["return"] for r in episodes(whole)] == [r["return"] for r in episodes(split)]


def test_a_run_that_reclips_stored_rewards_resumes_to_the_same_episodes(tmp_path):
    """The dump keeps the raw rewards, and a resumed run re-clips them at the bound the
    schedule has reached, as the uninterrupted run does."""
    whole, split = whole_and_resumed(*SMALL, "replay.reclip_rewards=true", tmp_path=tmp_path)
    assert [r["return"] for r in episodes(whole)] == [r["return"] for r in episodes(split)]
    a = load_checkpoint(whole / "checkpoints" / "last.pt")
    b = load_checkpoint(split / "checkpoints" / "last.pt")
    assert a["knobs"]["min_reward"] < -8.0  # the bound moved after the first falls were stored
    for key, value in a["agent"]["loss"].items():
        assert torch.equal(value, b["agent"]["loss"][key]), key
    assert list((split / "checkpoints" / "buffer").rglob("raw_reward*"))
    clipped_once = tmp_path / "clipped_once"
    run_train(*SMALL, "total_episodes=4", run_dir=clipped_once)
    c = load_checkpoint(clipped_once / "checkpoints" / "last.pt")
    critics = [key for key in a["agent"]["loss"] if key.startswith("qvalue_network_params")]
    assert critics and any(  # the critics learned from the re-clipped falls
        not torch.equal(a["agent"]["loss"][key], c["agent"]["loss"][key]) for key in critics
    )
