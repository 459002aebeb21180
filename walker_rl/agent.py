"""The TD3 parts together: networks, TorchRL's TD3Loss and SoftUpdate, Adam, exploration noise.

The loss and the target updater are walker_rl's subclasses of TorchRL's (``losses.py``,
``target_update.py``): the same numbers, less work per update. ``ForkAgent`` is TD3 with
FORK's forward-looking actor (``fork.py``); ``make_agent`` builds the one ``agent.kind`` names.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import TensorSpec
from torchrl.objectives import ValueEstimators

from walker_rl.actor_average import ActorAverage, average_fraction
from walker_rl.compiling import compile_loss
from walker_rl.config import DEFAULT_COMPILE_BACKEND, AgentConfig
from walker_rl.devices import resolve_hidden_matmul_dtype
from walker_rl.exploration import make_exploration_noise
from walker_rl.fork import (
    ForkTD3Loss,
    adaptive_fork_weight,
    make_reward_network,
    make_system_network,
)
from walker_rl.losses import FirstCriticTD3Loss
from walker_rl.networks import make_actor, make_critic, xavier_reinit_
from walker_rl.target_update import make_soft_update


class TD3Agent:
    """Twin critics, target policy smoothing and delayed actor updates, on TorchRL parts.

    ``update(batch)`` is one TD3 gradient step: the critics learn every call, the actor and
    the target networks every ``policy_delay`` calls. ``exploration_policy`` is the acting
    policy (the actor, or with ``acting_average_frames`` a moving average of its weights)
    followed by noise of std ``sigma_a`` (Gaussian, or colored: ``config.exploration_noise``),
    for the collector.

    With ``compile_losses=True`` the critic and actor losses go through ``torch.compile`` with
    ``compile_backend`` (``aot_eager``, or ``inductor`` with ``walker_rl.compiling``'s graph
    pass); the target noise becomes a 0-dim tensor changed in place, so that changing lr,
    tau or a noise scale does not recompile. A new batch size does (TensorDict batch sizes
    are compile-time constants), so a batch of another size than ``config.batch_size`` is padded
    up to a multiple of ``compile_batch_step`` (``pad_batch``): a batch-size schedule
    compiles a graph per step, not per size.

    Examples:
        >>> from walker_rl.envs import make_env
        >>> env = make_env("normal", seed=0)
        >>> agent = TD3Agent(env.observation_spec["observation"].shape[-1], env.action_spec,
        ...                  AgentConfig(hidden_sizes=[64, 64]))
        >>> rollout = env.rollout(10, agent.exploration_policy)
        >>> losses = agent.update(rollout)
        >>> sorted(losses)
        ['loss_qvalue', 'q_mean']
    """

    # what update() may return, in updates.csv's column order
    METRICS: tuple[str, ...] = ("loss_qvalue", "q_mean", "loss_actor")
    # entries of the actor loss's info that update() returns with loss_actor
    _ACTOR_METRICS: tuple[str, ...] = ()

    def __init__(
        self,
        observation_size: int,
        action_spec: TensorSpec,
        config: AgentConfig,
        device: str | torch.device = "cpu",
        compile_losses: bool = False,
        compile_backend: str = DEFAULT_COMPILE_BACKEND,
        compile_batch_step: int = 32,
    ) -> None:
        self.config = config
        self.device = torch.device(device)
        self.observation_size = observation_size
        self.action_size = action_size = action_spec.shape[-1]
        # what agent.hidden_matmul_dtype (auto, perhaps) is on this device
        self.hidden_matmul_dtype = resolve_hidden_matmul_dtype(config.hidden_matmul_dtype, device)
        self.actor: TensorDictModule = make_actor(
            observation_size,
            action_size,
            config.hidden_sizes,
            device=self.device,
            layer_norm=config.actor_layer_norm,
            hidden_matmul_dtype=self.hidden_matmul_dtype,
        )
        critic = make_critic(
            observation_size,
            action_size,
            config.hidden_sizes,
            device=self.device,
            layer_norm=config.critic_layer_norm,
            hidden_matmul_dtype=self.hidden_matmul_dtype,
        )
        self.loss = self._make_loss(
            actor_network=self.actor,
            qvalue_network=critic,
            action_spec=action_spec,
            num_qvalue_nets=2,
            policy_noise=config.sigma_t,
            noise_clip=config.noise_clip,
            loss_function={"l2": "l2", "huber": "smooth_l1"}[config.critic_loss],
            delay_actor=True,
            delay_qvalue=True,
            # eagerly a loop over the two critics runs as fast as vmap (docs/benchmarks.md),
            # but its calls edit a global dict that torch.compile's guards watch
            deactivate_vmap=not compile_losses,
        )
        if compile_losses:
            # a float would be baked into the compiled graph; a tensor filled in place is not
            self.loss.policy_noise = torch.tensor(config.sigma_t, device=self.device)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=config.gamma)
        self.target_updater = make_soft_update(self.loss, config.tau)
        self.exploration = make_exploration_noise(
            config.exploration_noise,
            action_spec,
            config.sigma_a,
            config.noise_exponent,
            self.device,
        )
        # the policy the collector runs: the actor, or a moving average of its weights
        self.acting_average = ActorAverage(self.actor) if config.acting_average_frames else None
        acting = self.actor if self.acting_average is None else self.acting_average.module
        # the actor best.pt's selector scores: the actor, or a moving average of its weights
        self.candidate_average = (
            ActorAverage(self.actor) if config.candidate_average_frames else None
        )
        # those of the two that are on, by state_dict key, with the env steps each averages over
        self._averages = {
            name: (average, frames)
            for name, average, frames in (
                ("acting_average", self.acting_average, config.acting_average_frames),
                ("candidate_average", self.candidate_average, config.candidate_average_frames),
            )
            if average is not None
        }
        self.exploration_policy = TensorDictSequential(acting, self.exploration)
        # fused Adam: one kernel per step; about 10% faster updates than foreach here
        self.actor_optimizer = torch.optim.Adam(
            list(self.loss.actor_network_params.values(True, True)), lr=config.lr, fused=True
        )
        self.critic_optimizer = torch.optim.Adam(
            list(self.loss.qvalue_network_params.values(True, True)), lr=config.lr, fused=True
        )
        self.batch_size = config.batch_size
        self.updates_per_frame = config.updates_per_frame  # read by the training loop; scheduled
        self.num_updates = 0
        self._value_loss, self._actor_loss = self.loss.value_loss, self.loss.actor_loss
        # what the losses read of a batch; the rest (a sampler's "index", "td_error") stays
        # out, or the compiled graphs would guard on it: an index that is a view of another
        # tensor in one batch and not in the next would recompile them. Sorted: in_keys comes
        # out of a set, in another order in each process, and the graphs' inputs follow the
        # order (inductor's on-disk cache would miss in every new process)
        keys = [*self.loss.in_keys, self.loss.tensor_keys.priority_weight, ("collector", "mask")]
        self._loss_keys = tuple(
            sorted(keys, key=lambda key: (key,) if isinstance(key, str) else key)
        )
        if compile_batch_step < 1:
            raise ValueError(f"compile_batch_step={compile_batch_step}: must be >= 1")
        self._pad_step = compile_batch_step if compile_losses else None
        if compile_losses:
            self._value_loss = compile_loss(self._value_loss, compile_backend)
            self._actor_loss = compile_loss(self._actor_loss, compile_backend)

    def _make_loss(self, **td3_arguments) -> FirstCriticTD3Loss:
        return FirstCriticTD3Loss(**td3_arguments)

    @property
    def optimizers(self) -> tuple[torch.optim.Optimizer, torch.optim.Optimizer]:
        """The optimisers that ``agent.lr`` and its schedule set: the actor's and the critics'."""
        return self.actor_optimizer, self.critic_optimizer

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """One gradient step on ``batch``; returns detached loss tensors (no host sync).

        Like TorchRL's ``TD3Loss.forward``, it writes each row's priority into ``batch``
        under ``"td_error"``: ``|delta|`` of the critic that misses the target most, for a
        prioritised buffer's ``update_priority(batch["index"], batch["td_error"])``.
        """
        rows = batch.shape[0]
        sampled, batch = batch, batch.select(*self._loss_keys, strict=False)
        if self._pad_step is not None and rows != self.config.batch_size:
            batch = pad_batch(batch, -(-rows // self._pad_step) * self._pad_step)
        loss_qvalue, info = self._value_loss(batch)
        squared_errors = info["td_error"].detach()[..., :rows]  # [critics, rows]
        sampled.set("td_error", squared_errors.max(0).values.sqrt())
        self.critic_optimizer.zero_grad(set_to_none=True)
        loss_qvalue.backward()
        self.critic_optimizer.step()
        self.num_updates += 1
        q_mean = info["pred_value"][..., :rows].mean()  # padding rows, if any, come last
        metrics = {"loss_qvalue": loss_qvalue.detach(), "q_mean": q_mean}
        metrics.update(self._step_beside_critics(batch))
        if self.num_updates % self.config.policy_delay == 0:
            loss_actor, info = self._actor_loss(batch)
            self.actor_optimizer.zero_grad(set_to_none=True)
            loss_actor.backward()
            self.actor_optimizer.step()
            self.target_updater.step()
            for average, frames in self._averages.values():
                average.step(
                    average_fraction(frames, self.updates_per_frame, self.config.policy_delay)
                )
            metrics["loss_actor"] = loss_actor.detach()
            metrics.update({name: info[name] for name in self._ACTOR_METRICS})
        return metrics

    @property
    def candidate_actor(self) -> TensorDictModule:
        """The actor ``best.pt``'s selector scores: the online actor, or with
        ``candidate_average_frames`` the moving average of its weights."""
        return self.actor if self.candidate_average is None else self.candidate_average.module

    def reinit_actor(self) -> None:
        """Redraws the actor (``xavier_reinit_``); the moving averages, if any, restart from it."""
        xavier_reinit_(self.actor)
        for average, _ in self._averages.values():
            average.reset()

    def _step_beside_critics(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """What else learns from every batch, after the critics and before the actor."""
        return {}

    def episode_ended(self, average_return: float) -> None:
        """Called after each episode with the mean raw return of the last 100 episodes."""

    def state_dict(self) -> dict:
        """Networks (online and target), optimisers and counters: all tensors and numbers."""
        state = {
            "loss": self.loss.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "num_updates": self.num_updates,
        }
        for name, (average, _) in self._averages.items():
            state[name] = average.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.num_updates = int(state["num_updates"])
        for name, (average, _) in self._averages.items():
            if name in state:
                average.load_state_dict(state[name])
            else:  # a checkpoint of a run without it
                average.reset()


class ForkAgent(TD3Agent):
    """TD3 with FORK's forward-looking actor (``walker_rl.fork``), configured by ``config.fork``.

    Each update trains the critics, then the system and reward networks on the same batch
    (one fused Adam over both, at the fixed ``config.fork.model_lr``), then, every
    ``policy_delay`` updates, the actor on ``ForkTD3Loss.actor_loss``. With
    ``config.fork.adaptive_weight`` the FORK weight follows ``adaptive_fork_weight`` of the
    last 100 episodes' mean return. Everything else (exploration, targets, knobs, compile,
    checkpoints) is ``TD3Agent``'s; the checkpoint also holds the model networks (in the
    loss), the weight, the observation range and the model optimiser.

    Examples:
        >>> from walker_rl.config import ForkConfig
        >>> from walker_rl.envs import make_env
        >>> env = make_env("normal", seed=0)
        >>> config = AgentConfig(kind="fork", hidden_sizes=[64, 64], policy_delay=1,
        ...                  fork=ForkConfig(system_hidden_sizes=[32], reward_hidden_sizes=[32]))
        >>> observation_size = env.observation_spec["observation"].shape[-1]
        >>> agent = ForkAgent(observation_size, env.action_spec, config)
        >>> rollout = env.rollout(10, agent.exploration_policy).detach()  # as a collector's
        >>> losses = agent.update(rollout)
        >>> sorted(losses)  # doctest: +NORMALIZE_WHITESPACE
        ['fork_weight', 'loss_actor', 'loss_fork', 'loss_qvalue', 'loss_reward',
         'loss_system', 'q_mean']
    """

    METRICS = (*TD3Agent.METRICS, "loss_system", "loss_reward", "loss_fork", "fork_weight")
    _ACTOR_METRICS = ("loss_fork", "fork_weight")

    def __init__(
        self,
        observation_size: int,
        action_spec: TensorSpec,
        config: AgentConfig,
        device: str | torch.device = "cpu",
        compile_losses: bool = False,
        compile_backend: str = DEFAULT_COMPILE_BACKEND,
        compile_batch_step: int = 32,
    ) -> None:
        super().__init__(
            observation_size,
            action_spec,
            config,
            device=device,
            compile_losses=compile_losses,
            compile_backend=compile_backend,
            compile_batch_step=compile_batch_step,
        )
        model_parameters = [
            *self.loss.system_network_params.values(True, True),
            *self.loss.reward_network_params.values(True, True),
        ]
        self.model_optimizer = torch.optim.Adam(
            model_parameters, lr=config.fork.model_lr, fused=True
        )
        self._model_loss = self.loss.model_loss
        if compile_losses:
            self._model_loss = compile_loss(self._model_loss, compile_backend)

    def _make_loss(self, **td3_arguments) -> ForkTD3Loss:
        fork = self.config.fork
        sizes = (self.observation_size, self.action_size)
        return ForkTD3Loss(
            system_network=make_system_network(*sizes, fork.system_hidden_sizes, self.device),
            reward_network=make_reward_network(*sizes, fork.reward_hidden_sizes, self.device),
            horizon=fork.horizon,
            weight=fork.weight,
            model_error_threshold=fork.model_error_threshold,
            **td3_arguments,
        )

    def _step_beside_critics(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        loss_model, info = self._model_loss(batch)
        self.model_optimizer.zero_grad(set_to_none=True)
        loss_model.backward()
        self.model_optimizer.step()
        return {name: value.detach() for name, value in info.items()}

    def episode_ended(self, average_return: float) -> None:
        fork = self.config.fork
        if fork.adaptive_weight:
            self.loss.fork_weight.fill_(
                adaptive_fork_weight(fork.weight, average_return, fork.weight_return)
            )

    def state_dict(self) -> dict:
        return {**super().state_dict(), "model_optimizer": self.model_optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.model_optimizer.load_state_dict(state["model_optimizer"])


AGENTS: dict[str, type[TD3Agent]] = {"td3": TD3Agent, "fork": ForkAgent}


def make_agent(
    observation_size: int, action_spec: TensorSpec, config: AgentConfig, **options: Any
) -> TD3Agent:
    """The agent ``config.kind`` names (``td3`` or ``fork``); ``options`` are ``TD3Agent``'s
    keyword arguments (``device``, ``compile_losses``, ``compile_backend``,
    ``compile_batch_step``), declared and documented there once."""
    return AGENTS[config.kind](observation_size, action_spec, config, **options)


def pad_batch(batch: TensorDictBase, size: int) -> TensorDictBase:
    """``batch`` repeated up to ``size`` rows, masked out of the losses beyond its own.

    TorchRL's losses read the validity mask ``("collector", "mask")`` (what a collector writes
    for padded trajectories): masked rows add nothing to a loss's mean or its gradients. The
    mask is set even where no row is added, so that every padded size has the same keys.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> padded = pad_batch(TensorDict({"x": torch.arange(3.0)}, batch_size=[3]), 5)
        >>> padded["x"], padded["collector", "mask"]
        (tensor([0., 1., 2., 0., 1.]), tensor([ True,  True,  True, False, False]))
    """
    rows = batch.shape[0]
    order = torch.arange(size, device=batch.device)
    padded = batch.clone(False) if size == rows else batch[order % rows]
    mask = order < rows
    if ("collector", "mask") in padded.keys(True):
        mask = mask & padded["collector", "mask"].reshape(size)
    padded.set(("collector", "mask"), mask)
    return padded
