"""A branch continues its source's saved state with other schedule settings; bad input
writes nothing."""

import csv
import json
import shutil

import pytest
from conftest import ROOT, TINY, resume_train, run_train
from forked_python import run_python

from walker_rl.branch import branch_run
from walker_rl.checkpoint import load_checkpoint, save_checkpoint
from walker_rl.config import ConfigError

SOURCE = [
    *TINY,
    "frames_per_batch=1",  # episodes end on batch boundaries: a resume replays exactly
    "total_frames=5000",
    "checkpoint.save_buffer=true",
    "schedule=linear",
    "schedule.stall_reward=-200",  # fires at once, so the schedules move in episodes 3-4
    "schedule.horizon=3",
]


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("branch") / "source"
    run_train(*SOURCE, "total_episodes=2", run_dir=run_dir)
    return run_dir


def returns(run_dir):
    with open(run_dir / "episodes.csv", newline="") as file:
        return [row["return"] for row in csv.DictReader(file)]


def test_a_branch_continues_the_source_state_with_its_own_setting(source, tmp_path):
    original, source = source, tmp_path / "source"
    shutil.copytree(original, source)  # resumed here, the module's source stays at 2 episodes
    same, longer = tmp_path / "same", tmp_path / "longer"
    # a setting that cannot act in these episodes: the branch must replay the source exactly
    branch_run(source, same, ["schedule.walking_return=250"])
    branch_run(source, longer, ["schedule.horizon=300"])
    record = json.loads((longer / "branch.json").read_text())
    assert record["episode"] == 2 and record["changed"] == {"schedule.horizon": [3, 300]}
    assert (
        load_checkpoint(longer / "checkpoints" / "last.pt")["config"]["schedule"]["horizon"] == 300
    )
    for run_dir in (source, same, longer):
        result = resume_train(run_dir, "total_episodes=4")
        assert result.returncode == 0, result.stderr
    assert returns(same) == returns(source) and len(returns(source)) == 4
    knobs = {
        run_dir: load_checkpoint(run_dir / "checkpoints" / "last.pt")["knobs"]
        for run_dir in (source, same, longer)
    }
    assert knobs[same] == knobs[source]
    assert knobs[longer]["tau"] > knobs[source]["tau"]  # its schedule runs 100 times slower
    assert returns(longer)[:2] == returns(source)[:2]


def test_a_key_added_since_the_run_branches_from_the_default_it_ran_with(source, tmp_path):
    older, branched = tmp_path / "older", tmp_path / "branched"
    shutil.copytree(source, older)
    last = older / "checkpoints" / "last.pt"
    state = load_checkpoint(last)
    del state["config"]["schedule"]["walking_training_return"]  # as a run made before the key
    save_checkpoint(last, state)
    record = branch_run(older, branched, ["schedule.walking_training_return=250"])
    assert record["changed"] == {"schedule.walking_training_return": [None, 250]}
    saved = load_checkpoint(branched / "checkpoints" / "last.pt")["config"]
    assert saved["schedule"]["walking_training_return"] == 250


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["agent.lr=0.001"], "agent.lr: a branch may change only keys under 'schedule.'"),
        (["schedule.no_such_key=1"], "schedule.no_such_key: the run's config has no such key"),
        (["schedule.walking_lr=-1"], "schedule.walking_lr=-1: must be a finite number > 0"),
        ([], "no key=value given"),
    ],
)
def test_bad_branches_are_refused_before_anything_is_written(source, tmp_path, overrides, message):
    target = tmp_path / "target"
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        branch_run(source, target, overrides)
    assert not target.exists()


def test_a_walking_cap_already_applied_cannot_be_branched_away(source, tmp_path):
    capped = tmp_path / "capped"
    capped.mkdir()
    (capped / "checkpoints").mkdir()
    state = load_checkpoint(source / "checkpoints" / "last.pt")
    state["summary"]["walking_episode"] = 2
    save_checkpoint(capped / "checkpoints" / "last.pt", state)
    with pytest.raises(ConfigError, match="already applied after episode 2"):
        branch_run(capped, tmp_path / "target", ["schedule.walking_lr=null"])


def test_the_command_line_says_one_line_and_leaves_an_existing_run_alone(source, tmp_path):
    before = (source / "episodes.csv").read_bytes()
    result = run_python(
        ["-m", "walker_rl.branch", str(tmp_path), str(source), "schedule.horizon=9"], cwd=ROOT
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "nothing to branch from" in result.stderr
    result = run_python(
        ["-m", "walker_rl.branch", str(source), str(source), "schedule.horizon=9"], cwd=ROOT
    )
    assert result.returncode == 2 and "not empty" in result.stderr
    assert (source / "episodes.csv").read_bytes() == before
