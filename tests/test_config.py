"""Every config group composes into a valid TrainConfig; bad values get one clear line."""

import copy
import dataclasses
import functools
import importlib.util
import itertools
import types
import typing
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT
from forked_python import run_python
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from walker_rl.cli import command_line_error
from walker_rl.compose import CONF_DIR, compose_train_config
from walker_rl.config import (
    MAX_SEED,
    SCHEDULED_PARAMS,
    SCHEDULED_VALUE_CHECKS,
    ConfigError,
    EvalConfig,
    TrainConfig,
)
from walker_rl.config_loading import load_config, register_defaults


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


@pytest.mark.parametrize(
    "env,schedule,replay,logger",
    list(
        itertools.product(options("env"), options("schedule"), options("replay"), options("logger"))
    ),
)
def test_every_group_combination_composes(env, schedule, replay, logger):
    cfg = compose_train_config(
        [f"env={env}", f"schedule={schedule}", f"replay={replay}", f"logger={logger}"]
    )
    assert cfg.env.terrain == env
    assert cfg.replay.sampler == replay
    assert cfg.logger.backend == logger
    assert cfg.schedule.name == schedule


@pytest.mark.parametrize("experiment", options("experiment"))
def test_every_experiment_composes(experiment):
    cfg = compose_train_config([f"experiment={experiment}"])
    assert cfg.experiment == experiment


def test_the_default_is_the_walker_recipe_on_the_papers_final_set_up():
    cfg = compose_train_config()
    paper = compose_train_config(["experiment=paper_normal"])
    assert (cfg.schedule.name, cfg.replay.sampler, cfg.agent.critic_loss) == (
        "walker",
        "lap",
        "huber",
    )
    assert cfg.agent.critic_layer_norm and not paper.agent.critic_layer_norm
    assert (cfg.agent.updates_per_frame, paper.agent.updates_per_frame) == (4, 1)
    assert cfg.compile and not paper.compile
    assert cfg.checkpoint.best_eval_episodes == 10
    # the batch stays at the paper's starting 100 (the paper's set-up grows it to 512)
    assert cfg.agent.batch_size == paper.agent.batch_size == 100
    assert "batch_size" not in cfg.schedule.active() and "batch_size" in paper.schedule.active()
    # tau per target update is cut so that the targets move per frame as the paper's do: four
    # updates per frame update them twice a frame, the paper's one update every other frame
    target_updates_per_two_frames = 2 * cfg.agent.updates_per_frame // cfg.agent.policy_delay
    assert target_updates_per_two_frames == 4
    for ours, papers in (
        (cfg.agent.tau, paper.agent.tau),
        (cfg.schedule.tau.end, paper.schedule.tau.end),
    ):
        assert ours < papers
        assert 1 - (1 - ours) ** target_updates_per_two_frames == pytest.approx(papers, abs=0.005)
    # everything else is the paper's final normal set-up, schedules included
    paper_schedules = paper.schedule.active()
    del paper_schedules["batch_size"]
    schedules = cfg.schedule.active()
    schedules["tau"] = dataclasses.replace(schedules["tau"], end=paper_schedules["tau"].end)
    # more exploration noise until the trigger, the paper's schedule from its start after it
    assert schedules["sigma_a"].before_trigger == 0.3 > cfg.agent.sigma_a
    schedules["sigma_a"] = dataclasses.replace(schedules["sigma_a"], before_trigger=None)
    # the paper's target-smoothing noise until the trigger, more of it from there on
    assert schedules["sigma_t"].before_trigger == paper.agent.sigma_t < cfg.agent.sigma_t
    schedules["sigma_t"] = dataclasses.replace(
        schedules["sigma_t"], before_trigger=None, end=paper_schedules["sigma_t"].end
    )
    assert schedules == paper_schedules
    assert (cfg.agent.lr, cfg.agent.sigma_a, cfg.replay.capacity) == (
        paper.agent.lr,
        paper.agent.sigma_a,
        paper.replay.capacity,
    )


# the protocol's own keys: which run it is and when it stops
PROTOCOL_KEYS = (
    "seed={seed}",
    "total_episodes=200",
    "target_avg10=300",
    "progress=false",
    "threads=1",
    "checkpoint.save_buffer=true",
)


# the key of the runs that kept every best.pt candidate (KEPT_CANDIDATES_RUNS; training is the
# same either way: tested)
KEPT_CANDIDATES = ("checkpoint.keep_candidates=true",)
# the runs on to Gym's "solved": no early stop at the first 300, 250 episodes at most
SOLVED_KEYS = (
    "seed={seed}",
    "total_episodes=250",
    "progress=false",
    "threads=1",
    "checkpoint.save_buffer=true",
    *KEPT_CANDIDATES,
)


# runs on a CPU with bfloat16 instructions once the default was auto: seeds 0-4 named bfloat16,
# what auto picks there, seeds 5-9 ran auto itself; all kept every candidate. The runs of
# walker_noise_before_trigger and walker_candidate_average ran auto too; those of the other
# folders ran float32, as the default did before auto
BFLOAT16_RUNS = {
    "walker_bfloat16": lambda seed: "bfloat16" if seed < 5 else "auto",
    "walker_noise_before_trigger": lambda seed: "auto",
    "walker_candidate_average": lambda seed: "auto",
}
# the runs that kept every best.pt candidate, by folder: whether its seed did
KEPT_CANDIDATES_RUNS = {
    "walker_walking_lr_more": lambda seed: seed >= 10,
    "walker_bfloat16": lambda seed: True,
    "walker_candidate_average": lambda seed: seed >= 5,
}
# the overrides that keep the target-smoothing noise at the recipe's 0.2 from the trigger on
SIGMA_T_AT_TRIGGER_OFF = (
    "agent.sigma_t=0.2",
    "schedule.sigma_t.end=0.2",
    "schedule.sigma_t.before_trigger=null",
)
# what python train.py gained after the runs of the other folders, in order, each as the
# overrides that turn it off; a folder here ran the default with its first n of them
DEFAULT_CHANGES = (
    ("schedule.sigma_a.before_trigger=null",),
    ("agent.candidate_average_frames=0",),
    SIGMA_T_AT_TRIGGER_OFF,
)
DEFAULT_CHANGES_RUN = {"walker_noise_before_trigger": 1, "walker_candidate_average": 2}
# the runs of the default once it held the exploration noise at 0.3 until the trigger, and
# once best.pt's candidates were the moving average of the actor's weights
NOISE_BEFORE_TRIGGER_SEEDS = 7
CANDIDATE_AVERAGE_SEEDS = 8


@pytest.mark.parametrize(
    ("folder", "seed"),
    [("walker_walking_lr", seed) for seed in range(5)]
    + [("walker_walking_lr_more", seed) for seed in range(5, 12)]
    + [("walker_solved", seed) for seed in range(6)]
    + [("walker_bfloat16", seed) for seed in range(10)]
    + [("walker_noise_before_trigger", seed) for seed in range(NOISE_BEFORE_TRIGGER_SEEDS)]
    + [("walker_candidate_average", seed) for seed in range(CANDIDATE_AVERAGE_SEEDS)],
)
def test_the_runs_behind_the_readme_ran_the_default(folder, seed):
    """README and docs/results.md's Findings quote these runs as ``python train.py``, now or
    with its later changes turned off: each run's config.yaml is what ``python train.py``
    composes now, with only the protocol's keys added (``progress``, the progress
    bar, either way) and ``agent.hidden_matmul_dtype`` as the default's ``auto`` resolves
    on a CPU with bfloat16 instructions (``BFLOAT16_RUNS``) or as the runs before that default
    had it (float32)."""
    run_config = ROOT / "results" / folder / f"seed{seed}" / "config.yaml"
    recorded = OmegaConf.to_container(OmegaConf.load(run_config), resolve=True)
    if folder == "walker_solved":
        keys = SOLVED_KEYS
    else:
        kept = folder in KEPT_CANDIDATES_RUNS and KEPT_CANDIDATES_RUNS[folder](seed)
        keys = PROTOCOL_KEYS + (KEPT_CANDIDATES if kept else ())
    overrides = [key.format(seed=seed) for key in keys]
    for change in DEFAULT_CHANGES[DEFAULT_CHANGES_RUN.get(folder, 0) :]:
        overrides += change
    dtype = BFLOAT16_RUNS[folder](seed) if folder in BFLOAT16_RUNS else "float32"
    overrides.append(f"agent.hidden_matmul_dtype={dtype}")
    composed = dataclasses.asdict(compose_train_config(overrides))
    for config in (recorded, composed):
        config.pop("progress")
    for path, off in ADDED_SINCE.items():
        *groups, key = path
        recorded_group, composed_group = recorded, composed
        for group in groups:
            recorded_group, composed_group = recorded_group[group], composed_group[group]
        if key not in recorded_group:  # a run older than the key ran with it off
            assert composed_group.pop(key) == off, ".".join(path)
    assert recorded == composed


# keys added after those runs, with the values that leave training as the runs had it
ADDED_SINCE = {
    ("schedule", "walking_sigma_a"): None,
    ("schedule", "walking_return"): 300.0,
    ("schedule", "walking_lr"): None,
    ("schedule", "walking_updates_per_frame"): None,
    ("schedule", "walking_training_return"): None,
    ("agent", "n_steps"): 1,
    ("agent", "exploration_noise"): "gaussian",
    ("agent", "noise_exponent"): 1.0,
    ("checkpoint", "keep_candidates"): False,
    # the runs were far longer than this, so they compiled as compile_min_frames=5000 would
    ("compile_min_frames",): 5000,
    ("agent", "acting_average_frames"): 0,
    ("agent", "candidate_average_frames"): 0,
    ("agent", "hidden_matmul_dtype"): "float32",
    ("replay", "reclip_rewards"): False,
    ("stop_at_trigger",): False,
    **{("schedule", name, "before_trigger"): None for name in SCHEDULED_PARAMS},
}


@pytest.mark.parametrize(
    ("overrides", "dtype"),
    [
        ([], "auto"),
        (["env=hardcore"], "auto"),
        (["agent=fork"], "auto"),
        (["experiment=paper_normal"], "float32"),
        (["experiment=paper_hardcore"], "float32"),
        (["experiment=baseline"], "float32"),
        (["env=hardcore", "schedule=cosine"], "float32"),
    ],
)
def test_only_the_walker_learner_rounds_its_hidden_products(overrides, dtype):
    assert compose_train_config(overrides).agent.hidden_matmul_dtype == dtype


@pytest.mark.parametrize(
    ("overrides", "walking_lr"),
    [
        ([], 0.0001),
        (["env=hardcore"], 0.0001),
        (["agent=fork"], 0.0001),
        (["schedule.walking_lr=null"], None),
        (["env=hardcore", "schedule=cosine"], None),
        (["experiment=paper_normal"], None),
        (["experiment=paper_hardcore"], None),
        (["experiment=baseline"], None),
    ],
)
def test_only_the_walker_schedule_caps_the_learning_rate_once_best_pt_walks(overrides, walking_lr):
    assert compose_train_config(overrides).schedule.walking_lr == walking_lr


@pytest.mark.parametrize(
    ("overrides", "before", "after", "end"),
    [
        ([], 0.2, 0.3, 0.3),
        (["env=hardcore"], 0.2, 0.3, 0.3),
        (["env=hardcore", "schedule=cosine"], None, 0.2, 0.125),
        (["experiment=paper_normal"], None, 0.2, 0.2),
        (["experiment=paper_hardcore"], None, 0.2, 0.125),
        (["experiment=baseline"], None, 0.2, None),
    ],
)
def test_only_the_walker_schedule_raises_the_target_noise_from_the_trigger(
    overrides, before, after, end
):
    cfg = compose_train_config(overrides)
    assert cfg.schedule.sigma_t.before_trigger == before
    assert (cfg.agent.sigma_t, cfg.schedule.sigma_t.end) == (after, end)


def test_baseline_is_the_papers_initial_hyperparameters():
    cfg = compose_train_config(["experiment=baseline"])
    a = cfg.agent
    assert (a.lr, a.tau, a.gamma, a.sigma_a, a.sigma_t, a.batch_size) == (
        3e-4,
        0.05,
        0.99,
        0.1,
        0.2,
        100,
    )
    assert (a.noise_clip, a.policy_delay, cfg.replay.capacity) == (0.5, 2, 1_000_000)
    assert cfg.env.terrain == "normal" and cfg.replay.sampler == "uniform"
    assert cfg.schedule.active() == {}


def test_hardcore_cosine_is_the_papers_hardcore_row():
    cfg = compose_train_config(["env=hardcore", "schedule=cosine"])
    assert cfg.replay.sampler == "fade" and cfg.replay.capacity == 2_000_000
    assert cfg.schedule.horizon == 800 and cfg.schedule.stall_reward == 280
    assert (cfg.agent.lr, cfg.schedule.lr.end) == (0.000526, 0.00005)
    assert (cfg.env.min_reward, cfg.schedule.min_reward.end) == (-8.0, -30.0)
    assert (cfg.agent.sigma_t, cfg.schedule.sigma_t.end) == (0.2, 0.125)
    assert {p.kind for p in cfg.schedule.active().values()} == {"cosine"}
    assert set(cfg.schedule.active()) == {
        "lr",
        "tau",
        "sigma_a",
        "sigma_t",
        "min_reward",
        "batch_size",
    }


def test_paper_schedule_mix_depends_on_the_env():
    normal = compose_train_config(["env=normal", "schedule=paper"]).schedule
    hardcore = compose_train_config(["env=hardcore", "schedule=paper"]).schedule
    assert normal.lr.kind == hardcore.lr.kind == "cosine"
    assert normal.lr.horizon_scale == normal.batch_size.horizon_scale == 2.0
    assert (normal.batch_size.kind, hardcore.batch_size.kind) == ("cosine", "linear")
    assert normal.tau.kind == normal.sigma_a.kind == normal.min_reward.kind == "linear"
    # the paper's normal row keeps sigma_t at 0.2 and sets no sampler change
    assert compose_train_config(["env=normal", "schedule=paper"]).replay.sampler == "uniform"


def test_command_line_replay_choice_beats_the_env_default():
    assert compose_train_config(["env=hardcore", "replay=uniform"]).replay.sampler == "uniform"


BAD_VALUES = [
    ("agent.lr=0", "agent.lr=0"),
    ("agent.lr=-1", "agent.lr=-1"),
    ("agent.gamma=1.5", "agent.gamma=1.5"),
    ("agent.tau=0", "agent.tau=0"),
    ("checkpoint.best_eval_episodes=-1", "checkpoint.best_eval_episodes=-1"),
    ("agent.sigma_a=-0.1", "agent.sigma_a=-0.1"),
    ("agent.batch_size=2000000", "agent.batch_size=2000000"),
    ("total_frames=0", "total_frames=0"),
    ("agent.hidden_sizes=[]", "agent.hidden_sizes=[]"),
    ("agent.lr=abc", "agent.lr=abc"),
    ("replay.fade=0", "replay.fade=0"),
    ("replay.fade=-2", "replay.fade=-2"),
    ("schedule.horizon=0", "schedule.horizon=0"),
    ("schedule.lr.kind=exponential", "schedule.lr.kind=exponential"),
    ("env.min_reward=5", "env.min_reward=5"),
    ("schedule=linear schedule.min_reward.end=3", "schedule.min_reward.end=3"),
    ("schedule=linear schedule.lr.horizon_scale=0", "schedule.lr.horizon_scale=0"),
    ("device=tpu", "device=tpu"),
    ("replay.capacity=500 agent.learning_starts=1000", "agent.learning_starts=1000"),
    ("replay.reclip_rewards=true agent.n_steps=3", "agent.n_steps=3"),
    ("+agent.lrr=1", "agent.lrr"),
    (
        "schedule.walking_sigma_a=0.05 checkpoint.best_eval_episodes=0",
        "schedule.walking_sigma_a=0.05",
    ),
    ("schedule.walking_lr=0.0001 checkpoint.best_eval_episodes=0", "schedule.walking_lr=0.0001"),
]


@pytest.mark.parametrize("override,named", BAD_VALUES)
def test_bad_values_raise_a_config_error_naming_the_key(override, named):
    with pytest.raises(ConfigError) as error:
        compose_train_config(override.split())
    message = str(error.value)
    assert named in message and "\n" not in message
    assert "must" in message or "unknown" in message


@pytest.mark.parametrize(
    "override,named",
    [
        ("agent.lr=-1", "agent.lr"),
        ("replay.fade=0", "replay.fade"),
        ("device=cuda", "device"),
        ("seed=-1", "seed"),
        ("seed=99999999999", "seed"),
        ("agent.hidden_sizes=abc", "agent.hidden_sizes"),
        ("wandb.tags=5", "wandb.tags"),
    ],
)
def test_train_py_reports_bad_values_in_one_line_and_exits_nonzero(override, named, tmp_path):
    import torch

    if override == "device=cuda" and torch.cuda.is_available():
        pytest.skip("CUDA is available here")
    result = run_python(
        ["train.py", override, f"hydra.run.dir={tmp_path / 'run'}"], cwd=ROOT, timeout=120
    )
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [lines[-1]] and lines[0].startswith(f"error: {named}=")
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "run" / "episodes.csv").exists()


# ---- every declared key: a wrong type and an out-of-range value get one line naming the key ----

# Out-of-range values of every key with a range check, as typed on the command line.
TRAIN_OUT_OF_RANGE = {
    "seed": ["-1", "99999999999", str(MAX_SEED + 1)],
    "device": ["tpu"],
    "threads": ["0"],
    "total_frames": ["0"],
    "total_episodes": ["0"],
    "frames_per_batch": ["0"],
    "compile_backend": ["tvm"],
    "compile_batch_step": ["0"],
    "compile_min_frames": ["-1"],
    "env.terrain": ["moon"],
    "env.min_reward": ["5"],
    "env.recipe.lr": ["0"],
    "env.recipe.lr_end": ["-1"],
    "env.recipe.tau": ["0"],
    "env.recipe.tau_end": ["2"],
    "env.recipe.sigma_a": ["-0.1"],
    "env.recipe.sigma_a_end": ["-0.1"],
    "env.recipe.sigma_t": ["-0.1"],
    "env.recipe.sigma_t_end": ["-0.1"],
    "env.recipe.batch_size": ["0"],
    "env.recipe.batch_size_end": ["0"],
    "env.recipe.batch_size_kind": ["exponential"],
    "env.recipe.min_reward": ["1"],
    "env.recipe.min_reward_end": ["1"],
    "env.recipe.horizon": ["0"],
    "env.recipe.stall_reward": ["nan"],
    "env.recipe.buffer_size": ["0"],
    "agent.hidden_sizes": ["[]", "[0]"],
    "agent.lr": ["0", "inf"],
    "agent.tau": ["0", "1.5"],
    "agent.gamma": ["0", "1.5"],
    "agent.n_steps": ["0", "2.5"],
    "agent.sigma_a": ["-0.1"],
    "agent.sigma_t": ["-0.1"],
    "agent.noise_clip": ["-1"],
    "agent.policy_delay": ["0"],
    "agent.batch_size": ["0", "2000000"],
    "agent.updates_per_frame": ["0"],
    "agent.learning_starts": ["-1", "2000000"],
    "agent.random_init_episodes": ["-1"],
    "agent.critic_loss": ["l1"],
    "agent.acting_average_frames": ["-1"],
    "agent.candidate_average_frames": ["-1"],
    "agent.hidden_matmul_dtype": ["float16"],
    "agent.kind": ["sac"],
    "agent.exploration_noise": ["pink"],
    "agent.noise_exponent": ["-1", "inf"],
    "agent.fork.system_hidden_sizes": ["[]", "[0]"],
    "agent.fork.reward_hidden_sizes": ["[]", "[-1]"],
    "agent.fork.model_lr": ["0", "nan"],
    "agent.fork.horizon": ["0"],
    "agent.fork.weight": ["-0.1", "inf"],
    "agent.fork.weight_return": ["0"],
    "agent.fork.model_error_threshold": ["0"],
    "replay.sampler": ["lifo"],
    "replay.capacity": ["0"],
    "replay.fade": ["0"],
    "replay.priority_alpha": ["-1"],
    "replay.priority_floor": ["0"],
    "schedule.stall_reward": ["nan"],
    "schedule.horizon": ["0"],
    **{f"schedule.{p}.kind": ["exponential"] for p in SCHEDULED_PARAMS},
    **{f"schedule.{p}.horizon_scale": ["0"] for p in SCHEDULED_PARAMS},
    "schedule.lr.end": ["0"],
    "schedule.tau.end": ["0"],
    "schedule.sigma_a.end": ["-1"],
    "schedule.sigma_t.end": ["-1"],
    "schedule.min_reward.end": ["3"],
    "schedule.batch_size.end": ["0", "2000000", "100.5"],
    "schedule.updates_per_frame.end": ["0"],
    "schedule.lr.before_trigger": ["0"],
    "schedule.tau.before_trigger": ["0", "1.5"],
    "schedule.sigma_a.before_trigger": ["-1"],
    "schedule.sigma_t.before_trigger": ["-1"],
    "schedule.min_reward.before_trigger": ["3"],
    "schedule.batch_size.before_trigger": ["0", "2000000", "100.5"],
    "schedule.updates_per_frame.before_trigger": ["0"],
    "schedule.walking_sigma_a": ["-0.1", "inf"],
    "schedule.walking_lr": ["0", "inf"],
    "schedule.walking_updates_per_frame": ["0", "-1", "inf"],
    "schedule.walking_return": ["nan"],
    "schedule.walking_training_return": ["nan", "inf"],
    "logger.backend": ["stdout"],
    "logger.update_every": ["0"],
    "wandb.mode": ["sometimes"],
    "checkpoint.every_episodes": ["0"],
    "checkpoint.best_eval_episodes": ["-1"],
    "target_avg10": ["nan"],
    "objective_episodes": ["0"],
    "experiment": ["paper"],  # a config group: any name but its files is out of range
    # groups of keys (config groups or nested dataclasses): only a wrong type applies
    **{group: [] for group in ("env", "env.recipe", "agent", "agent.fork", "replay", "schedule")},
    **{group: [] for group in ("logger", "wandb", "checkpoint")},
    **{f"schedule.{p}": [] for p in SCHEDULED_PARAMS},
}
# Keys that take any value of their type: only a wrong type applies.
TRAIN_FREE = {
    "compile",
    "progress",
    "agent.critic_layer_norm",
    "agent.actor_layer_norm",
    "agent.fork.adaptive_weight",
    "replay.reclip_rewards",
    "stop_at_trigger",
    "schedule.name",
    "wandb.project",
    "wandb.entity",
    "wandb.group",
    "wandb.tags",
    "checkpoint.save_buffer",
    "checkpoint.keep_candidates",
    "resume",  # resume_run checks the directory itself
}
EVAL_OUT_OF_RANGE = {
    "episodes": ["0"],
    "seed": ["-1", "99999999999", str(MAX_SEED + 1)],
    "max_steps": ["0", "1601", "2.5"],
    "env": ["moon"],
    "video_episodes": ["-1"],
    "video_format": ["avi"],
    "video_fps": ["0"],
    "device": ["tpu"],
    "threads": ["0"],
}
EVAL_FREE = {"checkpoint", "video", "wandb"}


def declared_keys(cls: type, prefix: str = "") -> dict[str, Any]:
    """``{dotted key: type hint}`` for every field of ``cls``, nested dataclasses walked too."""
    keys: dict[str, Any] = {}
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        key, hint = f"{prefix}{field.name}", hints[field.name]
        keys[key] = hint
        if dataclasses.is_dataclass(hint):
            keys.update(declared_keys(hint, f"{key}."))
    return keys


def wrong_type_values(hint: Any) -> list[str]:
    """Command-line values that are not of type ``hint`` (None allowed where it is)."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = args[0]
    if dataclasses.is_dataclass(hint):
        return ["5"]
    if typing.get_origin(hint) is list:
        return ["abc", "[[1]]" if typing.get_args(hint) == (int,) else "[1]"]
    return {
        bool: ["abc", "1"],
        int: ["abc", "1.5", "true", "[1]"],
        float: ["abc", "true", "[1]"],
        str: ["5", "true", "[a]"],
    }[hint]


@functools.cache
def composed(conf_dir: Path, config_name: str) -> dict:
    from hydra import compose, initialize_config_dir

    register_defaults()
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        cfg = compose(config_name=config_name)
    return OmegaConf.to_container(cfg, resolve=True)


def first_error(override: str, conf_dir: Path, config_name: str, cls: type) -> str | None:
    """What train.py/eval.py report for ``override`` before anything starts, or None.

    Their two checks in their order: ``walker_rl.cli`` on the command line, then
    ``load_config`` on the composed mapping, with the value parsed by Hydra's own parser.
    """
    error = command_line_error([override], conf_dir)
    if error is not None:
        return error
    parsed = OverridesParser.create().parse_override(override)
    data = copy.deepcopy(composed(conf_dir, config_name))
    if cls is EvalConfig:
        data["checkpoint"] = data["checkpoint"] or "some.pt"
    *parents, leaf = parsed.key_or_group.split(".")
    node = data
    for part in parents:
        node = node[part]
    node[leaf] = parsed.value()
    try:
        load_config(cls, data)
    except ConfigError as error:
        return str(error)
    return None


CASES = [
    (TrainConfig, TRAIN_OUT_OF_RANGE, TRAIN_FREE, CONF_DIR, "config"),
    (EvalConfig, EVAL_OUT_OF_RANGE, EVAL_FREE, CONF_DIR / "eval", "eval"),
]


@pytest.mark.parametrize("cls,out_of_range,free,conf_dir,name", CASES, ids=["train", "eval"])
def test_every_declared_key_rejects_bad_values_in_one_line(cls, out_of_range, free, conf_dir, name):
    keys = declared_keys(cls)
    assert set(keys) == set(out_of_range) | free, "classify the new key in the tables above"
    assert not set(out_of_range) & free
    checked = 0
    for key, hint in keys.items():
        bad = [(v, False) for v in wrong_type_values(hint)]
        bad += [(v, True) for v in out_of_range.get(key, [])]
        for value, exact in bad:
            message = first_error(f"{key}={value}", conf_dir, name, cls)
            assert message is not None, f"{key}={value} was accepted"
            assert "\n" not in message, message
            named = f"{key}={value}" if exact else key
            assert named in message, (named, message)
            checked += 1
    assert checked > 2 * len(keys)


def test_a_logger_whose_package_is_missing_is_refused_in_one_line(monkeypatch):
    assert compose_train_config(["logger=tensorboard"]).logger.backend == "tensorboard"
    real_find_spec = importlib.util.find_spec

    def find_spec_without_tensorboard(name, *args):
        return None if name == "tensorboard" else real_find_spec(name, *args)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec_without_tensorboard)
    with pytest.raises(ConfigError) as refused:
        compose_train_config(["logger=tensorboard"])
    message = str(refused.value)
    assert "\n" not in message
    assert "logger=tensorboard" in message and "walker-rl[tensorboard]" in message
    assert compose_train_config(["logger=csv"]).logger.backend == "csv"


@pytest.mark.parametrize("cls,name,conf_dir", [(TrainConfig, "config", CONF_DIR)])
def test_the_walk_accepts_good_values(cls, name, conf_dir):
    for override in ("seed=0", f"seed={MAX_SEED}", "agent.lr=0.001", "wandb.tags=[a,b]"):
        assert first_error(override, conf_dir, name, cls) is None, override
    assert first_error(f"seed={MAX_SEED}", CONF_DIR / "eval", "eval", EvalConfig) is None


def test_every_scheduled_parameter_has_one_value_rule():
    # agent.*, env.recipe.* and schedule.*.end/before_trigger all check against this table
    assert tuple(SCHEDULED_VALUE_CHECKS) == SCHEDULED_PARAMS
