"""Every script in scripts/ answers ``--help`` and runs in its quick mode, in seconds.

The quick modes are smoke tests: they check that each script's every part still runs against
the current code, not what it measures. The scripts that read a training run get a tiny one.
"""

import re
import subprocess

import pytest
from conftest import ROOT, TINY, run_train
from forked_python import run_python

from walker_rl.bench import SMOKE_TEST

SCRIPTS = ROOT / "scripts"
# the arguments of each script's quick run; RUN is replaced by a tiny run's directory and
# TMP by a fresh directory
QUICK_ARGS = {
    "candidate_falls.py": ["--quick"],
    "checkpoint_replay.py": ["RUN", "--checkpoint", "last.pt", "--episodes", "1"],
    "collection_parts.py": ["--quick"],
    "critic_loop_update.py": ["--quick"],
    "compile_guards.py": ["--quick"],
    "compile_time.py": ["--quick"],
    "measure_buffer_dump.py": ["--quick", "--dir", "TMP"],
    "memory_table.py": ["RUN", "--every", "100"],
    "memory_vs_batch.py": ["--quick"],
    "selection_replay.py": ["--quick"],
    "time_to_walker.py": ["--quick"],
    "update_profile.py": ["--quick", "--whole-step"],
    "whole_step_ops.py": [],
    "whole_step_update.py": ["--quick"],
}
# what each one's output must hold beyond a markdown table row or its summary line
EXPECTED = {
    "candidate_falls.py": "| candidate of episode | sigma_a | online actor: falls, mean |",
    "checkpoint_replay.py": "| episode | recorded return (length) | noisy policy | actor alone |",
    "collection_parts.py": "| Collector, 10 frames per batch |",
    "critic_loop_update.py": "| compiled update, critics one by one |",
    "compile_guards.py": "| compiled, own code, tensor and global-state guards (the pipeline's) |",
    "compile_time.py": "| inductor cache | first update (critic loss compiles) |",
    "measure_buffer_dump.py": "items=10000 dump_s=",
    "memory_table.py": "| episode | frames | RSS MB | buffer MB | RSS - buffer MB | batch size |",
    "memory_vs_batch.py": "| 8 | 250 |",
    "selection_replay.py": "its own 2 episodes per round replayed its choices",
    "time_to_walker.py": "| best.pt from episode | minutes | mean | min | falls |",
    "update_profile.py": "| one graph per step, plain tensors |",
    "whole_step_ops.py": "| **all operators** |",
    "whole_step_update.py": "| one graph per step, through TorchRL's losses |",
}


def run_script(name: str, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return run_python([str(SCRIPTS / name), *args], cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("tiny_run")
    run_train(*TINY, "logger=none", run_dir=run_dir)
    return run_dir


def test_every_script_has_a_quick_run():
    assert {path.name for path in SCRIPTS.glob("*.py")} == set(QUICK_ARGS)


def test_the_docs_cite_only_scripts_that_exist():
    cited = set()
    for doc in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        cited |= set(re.findall(r"scripts/(\w+\.py)", doc.read_text()))
    assert cited, "no doc cites a script"
    assert cited <= set(QUICK_ARGS), f"cited but missing: {sorted(cited - set(QUICK_ARGS))}"


@pytest.mark.parametrize("name", sorted(QUICK_ARGS))
def test_help(name):
    done = run_script(name, "--help", timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("usage:")


@pytest.mark.parametrize("name", sorted(QUICK_ARGS))
def test_quick_run(name, tiny_run, tmp_path):
    replace = {"RUN": str(tiny_run), "TMP": str(tmp_path / "out")}
    args = [replace.get(arg, arg) for arg in QUICK_ARGS[name]]
    done = run_script(name, *args)
    assert done.returncode == 0, done.stderr[-3000:]
    assert EXPECTED[name] in done.stdout, done.stdout[-2000:]
    if "--quick" in args:  # labelled as a smoke test, first and last
        lines = done.stdout.strip().splitlines()
        assert SMOKE_TEST in lines[0] and SMOKE_TEST in lines[-1], done.stdout[-2000:]


def test_update_profile_of_the_walker_learner_counts_four_updates_per_frame():
    done = run_script("update_profile.py", "--quick", "--walker", "--no-sb3")
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ceiling, 4 update(s)' matrix products + env step per frame" in done.stdout


def test_selection_replay_scores_every_candidate_with_score_all():
    done = run_script("selection_replay.py", "--quick", "--score-all")
    assert done.returncode == 0, done.stderr[-3000:]
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ") and "yes" in line]
    assert rows, done.stdout[-2000:]  # the first candidate is always kept
