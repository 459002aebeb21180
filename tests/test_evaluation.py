"""eval.py against independent recomputation, videos, plots, and safe checkpoint loading."""

import json
import os
import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from conftest import NEEDS_CUDA, ROOT, TINY, run_train
from forked_python import run_python

from walker_rl.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from walker_rl.devices import resolve_hidden_matmul_dtype
from walker_rl.evaluation import (
    actor_from_checkpoint,
    resolve_checkpoint,
    run_episodes,
    run_name_of,
    summarize,
)


def best_actor(run_dir):
    """The actor eval.py plays for ``run_dir``: its ``best.pt``'s."""
    return actor_from_checkpoint(load_checkpoint(resolve_checkpoint(run_dir)))


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    # in a folder of its own: the plot test passes the parent, which holds this run only
    run_dir = tmp_path_factory.mktemp("runs") / "trained"
    run_train(*TINY, run_dir=run_dir)
    return run_dir


@pytest.mark.parametrize(
    "checkpoint",
    ["seed3/checkpoints/best.pt", "seed3/checkpoints/candidates/episode_42.pt", "seed3/x.pt"],
)
def test_an_evaluation_is_named_after_the_run_of_its_checkpoint(checkpoint, tmp_path):
    assert run_name_of(tmp_path / checkpoint) == "seed3"


def run_eval(*overrides, out_dir):
    return run_python(["eval.py", *overrides, f"hydra.run.dir={out_dir}"], cwd=ROOT, timeout=600)


def gymnasium_returns(actor, seeds, hardcore=False):
    """The same episodes with plain gymnasium calls and the actor's torch network."""
    net = actor.module
    returns = []
    for seed in seeds:
        env = gym.make("BipedalWalker-v3", hardcore=hardcore)
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            with torch.no_grad():
                action = net(torch.as_tensor(obs, dtype=torch.float32)).numpy()
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns


def test_eval_json_matches_an_independent_gymnasium_rollout(trained_run, tmp_path):
    result = run_eval(f"checkpoint={trained_run}", "episodes=3", "seed=7", out_dir=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "mean_return" in result.stdout  # the printed table
    report = json.loads((tmp_path / "eval.json").read_text())
    actor = best_actor(trained_run)
    expected = gymnasium_returns(actor, [7, 8, 9])
    got = [e["episode_return"] for e in report["per_episode"]]
    assert got == pytest.approx(expected, abs=1e-2)
    assert report["mean_return"] == pytest.approx(np.mean(expected), abs=1e-2)
    assert report["std_return"] == pytest.approx(np.std(expected), abs=1e-2)
    assert report["min_return"] <= report["mean_return"] <= report["max_return"]
    assert report["fraction_300"] == 0.0 and report["solved"] is False
    assert 0 <= report["fraction_fell"] <= 1 and report["seeds"] == [7, 9]
    ran = yaml.safe_load((trained_run / "config.yaml").read_text())["agent"]["hidden_matmul_dtype"]
    assert report["hidden_matmul_dtype"] == resolve_hidden_matmul_dtype(ran, "cpu")


def test_eval_py_plays_another_terrain(trained_run, tmp_path):
    result = run_eval(f"checkpoint={trained_run}", "episodes=1", "env=hardcore", out_dir=tmp_path)
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "eval.json").read_text())["terrain"] == "hardcore"


def test_max_steps_ends_each_episode_there(trained_run):
    actor = best_actor(trained_run)
    full, _ = run_episodes(actor, "normal", [3, 4])
    assert min(result.length for result in full) > 5  # neither falls within five steps
    cut, _ = run_episodes(actor, "normal", [3, 4], max_steps=5)
    assert [result.length for result in cut] == [5, 5]


def test_same_seed_same_numbers_and_terrain_override(trained_run):
    actor = best_actor(trained_run)
    first = summarize(run_episodes(actor, "normal", [3, 4])[0])
    second = summarize(run_episodes(actor, "normal", [3, 4])[0])
    hardcore = summarize(run_episodes(actor, "hardcore", [3, 4])[0])
    assert first == second
    assert hardcore != first


def test_solved_needs_100_consecutive_episodes_averaging_300():
    from walker_rl.evaluation import EpisodeResult

    good = [EpisodeResult(i, 310.0, 1000, False) for i in range(100)]
    assert summarize(good)["solved"] is True
    assert summarize(good[:99])["solved"] is False
    bad = good[:50] + [EpisodeResult(0, -100.0, 50, True)] * 30 + good[:50]
    assert summarize(bad)["solved"] is False and summarize(bad)["fraction_fell"] > 0


@pytest.mark.parametrize(
    "video_format,device",
    [("mp4", "cpu"), ("gif", "cpu"), pytest.param("mp4", "cuda", marks=NEEDS_CUDA)],
)
def test_video_decodes_with_one_frame_per_step(trained_run, tmp_path, video_format, device):
    import imageio.v3 as iio

    result = run_eval(
        f"checkpoint={trained_run}",
        "episodes=1",
        "max_steps=120",  # a video of 120 frames at most, not of up to 1600
        "video=true",
        f"video_format={video_format}",
        f"device={device}",  # the actor's device; the env steps on the CPU
        out_dir=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "eval.json").read_text())
    (video,) = report["videos"]
    length = report["per_episode"][0]["length"]
    assert length <= 120 and report["max_steps"] == 120
    frames = iio.imread(video, index=None)
    assert frames.shape[-1] == 3 and frames.std() > 0
    if video_format == "mp4":
        assert frames.shape[0] == length
    else:  # GIF writers merge repeated frames into longer ones: count time instead
        from PIL import Image, ImageSequence

        with Image.open(video) as gif:
            total_ms = sum(frame.info["duration"] for frame in ImageSequence.Iterator(gif))
        assert total_ms == pytest.approx(length * 20, rel=0.01)  # 50 frames per second


def test_plot_draws_a_png_from_runs(trained_run, tmp_path):
    out = tmp_path / "curves.png"
    result = run_python(
        ["-m", "walker_rl.plot", str(trained_run), str(trained_run.parent), "-o", str(out)],
        cwd=ROOT,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


class Exploit:
    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_crafted_pickle_checkpoint_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "pwned"
    Exploit.marker = marker
    evil = tmp_path / "evil.pt"
    torch.save({"format": "walker-rl-checkpoint", "version": 1, "payload": Exploit()}, evil)
    with pytest.raises(CheckpointError, match="evil.pt"):
        load_checkpoint(evil)
    plain = tmp_path / "plain.pt"
    plain.write_bytes(pickle.dumps(Exploit()))
    with pytest.raises(CheckpointError, match="plain.pt"):
        load_checkpoint(plain)
    assert not marker.exists()


@pytest.mark.parametrize("kind", ["missing", "random", "foreign", "version"])
def test_unusable_checkpoints_give_one_clear_line(kind, tmp_path):
    path = tmp_path / f"{kind}.pt"
    if kind == "random":
        path.write_bytes(os.urandom(2048))
    elif kind == "foreign":
        torch.save({"weights": torch.zeros(3)}, path)
    elif kind == "version":
        save_checkpoint(path, {})
        state = torch.load(path, weights_only=True)
        torch.save({**state, "version": 99}, path)
    result = run_eval(f"checkpoint={path}", "episodes=1", out_dir=tmp_path / "out")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "Traceback" not in result.stderr
