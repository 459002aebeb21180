import os
import subprocess
from pathlib import Path

import pytest
import torch
from forked_python import run_python

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("WANDB_MODE", "offline")
torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parent.parent

# Small networks and a few hundred frames: enough to exercise every path of a real run.
TINY = [
    "agent.hidden_sizes=[32,32]",
    "agent.learning_starts=50",
    "total_frames=300",
    "progress=false",
    "checkpoint.every_episodes=1",
    # the default compiles the losses; eager keeps each tiny run's start-up to a second
    # (tests/test_compile.py and test_training.py's default runs cover compiling)
    "compile=false",
]


NEEDS_CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
# For tests parametrised over devices: "cuda" runs where a GPU is present and skips elsewhere.
DEVICES = ["cpu", pytest.param("cuda", marks=NEEDS_CUDA)]


def expected_updates(total_frames: int, first_update: int, frames_per_batch: int) -> int:
    """Updates in a run of ``total_frames`` (a multiple of the batch), one per frame.

    They start with the first collector batch after which the buffer holds ``first_update``
    transitions, and every frame of that batch and the later ones gets one.
    """
    first_batch_end = -(-first_update // frames_per_batch) * frames_per_batch
    return total_frames - first_batch_end + frames_per_batch


def run_train(
    *overrides: str, run_dir: Path, check: bool = True, env: dict | None = None
) -> subprocess.CompletedProcess:
    """``python train.py`` in a process of its own, as a user runs it, writing into ``run_dir``."""
    result = run_python(
        ["train.py", *overrides, f"hydra.run.dir={run_dir}"], cwd=ROOT, timeout=600, env=env
    )
    if check and result.returncode != 0:
        raise AssertionError(f"train.py failed ({result.returncode}):\n{result.stderr[-3000:]}")
    return result


def whole_and_resumed(*overrides: str, tmp_path: Path) -> tuple[Path, Path]:
    """The same 4-episode run twice: in one go (``whole``), and stopped after 2 episodes and
    resumed with ``python train.py resume=...`` (``split``); returns both run directories."""
    whole, split = tmp_path / "whole", tmp_path / "split"
    run_train(*overrides, "total_episodes=4", run_dir=whole)
    run_train(*overrides, "total_episodes=2", run_dir=split)
    result = resume_train(split, "total_episodes=4")
    assert result.returncode == 0, result.stderr
    return whole, split


def resume_train(run_dir: Path, *overrides: str) -> subprocess.CompletedProcess:
    """``python train.py resume=RUN_DIR OVERRIDES`` in a process of its own, as a user runs it."""
    return run_python(["train.py", f"resume={run_dir}", *overrides], cwd=ROOT, timeout=300)


def assert_same_optimizer_moments(a: dict, b: dict, names: tuple[str, ...]) -> None:
    """Every Adam moment of the optimisers ``names`` is equal in agent states ``a`` and ``b``."""
    for name in names:
        for i, moments in a[name]["state"].items():
            for key, value in moments.items():
                assert torch.equal(value, b[name]["state"][i][key]), (name, key)


@pytest.fixture
def tiny() -> list[str]:
    return list(TINY)
