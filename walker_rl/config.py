"""The typed configuration of a run, and the checks that turn bad input into one clear line.

Hydra composes ``conf/*.yaml`` into a plain mapping; ``walker_rl.config_loading`` converts it
into these dataclasses, checking every type, and each dataclass checks its values. Builders
downstream take typed arguments from them; only ``training.train`` and the ``Bookkeeping`` it
hands every episode to hold the whole ``TrainConfig`` (every checkpoint records it). Every
field is documented where it is declared.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

TERRAINS = ("normal", "hardcore")
EPISODE_TIME_LIMIT = 1600  # BipedalWalker-v3 truncates its episodes after this many steps
SAMPLERS = ("uniform", "fade", "lap", "fade_lap")
PRIORITISED_SAMPLERS = ("lap", "fade_lap")
CRITIC_LOSSES = ("l2", "huber")
AGENT_KINDS = ("td3", "fork")
EXPLORATION_NOISES = ("gaussian", "colored")
HIDDEN_MATMUL_DTYPES = ("float32", "bfloat16", "auto")
SCHEDULE_KINDS = ("constant", "linear", "cosine")
SCHEDULED_PARAMS = (
    "lr",
    "tau",
    "sigma_a",
    "sigma_t",
    "min_reward",
    "batch_size",
    "updates_per_frame",
)
LOGGERS = ("csv", "none", "wandb", "tensorboard")
WANDB_MODES = ("online", "offline", "disabled")
COMPILE_BACKENDS = ("aot_eager", "inductor")
MAX_SELECTION_EPISODES = 1000  # best.pt's scoring rounds each take this many env seeds
DEFAULT_COMPILE_BACKEND = "inductor"


class ConfigError(ValueError):
    """A bad configuration value; the message is one line naming the key, value and rule."""


@dataclass
class RecipeConfig:
    """One row of the paper's section 2 table: where a scheduled run starts and ends.

    Every scheduled option reads it (``schedule=linear|cosine|paper|walker``, through
    ``conf/schedule/paper_values.yaml``, which copies these values into the agent and the
    schedule); ``learner=walker`` overrides its tau. ``schedule=none`` ignores it.
    """

    lr: float = 0.000526  # learning rate at the start ...
    lr_end: float = 0.00001  # ... and at the end of its schedule
    tau: float = 0.25  # soft-update rate at the start ...
    tau_end: float = 0.05  # ... and at the end
    sigma_a: float = 0.18  # exploration noise std at the start ...
    sigma_a_end: float = 0.05  # ... and at the end
    sigma_t: float = 0.2  # target smoothing noise std at the start ...
    sigma_t_end: float = 0.2  # ... and at the end
    batch_size: int = 100  # batch size at the start ...
    batch_size_end: int = 512  # the table's "min" batch size of 512 is where it grows to
    batch_size_kind: str = "cosine"  # the paper: cosine on normal, linear on hardcore
    min_reward: float = -8.0  # reward floor (env.min_reward) at the start ...
    min_reward_end: float = -100.0  # ... and at the end (-100: no clipping left)
    horizon: int = 60  # t', episodes from the trigger to the end values (lr, batch size: 2 t')
    stall_reward: float = 60.0  # a clipped return above this starts the schedules
    buffer_size: int = 1_500_000  # replay.capacity of a scheduled run

    def __post_init__(self) -> None:
        # the same rules as the keys these values are copied into, so that a bad recipe value
        # is reported under the key that was typed, not under agent.* or schedule.*
        for name, check in SCHEDULED_VALUE_CHECKS.items():
            for field_name in (name, f"{name}_end"):
                if hasattr(self, field_name):
                    check(f"env.recipe.{field_name}", getattr(self, field_name))
        _one_of("env.recipe.batch_size_kind", self.batch_size_kind, SCHEDULE_KINDS)
        _at_least("env.recipe.horizon", self.horizon, 1)
        _finite("env.recipe.stall_reward", self.stall_reward)
        _at_least("env.recipe.buffer_size", self.buffer_size, 1)


@dataclass
class EnvConfig:
    terrain: str = "normal"  # normal | hardcore (BipedalWalker-v3 with hardcore=True)
    # Rewards below this are raised to it (the -100 fall becomes min_reward). -100 is the
    # lowest reward BipedalWalker gives, so -100 means no clipping at all.
    min_reward: float = -100.0
    recipe: RecipeConfig = field(default_factory=RecipeConfig)

    def __post_init__(self) -> None:
        _one_of("env.terrain", self.terrain, TERRAINS)
        SCHEDULED_VALUE_CHECKS["min_reward"]("env.min_reward", self.min_reward)


@dataclass
class ForkConfig:
    """TD3-FORK's keys (Wei & Ying 2021, code ``honghaow/FORK``), read only with ``agent=fork``.

    The defaults are the authors' TD3-FORK settings for BipedalWalker-v3 (``run_td3_fork.sh``:
    ``--base_weight 0.6 --sys_threshold 0.010 --max_reward 320``). Their hardcore notebook runs
    a different variant (no reward network, other weights); ``agent=fork`` is the TD3-FORK of
    their paper and scripts on both terrains.
    """

    # system network (observation, action) -> next observation, ReLU hidden layers
    system_hidden_sizes: list[int] = field(default_factory=lambda: [400, 300])
    # reward network (observation, next observation, action) -> reward, ReLU hidden layers
    reward_hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    # Adam learning rate of both model networks; fixed (schedule.lr moves only actor and critics)
    model_lr: float = 3e-4
    # model steps the actor looks ahead: predicted rewards of steps 0..horizon-1, then the
    # first critic's value at step horizon, discounted by agent.gamma (FORK's code: 2)
    horizon: int = 2
    weight: float = 0.6  # w0: the FORK term's weight in the actor loss (the adaptive one's base)
    # after each episode w = weight * (1 - clip(avg100 / weight_return, 0, 1)), avg100 the mean raw
    # return of the last 100 episodes: full weight while the walker fails, none once it walks
    adaptive_weight: bool = True
    weight_return: float = 320.0  # r0 of the adaptive weight, the return at which w reaches 0
    # an update adds the FORK term only while the system network's loss on its batch is below
    # this (smooth L1 of the predicted next observation), so an untrained model is not followed
    model_error_threshold: float = 0.01

    def __post_init__(self) -> None:
        _layer_widths("agent.fork.system_hidden_sizes", self.system_hidden_sizes)
        _layer_widths("agent.fork.reward_hidden_sizes", self.reward_hidden_sizes)
        _positive("agent.fork.model_lr", self.model_lr)
        _at_least("agent.fork.horizon", self.horizon, 1)
        _at_least("agent.fork.weight", self.weight, 0.0)
        _positive("agent.fork.weight_return", self.weight_return)
        _positive("agent.fork.model_error_threshold", self.model_error_threshold)


@dataclass
class AgentConfig:
    # td3 (the default) | fork: TD3 with FORK's forward-looking actor (agent.fork.*, the README)
    kind: str = "td3"
    hidden_sizes: list[int] = field(default_factory=lambda: [400, 300])  # both nets, ReLU
    lr: float = 3e-4  # Adam learning rate, actor and critics alike
    # Soft update in the usual convention: target <- tau * online + (1 - tau) * target.
    # (The paper writes it the other way round; its values read as this convention.)
    tau: float = 0.05
    gamma: float = 0.99  # discount
    # TD targets over n env steps (walker_rl.transforms.NStepReturn on the replay buffer): the
    # n discounted rewards, then gamma^n times the target critics at the n-th next observation
    # (fewer steps where the episode ends). 1 is TD3's one-step target; agent=fork needs 1
    n_steps: int = 1
    sigma_a: float = 0.1  # std of the exploration noise added to actions (either kind below)
    # gaussian: drawn afresh every step (TD3's) | colored: one sequence per episode with power
    # spectrum 1 / f ** noise_exponent (walker_rl.exploration.ColoredNoiseModule), std sigma_a
    exploration_noise: str = "gaussian"
    noise_exponent: float = 1.0  # colored noise only: 1 pink, 0 white, 2 red (random walk)
    sigma_t: float = 0.2  # std of the target policy smoothing noise (TD3)
    noise_clip: float = 0.5  # the smoothing noise is clipped to [-noise_clip, noise_clip]
    policy_delay: int = 2  # actor and target networks update every policy_delay critic updates
    batch_size: int = 100  # transitions per gradient update
    updates_per_frame: float = 1.0  # update-to-data ratio: gradient updates per env step
    learning_starts: int = 100  # env steps collected before the first update
    # Before each of the first N episodes the actor is redrawn with Xavier weights and zero
    # biases (paper section 1.5 uses 5), so the buffer starts with varied behaviour.
    random_init_episodes: int = 0
    # LayerNorm after every hidden Linear of the critics / of the actor (before the ReLU):
    # bounded features keep the actor from driving Q far off the data
    critic_layer_norm: bool = False
    actor_layer_norm: bool = False  # the same for the actor
    # l2 (TD3's squared TD error) | huber (quadratic below 1, linear above: the loss that
    # LAP replay is paired with, so that prioritising by max(|delta|, 1) stays unbiased)
    critic_loss: str = "l2"
    # 0: the collector acts with the online actor (TD3's). N > 0: with an exponential moving
    # average of the actor's weights over about N env steps (walker_rl.actor_average), so
    # that one gradient step's swing in the actor does not play a whole episode
    acting_average_frames: int = 0
    # 0: best.pt's selector scores the online actor. N > 0: it scores an exponential moving
    # average of the actor's weights over about N env steps, and best.pt keeps that average
    # when it wins; training is unchanged (the collector acts with acting_average_frames' policy)
    candidate_average_frames: int = 0
    # float32 | bfloat16 | auto: the dtype of the matrix products between hidden layers
    # (400 -> 300) of the actor and the critics (walker_rl.networks.BFloat16Linear); parameters,
    # gradients, Adam, the first and the last layer stay float32. bfloat16 pays on CPUs with
    # bfloat16 instructions (AVX512-BF16, AMX) and costs elsewhere; auto picks it on such a
    # CPU and float32 on any other CPU and on CUDA (walker_rl.devices)
    hidden_matmul_dtype: str = "float32"
    fork: ForkConfig = field(default_factory=ForkConfig)

    def __post_init__(self) -> None:
        _one_of("agent.kind", self.kind, AGENT_KINDS)
        _layer_widths("agent.hidden_sizes", self.hidden_sizes)
        for name, check in SCHEDULED_VALUE_CHECKS.items():
            if hasattr(self, name):
                check(f"agent.{name}", getattr(self, name))
        _in_unit_interval("agent.gamma", self.gamma)
        _at_least("agent.n_steps", self.n_steps, 1)
        if self.kind == "fork" and self.n_steps != 1:
            raise ConfigError(
                f"agent.n_steps={self.n_steps}: agent=fork needs 1 (its system network "
                "learns the next observation of one step)"
            )
        _one_of("agent.exploration_noise", self.exploration_noise, EXPLORATION_NOISES)
        _at_least("agent.noise_exponent", self.noise_exponent, 0.0)
        _at_least("agent.noise_clip", self.noise_clip, 0.0)
        _at_least("agent.policy_delay", self.policy_delay, 1)
        _at_least("agent.learning_starts", self.learning_starts, 0)
        _at_least("agent.random_init_episodes", self.random_init_episodes, 0)
        _one_of("agent.critic_loss", self.critic_loss, CRITIC_LOSSES)
        _at_least("agent.acting_average_frames", self.acting_average_frames, 0)
        _at_least("agent.candidate_average_frames", self.candidate_average_frames, 0)
        _one_of("agent.hidden_matmul_dtype", self.hidden_matmul_dtype, HIDDEN_MATMUL_DTYPES)

    def first_update_frame_at(self, batch_size: int) -> int:
        """Transitions stored before updates run on batches of ``batch_size``:
        ``learning_starts``, and at least one batch."""
        return max(self.learning_starts, batch_size)

    @property
    def first_update_frame(self) -> int:
        """``first_update_frame_at`` the starting ``batch_size`` (a batch-size schedule can
        move it later)."""
        return self.first_update_frame_at(self.batch_size)


@dataclass
class ReplayConfig:
    # uniform (TorchRL RandomSampler) | fade (walker_rl FadeSampler) | lap (prioritised by TD
    # error, LAP form) | fade_lap (fade weight x LAP priority); both LAP options are
    # walker_rl.replay.PrioritizedFadeSampler
    sampler: str = "uniform"
    capacity: int = 1_000_000  # transitions kept; the oldest are overwritten
    fade: float = 7.0  # fade strength: weight of age rank i is tanh(fade (i/N)^2)
    # lap / fade_lap: an item's priority is max(|TD error|, priority_floor) ** priority_alpha
    # (LAP: floor 1, alpha 0.4; new and overwritten items get the largest priority seen)
    priority_alpha: float = 0.4
    priority_floor: float = 1.0  # see priority_alpha
    # true: the buffer keeps each raw reward and clips it at env.min_reward's value of the
    # moment it is sampled (walker_rl.transforms.ReplayedRewardClip), so falls collected under
    # an earlier, milder bound count at the scheduled one; false: clipped once, when collected
    reclip_rewards: bool = False

    def __post_init__(self) -> None:
        _one_of("replay.sampler", self.sampler, SAMPLERS)
        _at_least("replay.capacity", self.capacity, 1)
        _positive("replay.fade", self.fade)
        _at_least("replay.priority_alpha", self.priority_alpha, 0.0)
        _positive("replay.priority_floor", self.priority_floor)


@dataclass
class ParamSchedule:
    """How one parameter changes: from the agent's value at t = 0 to ``end`` at ``horizon``."""

    kind: str = "constant"  # constant | linear | cosine
    end: float | None = None  # value from t = horizon on; None keeps the start value
    horizon_scale: float = 1.0  # this parameter's horizon in units of schedule.horizon
    # value held from the first episode until the trigger, where the schedule takes over from
    # the start value; None: the start value before the trigger too (the paper)
    before_trigger: float | None = None


@dataclass
class ScheduleConfig:
    name: str = "none"  # which conf/schedule file made this (for logs only)
    stall_reward: float = 60.0  # first episode with clipped return above this starts the clock
    horizon: int = 60  # t', in episodes
    lr: ParamSchedule = field(default_factory=ParamSchedule)
    tau: ParamSchedule = field(default_factory=ParamSchedule)
    sigma_a: ParamSchedule = field(default_factory=ParamSchedule)
    sigma_t: ParamSchedule = field(default_factory=ParamSchedule)
    min_reward: ParamSchedule = field(default_factory=ParamSchedule)
    batch_size: ParamSchedule = field(default_factory=ParamSchedule)
    updates_per_frame: ParamSchedule = field(default_factory=ParamSchedule)
    # Exploration once the actor walks: after best.pt's actor has played a whole scoring round
    # (checkpoint.best_eval_episodes noise-free episodes) returning walking_return or more in
    # each, sigma_a stays at or below walking_sigma_a for the rest of the run, whatever its
    # schedule says. None: off. Needs checkpoint.best_eval_episodes > 0.
    walking_sigma_a: float | None = None
    # The same for the learning rate (actor and critics): after that round, lr stays at or
    # below walking_lr, so the updates change a walking actor less. None: off here and in the
    # paper's schedules; conf/schedule/walker.yaml, python train.py's default, sets 0.0001.
    walking_lr: float | None = None
    # The same for the updates per env step (agent.updates_per_frame): after that round they
    # stay at or below walking_updates_per_frame, so each frame of the long walking episodes
    # costs fewer updates. None: off, as python train.py has it (tried at 2 there: fewer updates
    # to 300, but later 300s on four of six seeds and no less wall time; docs/results.md).
    walking_updates_per_frame: float | None = None
    walking_return: float = 300.0  # the return of every episode that counts as walking
    # Also counts as walking, for every cap above: one training episode (with exploration noise)
    # returning this much or more, which comes before a whole noise-free round does. None: only
    # best.pt's scoring rounds count.
    walking_training_return: float | None = None

    def __post_init__(self) -> None:
        _finite("schedule.stall_reward", self.stall_reward)
        if self.walking_sigma_a is not None:
            _at_least("schedule.walking_sigma_a", self.walking_sigma_a, 0.0)
        if self.walking_lr is not None:
            _positive("schedule.walking_lr", self.walking_lr)
        if self.walking_updates_per_frame is not None:
            _positive("schedule.walking_updates_per_frame", self.walking_updates_per_frame)
        _finite("schedule.walking_return", self.walking_return)
        if self.walking_training_return is not None:
            _finite("schedule.walking_training_return", self.walking_training_return)
        _at_least("schedule.horizon", self.horizon, 1)
        for name in SCHEDULED_PARAMS:
            param: ParamSchedule = getattr(self, name)
            _one_of(f"schedule.{name}.kind", param.kind, SCHEDULE_KINDS)
            _positive(f"schedule.{name}.horizon_scale", param.horizon_scale)
        for name, check in SCHEDULED_VALUE_CHECKS.items():
            for field_name in ("end", "before_trigger"):
                value = getattr(getattr(self, name), field_name)
                if value is not None:
                    check(f"schedule.{name}.{field_name}", value)

    def walking_ceilings(self) -> dict[str, float]:
        """The knobs capped once ``best.pt`` walks, by parameter name: ``walking_sigma_a``,
        ``walking_lr`` and ``walking_updates_per_frame`` where set."""
        ceilings = {
            "sigma_a": self.walking_sigma_a,
            "lr": self.walking_lr,
            "updates_per_frame": self.walking_updates_per_frame,
        }
        return {name: value for name, value in ceilings.items() if value is not None}

    def active(self) -> dict[str, ParamSchedule]:
        """The parameters that really change (kind not constant, or a value before the
        trigger)."""
        return {
            name: param
            for name in SCHEDULED_PARAMS
            if (param := getattr(self, name)).kind != "constant" or param.before_trigger is not None
        }


@dataclass
class LoggerConfig:
    backend: str = "csv"  # csv | none | wandb | tensorboard: where live metrics go
    update_every: int = 1000  # log losses and Q estimates every this many gradient updates

    def __post_init__(self) -> None:
        _one_of("logger.backend", self.backend, LOGGERS)
        _at_least("logger.update_every", self.update_every, 1)
        # tensorboard is an optional extra of the package; the other backends always install
        if self.backend == "tensorboard" and importlib.util.find_spec("tensorboard") is None:
            raise ConfigError(
                "logger=tensorboard: the tensorboard package is not installed (pip install "
                "'walker-rl[tensorboard]', or choose one of "
                f"{', '.join(name for name in LOGGERS if name != 'tensorboard')})"
            )


@dataclass
class WandbConfig:
    """Read only with ``logger=wandb``; W&B's own environment variables apply too."""

    # online | offline | disabled; None: $WANDB_MODE, else online when logged in, else offline
    mode: str | None = None
    project: str = "walker-rl"  # $WANDB_PROJECT overrides it
    entity: str | None = None  # team or user; None: $WANDB_ENTITY or your default
    group: str | None = None  # None: the experiment name, else the terrain
    tags: list[str] = field(default_factory=list)  # added to terrain, sampler and schedule

    def __post_init__(self) -> None:
        if self.mode is not None:
            _one_of("wandb.mode", self.mode, WANDB_MODES)


@dataclass
class CheckpointConfig:
    every_episodes: int = 10  # write checkpoints/last.pt every this many episodes (and at the end)
    # Also dump the replay buffer (checkpoints/buffer/) at the end of the run or on an
    # interrupt, so that a resumed run continues with it; docs/usage.md gives its cost.
    save_buffer: bool = False
    # Policy checkpoints: at each new best 10-episode training average the actor and best.pt's
    # actor play this many noise-free episodes, drawn anew each time (at most 1000); best.pt
    # takes the actor if its worst return beats the median of best.pt's worst returns over
    # the rounds it has played (evaluations.csv). 0: best.pt is the state at the best
    # training average, which can hold an actor its last updates broke.
    # 10 rather than 5: on five runs replayed with each, the same choice on four and, on the
    # fifth, an actor that fell in 0 of 100 evaluation episodes rather than 6 (docs/results.md).
    best_eval_episodes: int = 10
    # Also write a checkpoint of the run at every actor scored for best.pt, kept or not (what
    # best.pt holds when it keeps one; 6-7 MB each), as checkpoints/candidates/episode_<n>.pt
    # (n: its training episode), so that other ways of choosing best.pt can be tried on them
    # afterwards (scripts/selection_replay.py; python eval.py checkpoint=FILE).
    keep_candidates: bool = False

    def __post_init__(self) -> None:
        _at_least("checkpoint.every_episodes", self.every_episodes, 1)
        _at_least("checkpoint.best_eval_episodes", self.best_eval_episodes, 0)
        _at_most("checkpoint.best_eval_episodes", self.best_eval_episodes, MAX_SELECTION_EPISODES)


@dataclass
class TrainConfig:
    seed: int = 0  # Python, NumPy, torch; training episode k plays env seed seed + k
    device: str = "auto"  # auto (CUDA when present) | cpu | cuda | cuda:N
    threads: int = 1  # torch.set_num_threads; 1 lets runs share cores, 2 is faster alone
    total_frames: int = 2_000_000  # the run ends at whichever of these comes first
    total_episodes: int | None = None  # null: no episode limit
    # env steps per collector batch; their updates follow each batch (agent.updates_per_frame
    # per frame at any value); 10 runs about 10% faster than 1 (docs/benchmarks.md)
    frames_per_batch: int = 10
    # torch.compile the TD3 losses (the first updates compile; see docs/benchmarks.md); the
    # default recipe turns it on (conf/learner/walker.yaml); with inductor and no working C++
    # compiler the run warns and goes on eager
    compile: bool = False
    # inductor (generated kernels) | aot_eager (traced graphs on ATen's kernels, faster to
    # compile); on the 2-core reference CPU inductor's update is the faster (docs/benchmarks.md)
    compile_backend: str = DEFAULT_COMPILE_BACKEND
    # with compile, a batch whose size is not agent.batch_size is padded (the extra rows
    # masked out of the losses) up to a multiple of this, so that a batch-size schedule
    # compiles one graph per this many sizes rather than one per size
    compile_batch_step: int = 32
    # with compile, a run planned for fewer frames than this (total_frames, or total_episodes
    # at the env's 1,600 steps each if that is fewer; on resume, what is left) runs eager: in
    # so few frames the faster updates do not win back the compiling (a first compiled
    # 2,000-frame run was 14% slower than eager, docs/benchmarks.md); 0 always compiles
    compile_min_frames: int = 5000
    progress: bool = True  # tqdm progress bar on stderr
    env: EnvConfig = field(default_factory=EnvConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    wandb: WandbConfig = field(default_factory=WandbConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    target_avg10: float | None = None  # stop once the 10-episode average reaches this
    # stop after the collector batch in which the schedules' trigger fires (the first clipped
    # return above the stall reward): a screen of the stretch before it, which a resume with
    # stop_at_trigger=false continues
    stop_at_trigger: bool = False
    resume: str | None = None  # a run directory to continue (see walker_rl.resume)
    # summary.json's "objective" (what train.py returns to a Hydra sweeper): the mean raw
    # return of the last this many episodes (the paper's search used the last 200 of 400)
    objective_episodes: int = 200
    experiment: str | None = None  # name of the conf/experiment file, for logs only

    def __post_init__(self) -> None:
        check_seed("seed", self.seed)
        _at_least("total_frames", self.total_frames, 1)
        if self.total_episodes is not None:
            _at_least("total_episodes", self.total_episodes, 1)
        _at_least("threads", self.threads, 1)
        _at_least("objective_episodes", self.objective_episodes, 1)
        _at_least("frames_per_batch", self.frames_per_batch, 1)
        if self.target_avg10 is not None:
            _finite("target_avg10", self.target_avg10)
        check_device(self.device)
        if self.agent.batch_size > self.replay.capacity:
            raise ConfigError(
                f"agent.batch_size={self.agent.batch_size}: must not exceed "
                f"replay.capacity={self.replay.capacity}"
            )
        if self.agent.learning_starts > self.replay.capacity:
            raise ConfigError(
                f"agent.learning_starts={self.agent.learning_starts}: must not exceed "
                f"replay.capacity={self.replay.capacity} (updates would never start)"
            )
        if self.replay.reclip_rewards and self.agent.n_steps > 1:
            raise ConfigError(
                f"agent.n_steps={self.agent.n_steps}: must be 1 with replay.reclip_rewards=true "
                "(an n-step transition stores a sum of rewards, which cannot be clipped again)"
            )
        _one_of("compile_backend", self.compile_backend, COMPILE_BACKENDS)
        _at_least("compile_batch_step", self.compile_batch_step, 1)
        _at_least("compile_min_frames", self.compile_min_frames, 0)
        for name in ("end", "before_trigger"):
            batch_size = getattr(self.schedule.batch_size, name)
            if batch_size is not None and batch_size > self.replay.capacity:
                raise ConfigError(
                    f"schedule.batch_size.{name}={batch_size}: must not exceed "
                    f"replay.capacity={self.replay.capacity}"
                )
        for name, ceiling in self.schedule.walking_ceilings().items():
            scored = self.schedule.walking_training_return is None
            if scored and self.checkpoint.best_eval_episodes < 1:
                raise ConfigError(
                    f"schedule.walking_{name}={_show(ceiling)}: must come with "
                    "checkpoint.best_eval_episodes >= 1 (the scoring rounds that show the actor "
                    f"walks) or schedule.walking_training_return; set schedule.walking_{name}=null "
                    "to turn it off"
                )

    def budget_spent(self, frames: int, episodes: int) -> bool:
        """Whether a run at ``frames`` and ``episodes`` has used up total_frames or
        total_episodes."""
        return frames >= self.total_frames or (
            self.total_episodes is not None and episodes >= self.total_episodes
        )

    def target_reached(self, avg10: float) -> bool:
        """Whether a 10-episode average of ``avg10`` reaches ``target_avg10`` (never if None)."""
        return self.target_avg10 is not None and avg10 >= self.target_avg10

    def trigger_stops(self, fired_at: int | None) -> bool:
        """Whether ``stop_at_trigger`` ends a run whose trigger fired at episode ``fired_at``
        (None: not yet)."""
        return self.stop_at_trigger and fired_at is not None


VIDEO_FORMATS = ("mp4", "gif")


@dataclass
class EvalConfig:
    checkpoint: str | None = None  # a .pt file, or a run directory (its checkpoints/best.pt)
    episodes: int = 100  # deterministic episodes (no exploration noise)
    seed: int = 1000  # episode i runs with seed + i
    # steps after which an episode ends, 1..1600 (BipedalWalker-v3's own time limit);
    # fewer make quick looks and short videos, and scores that are not the env's returns
    max_steps: int = EPISODE_TIME_LIMIT
    env: str | None = None  # normal | hardcore; None: the terrain the agent was trained on
    video: bool = False  # record the first video_episodes episodes
    video_episodes: int = 1  # with video: how many of the first episodes to record
    video_format: str = "mp4"  # mp4 | gif
    video_fps: int = 50  # BipedalWalker runs at 50 steps per second
    wandb: bool = False  # also send the statistics and videos to a W&B run (group "eval")
    device: str = "auto"  # auto (CUDA when present) | cpu | cuda | cuda:N
    threads: int = 1  # torch.set_num_threads

    def __post_init__(self) -> None:
        if not self.checkpoint:
            raise ConfigError("checkpoint=None: give checkpoint=PATH (a .pt file or a run dir)")
        _at_least("episodes", self.episodes, 1)
        check_seed("seed", self.seed)
        _whole_number_at_least_one("max_steps", self.max_steps)
        _at_most("max_steps", self.max_steps, EPISODE_TIME_LIMIT)
        if self.env is not None:
            _one_of("env", self.env, TERRAINS)
        _at_least("video_episodes", self.video_episodes, 0)
        _one_of("video_format", self.video_format, VIDEO_FORMATS)
        _at_least("video_fps", self.video_fps, 1)
        _at_least("threads", self.threads, 1)
        check_device(self.device)


def check_device(device: str) -> None:
    """Rejects devices that do not exist here (``cuda`` without CUDA, a bad name)."""
    import torch

    if device in ("auto", "cpu"):
        return
    if device == "cuda" or device.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise ConfigError(f"device={device}: CUDA is not available here; use auto or cpu")
        index = device.partition(":")[2]
        if device != "cuda" and (not index.isdigit() or int(index) >= torch.cuda.device_count()):
            raise ConfigError(
                f"device={device}: no such GPU; have {torch.cuda.device_count()} (cuda:0..)"
            )
        return
    raise ConfigError(f"device={device}: must be auto, cpu, cuda or cuda:N")


# ---- checks -------------------------------------------------------------------------------


# The largest seed accepted. NumPy's global seed must be below 2**32, and the seeds derived from
# it are larger (training episode k runs with env seed seed + k, eval episode i with seed + i);
# 2**31 - 1 leaves room for 2**31 such episodes with every derived seed still below 2**32.
MAX_SEED = 2**31 - 1


def check_seed(key: str, value: int) -> None:
    """Rejects seeds outside ``0..MAX_SEED``."""
    if not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{key}={value}: must be an integer in 0..{MAX_SEED}")


def _show(value: Any) -> str:
    """A number as a user would type it: 0.0 -> 0, 1e-05 stays 1e-05."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _layer_widths(key: str, value: list[int]) -> None:
    if not value or any(h <= 0 for h in value):
        raise ConfigError(
            f"{key}={value}: must be a non-empty list of positive layer widths, e.g. [400,300]"
        )


def _one_of(key: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{key}={value}: must be one of {', '.join(allowed)}")


def _positive(key: str, value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        raise ConfigError(f"{key}={_show(value)}: must be a finite number > 0")


def _at_least(key: str, value: float, bound: float) -> None:
    if not (value >= bound and math.isfinite(value)):
        raise ConfigError(f"{key}={_show(value)}: must be >= {_show(bound)}")


def _at_most(key: str, value: float, bound: float) -> None:
    if not (value <= bound and math.isfinite(value)):
        raise ConfigError(f"{key}={_show(value)}: must be <= {_show(bound)}")


def _whole_number_at_least_one(key: str, value: float) -> None:
    _at_least(key, value, 1)
    if not float(value).is_integer():
        raise ConfigError(f"{key}={_show(value)}: must be a whole number")


def _finite(key: str, value: float) -> None:
    if not math.isfinite(value):
        raise ConfigError(f"{key}={_show(value)}: must be a finite number")


def _in_unit_interval(key: str, value: float) -> None:
    if not 0.0 < value <= 1.0:
        raise ConfigError(f"{key}={_show(value)}: must be in (0, 1]")


def _non_negative(key: str, value: float) -> None:
    _at_least(key, value, 0.0)


def _non_positive(key: str, value: float) -> None:
    _at_most(key, value, 0.0)


# The rule each scheduled parameter's values obey wherever they are given: agent.<name>,
# env.recipe.<name> and <name>_end, schedule.<name>.end and .before_trigger
SCHEDULED_VALUE_CHECKS: dict[str, Callable[[str, float], None]] = {
    "lr": _positive,
    "tau": _in_unit_interval,
    "sigma_a": _non_negative,
    "sigma_t": _non_negative,
    "min_reward": _non_positive,
    "batch_size": _whole_number_at_least_one,
    "updates_per_frame": _positive,
}
