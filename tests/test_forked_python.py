"""The suite's forked ``python`` commands behave as fresh interpreters do."""

import os
import subprocess
import sys

import forked_python
import pytest
from conftest import ROOT, TINY
from forked_python import run_python

NEEDS_FORK = pytest.mark.skipif(
    not forked_python._SERVER.usable(),
    reason="commands run fresh here: CUDA, or WALKER_TESTS_FORK=0",
)


@NEEDS_FORK
@pytest.mark.parametrize(
    "args",
    [
        ["train.py", "env=moon", "hydra.run.dir={run_dir}"],  # bad input: one line, exit 2
        ["-m", "walker_rl.bench", "--threads", "0"],  # a module's own argument check
        ["eval.py", "checkpoint=missing.pt", "hydra.run.dir={run_dir}"],
        ["train.py", "--help"],  # stdout, exit 0
    ],
    ids=["bad-input", "module-argument-check", "missing-checkpoint", "help"],
)
def test_a_forked_command_gives_what_a_fresh_interpreter_gives(args, tmp_path):
    args = [arg.format(run_dir=tmp_path) for arg in args]
    forked = run_python(args, cwd=ROOT, timeout=120)
    assert forked_python._SERVER.usable()  # so the command above was forked
    fresh = subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (forked.returncode, forked.stdout, forked.stderr) == (
        fresh.returncode,
        fresh.stdout,
        fresh.stderr,
    )


@NEEDS_FORK
def test_a_forked_command_runs_in_the_callers_environment(tmp_path, monkeypatch):
    """TorchRL reads RL_LOGGING_LEVEL when it is imported: a server preloaded without it
    would give the command another logger level than a fresh interpreter gives it."""
    script = tmp_path / "level.py"
    script.write_text("import logging, torchrl\nprint(logging.getLogger('torchrl').level)\n")
    before = run_python([str(script)], cwd=tmp_path, timeout=120)
    monkeypatch.setenv("RL_LOGGING_LEVEL", "ERROR")
    after = run_python([str(script)], cwd=tmp_path, timeout=120)
    fresh = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert after.stdout == fresh.stdout == "40\n" != before.stdout


@NEEDS_FORK
def test_a_forked_command_past_its_timeout_is_killed(tmp_path):
    with pytest.raises(subprocess.TimeoutExpired):
        run_python(
            ["train.py", *TINY, "total_frames=100000", f"hydra.run.dir={tmp_path}"],
            cwd=ROOT,
            timeout=3,
        )
    result = run_python(["train.py", "env=moon"], cwd=ROOT, timeout=120)
    assert result.returncode == 2  # the server goes on serving


def test_fork_can_be_turned_off():
    env = {**os.environ, "WALKER_TESTS_FORK": "0"}
    code = "import forked_python; print(forked_python._SERVER.usable())"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT / "tests", env=env, capture_output=True, text=True
    )
    assert done.stdout.strip() == "False"
