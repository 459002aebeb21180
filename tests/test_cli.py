"""Command-line mistakes Hydra would report in many lines get one line and exit code 2."""

import os
import subprocess

import pytest
from conftest import TINY, run_train
from forked_python import run_python

from walker_rl.cli import command_line_error, group_options
from walker_rl.compose import CONF_DIR

ROOT = CONF_DIR.parent


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    return run_python([script, *args], cwd=ROOT, timeout=120)


def test_group_options_mirror_the_conf_dirs():
    groups = group_options(CONF_DIR)
    assert groups["env"] == ["hardcore", "normal"]
    assert "cosine" in groups["schedule"] and "fade" in groups["replay"]
    assert "hydra" not in groups


@pytest.mark.parametrize(
    "args,expected",
    [
        (["env=moon"], "env=moon: no such option; choose one of hardcore, normal"),
        (["schedule=exp"], "schedule=exp: no such option; choose one of "),
        (
            ["-m", "replay=uniform,lifo"],
            f"replay=lifo: no such option; choose one of {', '.join(options('replay'))}",
        ),
        (["experiment=paper"], "experiment=paper: no such option; choose one of baseline, "),
    ],
)
def test_unknown_group_option_is_one_line(args, expected, tmp_path):
    result = run("train.py", *args, f"hydra.run.dir={tmp_path / 'run'}")
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: {expected}")
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


@pytest.mark.parametrize(
    "script,arg,expected",
    [
        ("train.py", "total_episode=3", "total_episode: unknown key; allowed under the top "),
        ("train.py", "agent.foo=1", "agent.foo: unknown key; allowed under agent: acting_average_"),
        ("train.py", "schedule.sigma_a.horizon=2", "schedule.sigma_a.horizon: unknown key; "),
        ("eval.py", "episode=3", "episode: unknown key; allowed under the top level: checkpoint"),
    ],
)
def test_unknown_key_is_one_line(script, arg, expected, tmp_path):
    run_dir = tmp_path / "run"
    result = run(script, arg, "checkpoint=nowhere.pt", f"hydra.run.dir={run_dir}")
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: {expected}")
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not run_dir.exists()


@pytest.mark.parametrize(
    "arg",
    [
        "env.recipe.lr=0.001",
        "schedule.sigma_a.horizon_scale=0.5",
        "agent.fork.horizon=3",
        "env=hardcore",
        "hydra/launcher=joblib",
        "hydra.launcher.n_jobs=2",
        "+extra=1",
        "experiment=paper_normal",
        "learner=td3",
    ],
)
def test_known_keys_and_hydra_syntax_pass_the_key_check(arg):
    from walker_rl.config import TrainConfig

    assert command_line_error([arg], CONF_DIR, TrainConfig) is None


def test_unwritable_run_dir_is_one_line(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    result = run("train.py", f"hydra.run.dir={blocker / 'run'}")
    assert result.returncode == 2
    assert (
        result.stderr
        == f"error: hydra.run.dir={blocker / 'run'}: cannot write there (Not a directory)\n"
    )
    assert blocker.read_text() == "not a directory"


def test_eval_py_reports_a_bad_terrain_in_one_line(tmp_path):
    result = run("eval.py", "checkpoint=missing.pt", "env=moon", f"hydra.run.dir={tmp_path}")
    assert result.returncode == 2
    assert result.stderr == "error: env=moon: must be one of normal, hardcore\n"


@pytest.mark.parametrize(
    "arg,expected",
    [
        ("seed=-1", "error: seed=-1: must be an integer in 0..2147483647\n"),
        ("seed=99999999999", "error: seed=99999999999: must be an integer in 0..2147483647\n"),
        ("episodes=abc", "error: episodes=abc: must be an integer\n"),
    ],
)
def test_eval_py_reports_a_bad_value_in_one_line(arg, expected, tmp_path):
    result = run("eval.py", "checkpoint=missing.pt", arg, f"hydra.run.dir={tmp_path}")
    assert result.returncode == 2
    assert result.stderr == expected


def test_eval_py_refuses_to_write_into_a_training_run(tmp_path):
    record = tmp_path / ".hydra" / "overrides.yaml"
    record.parent.mkdir()
    record.write_text("- seed=3\n")
    (tmp_path / "episodes.csv").write_text("episode,return\n")
    result = run("eval.py", f"checkpoint={tmp_path}", f"hydra.run.dir={tmp_path}")
    assert result.returncode == 2
    assert result.stderr == (
        f"error: hydra.run.dir={tmp_path}: holds a training run, whose .hydra/ record eval.py "
        f"would overwrite; give the evaluation a directory of its own, e.g. "
        f"hydra.run.dir={tmp_path / 'eval'}\n"
    )
    assert record.read_text() == "- seed=3\n" and sorted(p.name for p in tmp_path.iterdir()) == [
        ".hydra",
        "episodes.csv",
    ]


@pytest.mark.parametrize(
    "content,cause",
    [
        (b"episodes: 100\n", "not a torch checkpoint (neither a zip archive nor a pickle)"),
        (b"PK\x03\x04" + bytes(100), "a truncated or corrupt torch checkpoint"),
    ],
)
def test_eval_py_says_why_a_checkpoint_is_unusable(content, cause, tmp_path):
    path = tmp_path / "model.pt"
    path.write_bytes(content)
    result = run("eval.py", f"checkpoint={path}", f"hydra.run.dir={tmp_path / 'out'}")
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: checkpoint {path}: {cause}")
    assert result.stderr.count("\n") == 1
    assert path.read_bytes() == content


def test_a_run_prints_no_torchrl_info_lines_unless_asked(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "RL_LOGGING_LEVEL"}
    tiny = [
        *TINY,
        "total_frames=100",
        "checkpoint.best_eval_episodes=0",
        "schedule.walking_lr=null",
    ]
    quiet = run_train(*tiny, run_dir=tmp_path / "quiet", env=env)
    assert "[torchrl][INFO]" not in quiet.stdout + quiet.stderr
    asked = run_train(*tiny, run_dir=tmp_path / "asked", env={**env, "RL_LOGGING_LEVEL": "INFO"})
    assert "[torchrl][INFO]" in asked.stdout + asked.stderr  # the line the first run left out


def test_good_command_lines_pass(tmp_path):
    assert command_line_error(["env=hardcore", "schedule=cosine", "replay=null"], CONF_DIR) is None
    assert command_line_error(["-m", "seed=0,1", "env=normal,hardcore"], CONF_DIR) is None
    assert command_line_error([f"hydra.run.dir={tmp_path / 'new' / 'run'}"], CONF_DIR) is None
    assert (tmp_path / "new" / "run").is_dir()
    assert command_line_error(["hparams_search=choice(optuna)"], CONF_DIR) is None
